"""Stateful fuzzing of the add-on: random user actions, and the invariants checked after each.

Shared by tests/test_fuzz.py (one subprocess per seed, so a crash is a failed
test, not a dead run) and tools/soak.py (one long run). By hand:

    .venv/bpy-4.5/bin/python tests/fuzz_actions.py --seed 7 --steps 300 [--verbose]

Every choice comes from random.Random(seed): a seed replays the same actions.
On a failure the seed, the step, the last actions and the captured output are
printed, and the process exits with status 1.

Invariants (checked after every step unless said otherwise):

* operators end in FINISHED or CANCELLED; CANCELLED comes with a report. In
  background mode an ERROR report raises RuntimeError from bpy.ops: that
  counts as CANCELLED + report when its text is readable (no traceback); a
  refused poll must carry a poll message;
* nothing prints a Python traceback: not an operator, a handler, a timer
  (bpy.app.timers is replaced by a queue this harness runs, as Blender's event
  loop would), a panel's poll or draw (drawn every step into a layout double
  that validates property, operator and icon names), a UI list or a menu;
* no datablock exists that the user (this harness) did not create, unless
  glass that is still facetized owns it (its atlas, material and
  cameras); glass deleted without clearing leaves its data
  behind, which is tolerated and counted as "orphaned";
* every mesh the harness made that is not facetized is exactly as the user
  left it (vertices, topology, attributes and their values, UV maps and their
  active flags, materials, slot links, modifiers, custom properties): so
  clear restores, and a refused facetize leaves the object alone;
* a refused facetize changes no datablock and no glass;
* after unregister() no handler, timer, class, operator or property remains,
  and registering again works;
* undo and redo (real memfile undo: bpy.ops.ed.undo_push after each action as
  the UI does, then bpy.ops.ed.undo / ed.redo) bring back the harness's model
  of the file, and the invariants above hold there too;
* save, reopen: the atlas was packed, reads back the same, and an update
  gives the same reflection; the add-on unregistered, the file still opens
  without errors;
* with Live on, the reflection is current once the event loop has run: an
  update that redraws everything changes nothing; and an update with "redraw
  only changes" gives the same atlas as one that redraws everything.
"""

import argparse
import collections
import copy
import ctypes
import json
import math
import os
import pathlib
import random
import re
import resource
import sys
import tempfile
import time
import traceback
from types import SimpleNamespace

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent
PACKAGE = "curved_glass_reflections"

KINDS = ("objects", "meshes", "materials", "images", "cameras", "collections", "lights", "curves",
         "node_groups", "textures", "worlds", "scenes", "actions", "fonts")
BLENDER_OWNED = {"images": {"Render Result", "Viewer Node"}}
FACET_CAMERA_KEY = "curved_glass_facet"
ATLAS_KEY = "curved_glass_atlas"
FACET_ATTRIBUTE = "facet_index"
UV_MAP = "ReflectionUV"

FAILURE_PATTERNS = (
    re.compile(r"Traceback \(most recent call last\)"),
    re.compile(r"Error in bpy\.app\.handlers"),
    re.compile(r"Error: Python"),
    re.compile(r"rna_uiItem|uiItemFullO|ui_item_"),
    re.compile(r"Segmentation fault|Fatal Python error"),
)
# Internal error text passed through to the user: not a readable report.
TECHNICAL = re.compile(r"foreach_(get|set)|bpy_prop_collection|bpy_struct|NoneType|has no attribute|"
                       r"object is not (subscriptable|iterable|callable)|index out of range|sequence length|"
                       r"\b(Key|Type|Value|Index|Attribute|Runtime|ZeroDivision|LinAlg)Error\b|\.py\b|line \d+|"
                       r"StructRNA|has been removed")
REPORT_LINE = re.compile(r"^(Info|Warning|Error|Operator|Debug): .+", re.M)
WARNING_LINE = re.compile(r"^.*(RuntimeWarning|DeprecationWarning|UserWarning): .*$", re.M)


class FuzzFailure(AssertionError):
    """An invariant did not hold."""


# Bugs already reported, in code this harness may not change. The fuzz steers
# clear of each (narrowly) or counts its hits; CGR_FUZZ_STRICT=1 fails on
# them instead. Each has a strict xfail case in tests/test_hostile_input.py,
# which starts failing once the bug is fixed: then its entry goes.
KNOWN_BUGS = {}
STRICT = os.environ.get("CGR_FUZZ_STRICT", "0") == "1"


def import_addon():
    """The repository imported as the add-on package, as tools/cgr.py does it."""
    tools = str(ROOT / "tools")
    if tools not in sys.path:
        sys.path.insert(0, tools)
    from cgr import import_addon as _import

    for attempt in range(5):
        try:
            return _import()
        except FileExistsError:  # two processes made the link at once
            time.sleep(0.05 * (attempt + 1))
    return _import()


def peak_rss_kb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


def current_rss_kb():
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except OSError:
        pass
    return peak_rss_kb()


# ---------------------------------------------------------------------------
# output capture: C printf, Python prints and PyErr_Print all reach fds 1 and 2
# ---------------------------------------------------------------------------

class Capture:
    def __init__(self, echo=None):
        self._file = tempfile.TemporaryFile(mode="w+b")
        self._libc = ctypes.CDLL(None)
        self._saved = None
        self.echo = echo
        self.text = ""

    def _flush(self):
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except Exception:
                pass
        self._libc.fflush(None)

    def __enter__(self):
        self._flush()
        self._file.seek(0)
        self._file.truncate()
        self._saved = (os.dup(1), os.dup(2))
        os.dup2(self._file.fileno(), 1)
        os.dup2(self._file.fileno(), 2)
        return self

    def __exit__(self, *exc):
        self._flush()
        os.dup2(self._saved[0], 1)
        os.dup2(self._saved[1], 2)
        os.close(self._saved[0])
        os.close(self._saved[1])
        self._file.seek(0)
        self.text = self._file.read().decode("utf-8", "replace")
        if self.echo is not None and self.text:
            self.echo.write(self.text)
        return False


def failure_in(text):
    for pattern in FAILURE_PATTERNS:
        match = pattern.search(text)
        if match:
            start = max(0, match.start() - 200)
            return text[start:match.start() + 2500]
    return None


# ---------------------------------------------------------------------------
# bpy.app.timers as a queue the harness runs (bpy has no event loop here)
# ---------------------------------------------------------------------------

class FakeTimers:
    def __init__(self):
        self.queue = {}
        self.errors = []
        self.calls = 0
        self._real = None

    def install(self, bpy):
        timers = bpy.app.timers
        self._real = (timers.register, timers.unregister, timers.is_registered)
        timers.register = self.register
        timers.unregister = self.unregister
        timers.is_registered = self.is_registered

    def register(self, function, first_interval=0.0, persistent=False):
        self.queue[function] = persistent

    def unregister(self, function):
        if function not in self.queue:
            raise ValueError("Error: function is not registered")
        del self.queue[function]

    def is_registered(self, function):
        return function in self.queue

    def ours(self):
        return [f for f in self.queue if getattr(f, "__module__", "").startswith(PACKAGE)]

    def clear_nonpersistent(self):
        for function, persistent in list(self.queue.items()):
            if not persistent:
                del self.queue[function]

    def run(self, rounds=4):
        for _ in range(rounds):
            if not self.queue:
                return
            for function in list(self.queue):
                self.queue.pop(function, None)
                self.calls += 1
                try:
                    again = function()
                except Exception:
                    self.errors.append(traceback.format_exc())
                    continue
                if again is not None:
                    self.queue[function] = False


def run_operator(bpy, name, *args, **props):
    """Run bpy.ops.curved_glass.<name> and judge its outcome against the operator invariant.

    Returns status ('FINISHED' or 'CANCELLED'), kind (how it was refused),
    message (the report), output (what it printed) and problem (None, or why
    the outcome breaks the invariant).
    """
    op = getattr(bpy.ops.curved_glass, name)
    capture = Capture(None)
    error = result = None
    with capture:
        try:
            result = op(*args, **props)
        except RuntimeError as exc:
            error = str(exc)
    text = capture.text
    label = f"{name}({', '.join(f'{k}={v!r}' for k, v in props.items())})"
    out = SimpleNamespace(status=None, kind="", message="", output=text, problem=None)
    printed = failure_in(text)
    if error is not None:
        message = error.strip()
        readable = re.sub(r"^(Error|Operator bpy\.ops\.[\w.]+\.poll\(\)):?\s*", "", message)
        out.status, out.message = "CANCELLED", readable
        out.kind = "poll message" if ".poll()" in message else "error report"
        if failure_in(message) or "Traceback" in message:
            out.problem = f"{label} raised a Python exception:\n{message}"
        elif ("failed, context is incorrect" in message or len(readable) < 8
              or not re.search("[A-Za-z]{3}", readable)):
            out.problem = f"{label} was refused without a readable message: {message!r}"
        elif TECHNICAL.search(readable):
            out.problem = f"{label} was refused with internal error text, not a message for the user: {message!r}"
    elif result == {"FINISHED"}:
        out.status = "FINISHED"
        out.message = "; ".join(m.group(0) for m in REPORT_LINE.finditer(text))
    elif result == {"CANCELLED"}:
        out.status, out.kind = "CANCELLED", "warning report"
        out.message = "; ".join(m.group(0) for m in REPORT_LINE.finditer(text))
        if not out.message:
            out.problem = f"{label} was CANCELLED without a report (output: {text!r})"
    else:
        out.problem = f"{label} returned {result}, not FINISHED or CANCELLED"
    if out.problem is None and TECHNICAL.search(out.message):
        out.problem = f"{label} reported internal error text, not a message for the user: {out.message!r}"
    if printed and out.problem is None:
        out.problem = f"{label} printed a Python error:\n{printed}"
    return out


# ---------------------------------------------------------------------------
# a layout double for panels, lists and menus
# ---------------------------------------------------------------------------

class FakeLayout:
    """Validates each call against bpy.types.UILayout's RNA functions."""

    _containers = {"row", "column", "box", "split", "column_flow", "grid_flow", "panel", "panel_prop"}

    def __init__(self, bpy, log):
        self._bpy = bpy
        self._log = log
        self._functions = bpy.types.UILayout.bl_rna.functions

    def __getattr__(self, name):
        if name.startswith("_"):
            raise AttributeError(name)
        functions = self._functions
        if name in self._bpy.types.UILayout.bl_rna.properties:
            return self.__dict__.get(name, True)
        if name not in functions:
            raise FuzzFailure(f"UI draw calls layout.{name}(), which UILayout does not have")
        parameters = functions[name].parameters

        def call(*args, **kwargs):
            self._check(name, parameters, args, kwargs)
            self._log.append(name)
            if name in self._containers:
                if name in ("panel", "panel_prop"):
                    return FakeLayout(self._bpy, self._log), FakeLayout(self._bpy, self._log)
                return FakeLayout(self._bpy, self._log)
            if name.startswith("operator"):
                return FakeOperatorProperties(self._bpy, args[0] if args else kwargs.get("operator"))
            return None

        return call

    def _check(self, name, parameters, args, kwargs):
        for key in kwargs:
            if key not in parameters:
                raise FuzzFailure(f"layout.{name}() has no parameter '{key}'")
        if "icon" in kwargs:
            icons = parameters["icon"].enum_items.keys()
            if kwargs["icon"] not in icons:
                raise FuzzFailure(f"layout.{name}() got an unknown icon {kwargs['icon']!r}")
        if "text" in kwargs and not isinstance(kwargs["text"], str):
            raise FuzzFailure(f"layout.{name}() text is {type(kwargs['text']).__name__}, not str")
        if name in ("prop", "prop_enum", "props_enum", "prop_menu_enum", "prop_search", "prop_tabs_enum"):
            data, prop = (list(args) + [kwargs.get("data"), kwargs.get("property")])[:2]
            if data is None or prop not in data.bl_rna.properties:
                raise FuzzFailure(f"layout.{name}() shows '{prop}', which {data!r} does not have")
        if name == "template_list":
            listtype, _list_id, dataptr, propname, active_dataptr, active_propname = args[:6]
            if not hasattr(self._bpy.types, listtype):
                raise FuzzFailure(f"template_list of an unregistered list {listtype!r}")
            if propname not in dataptr.bl_rna.properties or active_propname not in active_dataptr.bl_rna.properties:
                raise FuzzFailure(f"template_list names a missing property: {propname} / {active_propname}")
        if name in ("template_ID", "template_ID_preview"):
            data, prop = args[:2]
            if prop not in data.bl_rna.properties:
                raise FuzzFailure(f"layout.{name}() shows '{prop}', which {data!r} does not have")
        if name == "menu":
            menu = args[0] if args else kwargs.get("menu")
            if not hasattr(self._bpy.types, menu):
                raise FuzzFailure(f"layout.menu() of an unregistered menu {menu!r}")
        if name.startswith("operator") and name in ("operator", "operator_menu_enum"):
            idname = args[0] if args else kwargs.get("operator")
            module, _, op = idname.partition(".")
            if op not in dir(getattr(self._bpy.ops, module)):
                raise FuzzFailure(f"layout.operator() of an unregistered operator {idname!r}")


class FakeOperatorProperties:
    def __init__(self, bpy, idname):
        module, _, name = idname.partition(".")
        rna = getattr(getattr(bpy.ops, module), name).get_rna_type()
        object.__setattr__(self, "_props", rna.properties)
        object.__setattr__(self, "_idname", idname)

    def __setattr__(self, key, value):
        if key not in self._props:
            raise FuzzFailure(f"a button sets {self._idname}.{key}, which the operator does not have")
        prop = self._props[key]
        # Enums with an items callback list nothing here: only static ones are checked.
        if prop.type == "ENUM" and len(prop.enum_items) and value not in prop.enum_items.keys():
            raise FuzzFailure(f"a button sets {self._idname}.{key} to an unknown item {value!r}")


def addon_class_names(bpy):
    return {n for n in dir(bpy.types) if getattr(getattr(bpy.types, n, None), "__module__", "").startswith(PACKAGE)}


def draw_ui(bpy, class_names, checks):
    """Poll every operator; poll and draw every panel, menu, list and menu entry of the add-on.

    Draws go into FakeLayout, which fails on unknown layout calls, property
    names, operators, operator properties and icons. Exceptions propagate.
    """
    context = bpy.context
    log = []
    for name in dir(bpy.ops.curved_glass):
        getattr(bpy.ops.curved_glass, name).poll()
    checks["operator polls"] += 1
    for cls_name in sorted(class_names):
        cls = getattr(bpy.types, cls_name, None)
        if cls is None:
            continue
        if issubclass(cls, bpy.types.Panel):
            if cls.__dict__.get("poll") is not None and not cls.poll(context):
                continue
            cls.draw(SimpleNamespace(layout=FakeLayout(bpy, log), bl_idname=cls_name), context)
            checks["panel draws"] += 1
        elif issubclass(cls, bpy.types.Menu):
            cls.draw(SimpleNamespace(layout=FakeLayout(bpy, log), bl_idname=cls_name), context)
            checks["menu draws"] += 1
        elif issubclass(cls, bpy.types.UIList):
            fake = SimpleNamespace(bitflag_filter_item=1 << 30, filter_name="", use_filter_sort_alpha=False)
            scene = context.scene
            flags, _order = cls.filter_items(fake, context, scene, "objects")
            if len(flags) != len(scene.objects):
                raise FuzzFailure(f"{cls_name}.filter_items gave {len(flags)} flags for {len(scene.objects)} objects")
            for index, obj in enumerate(scene.objects):
                if flags[index]:
                    cls.draw_item(fake, context, FakeLayout(bpy, log), scene, obj, 0, scene.curved_glass,
                                  "active_glass_index", index)
            checks["list draws"] += 1
    for menu in ("VIEW3D_MT_object", "VIEW3D_MT_add"):
        for func in getattr(getattr(bpy.types, menu).draw, "_draw_funcs", []):
            if getattr(func, "__module__", "").startswith(PACKAGE):
                func(SimpleNamespace(layout=FakeLayout(bpy, log)), context)
                checks["menu entries draw"] += 1
    return log


# ---------------------------------------------------------------------------
# fingerprints
# ---------------------------------------------------------------------------

ATTRIBUTE_FIELDS = {
    "FLOAT": ("value", 1), "INT": ("value", 1), "BOOLEAN": ("value", 1), "INT8": ("value", 1),
    "FLOAT_VECTOR": ("vector", 3), "FLOAT2": ("vector", 2), "FLOAT_COLOR": ("color", 4),
    "BYTE_COLOR": ("color", 4), "INT32_2D": ("value", 2), "QUATERNION": ("value", 4),
}


def _grab(collection, attr, width, dtype):
    import numpy as np

    out = np.empty(len(collection) * width, dtype=dtype)
    collection.foreach_get(attr, out)
    return out.tobytes()


def object_fingerprint(obj, with_addon_data=False):
    """All of a mesh object the user made, as comparable values.

    Without with_addon_data, the add-on's own property group is left out: it
    is the add-on's storage, which clear unsets.
    """
    import numpy as np

    mesh = obj.data
    attributes = []
    for attr in mesh.attributes:
        if attr.name.startswith(".") or attr.name == "position":  # positions are "vertices"
            continue
        field = ATTRIBUTE_FIELDS.get(attr.data_type)
        data = b""
        if field is not None:
            kind = np.int32 if attr.data_type in ("INT", "INT8", "INT32_2D") else np.float32
            if attr.data_type == "BOOLEAN":
                kind = bool
            try:
                data = _grab(attr.data, field[0], field[1], kind)
            except Exception:
                data = b"?"
        attributes.append((attr.name, attr.domain, attr.data_type, data))
    keys = sorted(k for k in obj.keys() if with_addon_data or k != "curved_glass")
    return {
        "vertices": _grab(mesh.vertices, "co", 3, np.float32),
        "edges": _grab(mesh.edges, "vertices", 2, np.int32),
        "loops": _grab(mesh.loops, "vertex_index", 1, np.int32),
        "polygons": _grab(mesh.polygons, "loop_start", 1, np.int32),
        "attributes": sorted(attributes),
        "uv_maps": [(uv.name, uv.active, uv.active_render) for uv in mesh.uv_layers],
        "mesh_materials": [m.name if m else None for m in mesh.materials],
        "slots": [(s.link, s.material.name if s.material else None) for s in obj.material_slots],
        "modifiers": [(m.name, m.type, m.show_viewport, m.show_render) for m in obj.modifiers],
        "keys": keys,
        "custom": sorted((k, repr(obj[k])) for k in keys if k != "curved_glass"),
    }


def diff_fingerprints(before, after):
    return [key for key in sorted(set(before) | set(after)) if before.get(key) != after.get(key)]


# ---------------------------------------------------------------------------
# the harness
# ---------------------------------------------------------------------------

SHARED = "shared with glass that was deleted"


class Model:
    """What the harness believes the file holds; copied with each undo step."""

    def __init__(self):
        self.user = {kind: set() for kind in KINDS}
        self.orphans = {kind: set() for kind in KINDS}
        self.expected = {}  # mesh object name -> fingerprint, or None where the topology was edited
        self.others = set()  # non-mesh objects the harness made
        self.sample_added = False


ACTION_WEIGHTS = {
    "add_glass": 7, "delete_object": 2.5, "duplicate_glass": 1, "rename_glass": 1,
    "facetize": 12, "facetize_invoke": 1.5, "clear": 5, "update": 6, "render_animation": 0.25,
    "add_sample": 0.08, "glass_setting": 7, "scene_setting": 4, "toggle_live": 3,
    "move_camera": 6, "camera_kind": 1.2, "transform_glass": 5, "edit_vertices": 2,
    "edit_topology": 0.6, "edit_world": 2.5, "frame_change": 5, "delete_addon_data": 0.8,
    "undo": 3, "redo": 2, "save_reload": 1.2, "reregister": 0.8, "check_current": 2,
}
UNDOABLE = {"add_glass", "delete_object", "duplicate_glass", "rename_glass", "facetize", "facetize_invoke",
            "clear", "add_sample", "glass_setting", "scene_setting", "toggle_live", "move_camera",
            "camera_kind", "transform_glass", "edit_vertices", "edit_topology", "edit_world",
            "delete_addon_data"}


class Fuzzer:
    def __init__(self, seed, workdir, addon, echo=None, verbose=False, weights=None):
        import bpy

        self.bpy = bpy
        self.seed = seed
        self.rng = random.Random(seed)
        self.workdir = pathlib.Path(workdir)
        self.workdir.mkdir(parents=True, exist_ok=True)
        self.addon = addon
        self.verbose = verbose
        self.echo = echo
        self.weights = dict(ACTION_WEIGHTS, **(weights or {}))
        self.capture = Capture(echo)
        self.timers = FakeTimers()
        self.timers.install(bpy)
        self.counter = 0
        self.step_index = 0
        self.history = collections.deque(maxlen=40)
        self.checks = collections.Counter()
        self.actions = collections.Counter()
        self.outcomes = collections.Counter()
        self.refusals = collections.Counter()
        self.notes = collections.Counter()
        self.action_ms = collections.defaultdict(float)
        self.model = Model()
        self.undo_stack = []
        self.undo_pointer = -1
        self.undo_run = 0
        self.registered = False
        self.class_names = set()
        self.last_report = ""
        self.saved_file = None
        self.saved_model = None
        self.saved_atlases = []
        self.trail = None
        self.sample_scenes = ["paper_room"]

    # --- small helpers -------------------------------------------------------

    def name(self, prefix):
        self.counter += 1
        return f"{prefix} {self.counter}"

    def note(self, text):
        self.notes[text] += 1

    def fail(self, message):
        raise FuzzFailure(message)

    def data_names(self):
        bpy = self.bpy
        return {kind: {idb.name for idb in getattr(bpy.data, kind)} for kind in KINDS}

    def remember_new(self, before):
        after = self.data_names()
        for kind in KINDS:
            self.model.user[kind] |= after[kind] - before[kind]

    def scene(self):
        return self.bpy.context.scene

    def meshes(self):
        objects = self.bpy.data.objects
        return [objects[n] for n in sorted(self.model.expected) if n in objects]

    def is_glass(self, obj):
        return (obj is not None and obj.type == "MESH" and obj.is_property_set("curved_glass")
                and len(obj.curved_glass.facet_data) > 0)

    def glass(self):
        return [o for o in self.bpy.data.objects if self.is_glass(o)]

    def select(self, objects, active=None):
        view_layer = self.bpy.context.view_layer
        names = {o.name for o in objects}
        for obj in view_layer.objects:
            obj.select_set(obj.name in names)
        if active is None and objects:
            active = objects[0]
        if active is not None and view_layer.objects.get(active.name) is None:
            active = None
        view_layer.objects.active = active

    def random_selection(self, prefer_glass=False):
        rng = self.rng
        pool = list(self.scene().objects)
        if not pool:
            return []
        meshes = [o for o in pool if o.name in self.model.expected]
        glass = [o for o in pool if self.is_glass(o)]
        roll = rng.random()
        if prefer_glass and glass and roll < 0.6:
            chosen = rng.sample(glass, rng.randint(1, min(3, len(glass))))
        elif meshes and roll < 0.85:
            chosen = rng.sample(meshes, rng.randint(1, min(3, len(meshes))))
        elif roll < 0.93:
            chosen = rng.sample(pool, rng.randint(1, min(3, len(pool))))
        else:
            chosen = []
        active = rng.choice(chosen) if chosen and rng.random() < 0.9 else None
        self.select(chosen, active)
        return chosen

    # --- the file ------------------------------------------------------------

    def reset_file(self):
        bpy = self.bpy
        bpy.ops.wm.read_factory_settings(use_empty=True)
        self.timers.clear_nonpersistent()  # as Blender does on every file load
        self.model = Model()
        scene = self.scene()
        scene.render.engine = "BLENDER_WORKBENCH"
        scene.render.resolution_x, scene.render.resolution_y = 16, 12
        scene.render.resolution_percentage = 100
        scene.render.filepath = str(self.workdir / "render" / "frame_")
        scene.render.image_settings.file_format = "PNG"
        scene.frame_start, scene.frame_end = 1, 2
        bpy.context.preferences.edit.undo_steps = 256
        cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
        scene.collection.objects.link(cam)
        cam.location = (0.0, -4.0, 1.5)
        cam.rotation_euler = (math.radians(90), 0.0, 0.0)
        scene.camera = cam
        scene.world = bpy.data.worlds.new("World")
        scene.world.color = (0.2, 0.3, 0.5)
        light = bpy.data.objects.new("Lamp", bpy.data.lights.new("Lamp", "POINT"))
        light.data.energy = 400
        light.location = (1.0, -5.0, 3.0)
        scene.collection.objects.link(light)
        self._box("Box", (0.0, -6.5, 1.0), (0.8, 0.2, 0.1))
        ball = self._box("Ball", (1.0, -5.5, 2.0), (0.1, 0.7, 0.2), size=0.3)
        for frame, z in ((1, 2.2), (10, 0.4)):
            ball.location.z = z
            ball.keyframe_insert("location", frame=frame)
        floor = self._mesh("Floor", [(-8, -12, 0), (8, -12, 0), (8, 8, 0), (-8, 8, 0)], [(0, 1, 2, 3)])
        floor.data.materials.append(self._material("Floor Paint", (0.5, 0.5, 0.45)))
        # Reflected objects instanced from a collection.
        props = bpy.data.collections.new("Props")
        self._box("Prop", (0.0, 0.0, 0.0), (0.9, 0.9, 0.1), size=0.2, collection=props)
        holder = bpy.data.objects.new("Props Instance", None)
        holder.instance_type = "COLLECTION"
        holder.instance_collection = props
        holder.location = (-1.5, -6.0, 1.0)
        scene.collection.objects.link(holder)
        self.model.user = self.data_names()
        self.model.others = {"Camera", "Lamp", "Props Instance"}
        self.start_undo()

    def _material(self, name, color):
        mat = self.bpy.data.materials.new(name)
        mat.diffuse_color = (*color, 1.0)
        return mat

    def _mesh(self, name, positions, faces, edges=(), collection=None):
        bpy = self.bpy
        mesh = bpy.data.meshes.new(name)
        mesh.from_pydata([tuple(map(float, p)) for p in positions], list(edges),
                         [tuple(map(int, f)) for f in faces])
        mesh.update()
        obj = bpy.data.objects.new(name, mesh)
        (collection or self.scene().collection).objects.link(obj)
        return obj

    def _box(self, name, location, color, size=0.5, collection=None):
        s = size
        corners = [(x, y, z) for z in (-s, s) for y in (-s, s) for x in (-s, s)]
        faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
        obj = self._mesh(name, corners, faces, collection=collection)
        obj.location = location
        obj.data.materials.append(self._material(f"{name} Paint", color))
        return obj

    # --- undo bookkeeping ------------------------------------------------------

    def start_undo(self):
        self.bpy.ops.ed.undo_push(message="start")
        self.undo_stack = [copy.deepcopy(self.model)]
        self.undo_pointer = 0

    def push_undo(self, message):
        self.bpy.ops.ed.undo_push(message=message)
        del self.undo_stack[self.undo_pointer + 1:]
        self.undo_stack.append(copy.deepcopy(self.model))
        self.undo_pointer += 1
        if len(self.undo_stack) > 200:
            # Blender keeps at most preferences.edit.undo_steps; stay well inside it.
            drop = len(self.undo_stack) - 200
            del self.undo_stack[:drop]
            self.undo_pointer -= drop

    # --- the loop --------------------------------------------------------------

    MAX_USER_OBJECTS = 30  # past this, additions become deletions: a steady state for long runs

    def pick_action(self):
        names = sorted(self.weights)
        weights = [self.weights[n] for n in names]
        action = self.rng.choices(names, weights)[0]
        objects = self.bpy.data.objects
        mine = sum(1 for n in self.model.user["objects"] if n in objects)
        if action in ("add_glass", "duplicate_glass", "add_sample") and mine >= self.MAX_USER_OBJECTS:
            action = "delete_object"
        return action

    def step(self):
        action = self.pick_action()
        self.step_index += 1
        self.history.append(f"{self.step_index}: {action}")
        if self.trail is not None:
            # Written before the step runs: after a crash, the last line names it.
            self.trail.write(f"{self.step_index}: {action}\n")
            self.trail.flush()
        start = time.perf_counter()
        problem = None
        with self.capture:
            try:
                detail = getattr(self, "act_" + action)()
                if detail:
                    self.history[-1] += f" {detail}"
                if action in UNDOABLE:
                    self.push_undo(action)
                    self.undo_run = 0
                self.event_loop(run_timers=self.rng.random() < 0.75)
                self.check_ui()
                self.check_invariants()
            except Exception as error:
                problem = error
        text = self.capture.text
        if problem is not None:
            tail = text[-3000:]
            if isinstance(problem, FuzzFailure):
                raise FuzzFailure(f"{problem}\n--- output of the step ---\n{tail}") from None
            raise FuzzFailure(f"an exception escaped into the harness during '{action}':\n"
                              f"{''.join(traceback.format_exception(problem))}\n--- output ---\n{tail}") from None
        failed = failure_in(text)
        if failed:
            self.fail(f"a Python error was printed during '{action}':\n{failed}")
        for warning in WARNING_LINE.findall(text) if "Warning" in text else ():
            self.note(warning.strip()[:160])
        self.checks["no traceback printed"] += 1
        self.actions[action] += 1
        self.action_ms[action] += (time.perf_counter() - start) * 1000.0
        if self.verbose:
            print(self.history[-1], flush=True)

    def event_loop(self, run_timers=True):
        """What Blender's event loop would do between two user actions."""
        bpy = self.bpy
        if not self.registered:
            return
        bpy.context.view_layer.update()  # depsgraph_update_post handlers
        if run_timers:
            self.timers.run()
        if self.timers.errors:
            error = self.timers.errors[0]
            self.timers.errors.clear()
            self.fail(f"an exception escaped a timer:\n{error}")

    def run(self, steps, on_progress=None):
        with self.capture:
            self.register()
            self.reset_file()
            self.check_invariants()
        failed = failure_in(self.capture.text)
        if failed:
            self.fail(f"a Python error was printed while setting up:\n{failed}")
        for _ in range(steps):
            self.step()
            if on_progress is not None:
                on_progress(self)
        return self.summary()

    def summary(self):
        return {
            "seed": self.seed,
            "steps": self.step_index,
            "invariant_checks": sum(self.checks.values()),
            "checks": dict(self.checks),
            "actions": dict(self.actions),
            "outcomes": dict(self.outcomes),
            "refusals": dict(self.refusals.most_common(40)),
            "notes": dict(self.notes.most_common(20)),
            "action_ms": {k: round(v, 1) for k, v in self.action_ms.items()},
            "timer_calls": self.timers.calls,
        }

    # --- operators -------------------------------------------------------------

    def call_op(self, name, *args, **props):
        """Run bpy.ops.curved_glass.<name>; check its outcome; return 'FINISHED' or 'CANCELLED'."""
        outcome = run_operator(self.bpy, name, *args, **props)
        sys.stdout.write(outcome.output)  # into the step's capture, for the traceback scan
        self.checks["operator outcome"] += 1
        if outcome.problem:
            self.fail(outcome.problem)
        if outcome.status == "CANCELLED":
            self.outcomes[f"{name}: CANCELLED ({outcome.kind})"] += 1
            self.refusals[f"{name}: {self.normalise(outcome.message)}"] += 1
        else:
            self.outcomes[f"{name}: FINISHED"] += 1
        self.last_report = outcome.message
        return outcome.status

    @staticmethod
    def normalise(message):
        message = re.sub(r"'[^']*'", "'…'", message)
        message = re.sub(r"\d+(\.\d+)?", "N", message)
        return message.strip()[:110]

    def glass_state(self):
        """Everything a refused operator must leave alone."""
        state = {}
        for obj in self.bpy.data.objects:
            if obj.type != "MESH":
                continue
            entry = {"mesh": object_fingerprint(obj, with_addon_data=True)}
            if obj.is_property_set("curved_glass"):
                s = obj.curved_glass
                entry["settings"] = (len(s.facet_data), s.image.name if s.image else None,
                                     s.material.name if s.material else None,
                                     s.collection.name if s.collection else None,
                                     s.facets, s.method, round(s.tolerance, 5), s.projection, s.resolution,
                                     [(i.camera.name if i.camera else None, tuple(i.tile)) for i in s.facet_data])
            state[obj.name] = entry
        return {"data": self.data_names(), "objects": state}

    def act_facetize(self, invoke=False):
        rng = self.rng
        chosen = self.random_selection()
        chosen_names = [o.name for o in chosen]  # facetize may remove selected facet cameras
        props = {}
        if not invoke:
            props = {
                "facets": rng.choice([0, 0, 1, 2, 3, 4, 6, 8, 12, 16, 300, rng.randint(0, 16)]),
                "method": rng.choice(["STRIPS", "STRIPS", "CLUSTER"]),
                "tolerance": rng.choice([0.01, 0.5, 1.0, 1.0, 5.0, 20.0, 45.0, 90.0]),
                "projection": rng.choice(["WINDOW", "PAPER"]),
                "resolution": rng.choice([8, 12, 16, 16, 24, 32, 0, 4, 5000]),
            }
        before = self.glass_state()
        owned_before = self.owned()
        sets_before = {o.curved_glass.image.name for o in chosen if self.is_glass(o) and o.curved_glass.image}
        outcome = self.call_op("facetize", "INVOKE_DEFAULT", **props) if invoke else self.call_op("facetize", **props)
        objects = self.bpy.data.objects
        targets = [objects[n] for n in chosen_names if n in objects and objects[n].type == "MESH"]
        if outcome == "FINISHED":
            self.checks["facetize: targets became glass"] += 1
            for obj in targets:
                if not self.is_glass(obj):
                    self.fail(f"facetize FINISHED but '{obj.name}' is not glass")
            owned_after, names = self.owned(), self.data_names()
            held = self.held_by_orphan_meshes()
            lost = {k: sorted((owned_before[k] - owned_after[k] - held[k]) & names[k]) for k in KINDS}
            lost = {k: v for k, v in lost.items() if v}
            self.checks["facetize leaves no data of earlier sets"] += 1
            if lost:
                self.fail(f"facetize of {sorted(sets_before)} left data no glass owns: {lost}")
        else:
            self.checks["refused facetize changed nothing"] += 1
            after = self.glass_state()
            if after != before:
                self.fail("a refused facetize changed the file: " + self.describe_change(before, after))
        return f"{chosen_names} {props} -> {outcome}"

    def known(self, bug, datablocks):
        """A known bug left these datablocks behind: fail when strict, else tolerate them."""
        self.notes[f"known bug hit: {bug}"] += 1
        if STRICT:
            self.fail(f"known bug {bug}: {KNOWN_BUGS[bug]}: {datablocks}")
        for kind, names in datablocks.items():
            self.model.orphans[kind] |= set(names)

    def act_facetize_invoke(self):
        return self.act_facetize(invoke=True)

    def describe_change(self, before, after):
        lines = []
        for kind in KINDS:
            added = after["data"][kind] - before["data"][kind]
            gone = before["data"][kind] - after["data"][kind]
            if added or gone:
                lines.append(f"{kind}: +{sorted(added)} -{sorted(gone)}")
        for name in sorted(set(before["objects"]) | set(after["objects"])):
            b, a = before["objects"].get(name), after["objects"].get(name)
            if b != a:
                keys = diff_fingerprints(b["mesh"], a["mesh"]) if a and b else ["object"]
                if a and b and b.get("settings") != a.get("settings"):
                    keys.append("settings")
                lines.append(f"{name}: {keys}")
        return "; ".join(lines)

    def act_clear(self):
        chosen = self.random_selection(prefer_glass=True)
        chosen_names = [o.name for o in chosen]  # clear may remove selected facet cameras
        targets = [o for o in chosen if self.is_glass(o)]
        names = [o.name for o in targets]
        owned_before = self.owned()
        outcome = self.call_op("clear")
        if outcome == "FINISHED":
            self.checks["clear: glass no longer facetized"] += 1
            for name in names:
                obj = self.bpy.data.objects.get(name)
                if obj is not None and self.is_glass(obj):
                    self.fail(f"clear FINISHED but '{name}' is still glass")
            if not self.glass():
                self.checks["clear: nothing of the add-on remains"] += 1
                remaining = {k: owned_before[k] & self.data_names()[k] for k in KINDS}
                held = self.held_by_orphan_meshes()
                remaining = {k: v - self.model.user[k] - self.model.orphans[k] - held[k] for k, v in remaining.items()}
                remaining = {k: v for k, v in remaining.items() if v}
                if remaining:
                    self.fail(f"after clearing all glass, add-on data remains: {remaining}")
        return f"{chosen_names} -> {outcome}"

    def act_update(self):
        outcome = self.call_op("update")
        if outcome == "FINISHED":
            self.check_finite_atlases()
            if self.rng.random() < 0.5:
                self.check_redraw_equivalence()
        return outcome

    def check_finite_atlases(self):
        import numpy as np

        self.checks["atlas texels finite"] += 1
        for name, (image_name, pixels) in self.atlas_pixels().items():
            if np.isfinite(pixels).all():
                continue
            flat = [o.name for o in self.scene().objects if min(abs(v) for v in o.matrix_world.to_scale()) == 0.0]
            self.fail(f"the atlas '{image_name}' of '{name}' has {int((~np.isfinite(pixels)).sum())} non-finite "
                      f"values (objects with a zero scale: {flat})")

    def act_render_animation(self):
        scene = self.scene()
        scene.frame_start, scene.frame_end = 1, self.rng.choice([1, 2])
        outcome = self.call_op("render_animation")
        if "Render Result" in self.bpy.data.images:
            self.bpy.data.images.remove(self.bpy.data.images["Render Result"])
        return outcome

    def act_add_sample(self):
        if self.model.sample_added:
            return "skipped (one per run)"
        before = self.data_names()
        # The façade is 200 objects: it would slow every later step. Only the room here.
        scene_name = self.rng.choice(self.sample_scenes)
        props = {"scene_name": scene_name}
        if scene_name == "paper_room":
            props["radius_cm"] = self.rng.choice([0.0, 30.0, 80.0])
        outcome = self.call_op("add_sample", **props)
        self.remember_new(before)
        for obj in self.bpy.data.objects:
            if obj.name in self.model.user["objects"] and obj.name not in self.model.expected:
                if obj.type == "MESH" and obj.name not in before["objects"]:
                    self.model.expected[obj.name] = object_fingerprint(obj)
                elif obj.type != "MESH":
                    self.model.others.add(obj.name)
        self.model.sample_added = True
        return f"{props} -> {outcome}"

    # --- user edits ------------------------------------------------------------

    def act_add_glass(self):
        import numpy as np
        from surfaces import cylinder_panel, flat_panel

        rng = self.rng
        bpy = self.bpy
        before = self.data_names()
        kind = rng.choices(["curved", "flat", "dome", "triangle", "empty", "wire", "sliver", "curve", "text",
                            "empty_object"], [8, 5, 3, 2, 1, 1, 1, 1, 0.5, 1])[0]
        name = self.name("Glass")
        obj = None
        if kind == "curved":
            positions, quads = cylinder_panel(rng.uniform(0.7, 3.0), segments=rng.randint(2, 10),
                                              height=rng.uniform(0.5, 1.2), concave=rng.random() < 0.8)
            obj = self._mesh(name, positions, quads)
        elif kind == "flat":
            positions, quads = flat_panel(nx=rng.randint(1, 3), ny=rng.randint(1, 2))
            obj = self._mesh(name, positions, quads)
        elif kind == "dome":
            n = 3
            grid = [(x, 0.25 * (x * x + z * z), z) for z in np.linspace(-0.5, 0.5, n + 1)
                    for x in np.linspace(-0.5, 0.5, n + 1)]
            faces = [(j * (n + 1) + i, j * (n + 1) + i + 1, (j + 1) * (n + 1) + i + 1, (j + 1) * (n + 1) + i)
                     for j in range(n) for i in range(n)]
            obj = self._mesh(name, grid, faces)
        elif kind == "triangle":
            obj = self._mesh(name, [(0, 0, 0), (1, 0, 0), (0, 0, 1)], [(0, 2, 1)])
        elif kind == "empty":
            obj = self._mesh(name, [], [])
        elif kind == "wire":
            obj = self._mesh(name, [(0, 0, 0), (1, 0, 0), (1, 0, 1)], [], edges=[(0, 1), (1, 2)])
        elif kind == "sliver":
            obj = self._mesh(name, [(0, 0, 0), (1, 0, 0), (2, 0, 0)], [(0, 1, 2)])
        elif kind == "curve":
            curve = bpy.data.curves.new(name, "CURVE")
            spline = curve.splines.new("POLY")
            spline.points.add(2)
            for point, co in zip(spline.points, ((0, 0, 0, 1), (1, 0, 0.5, 1), (2, 0, 0, 1))):
                point.co = co
            curve.extrude = 0.2
            obj = bpy.data.objects.new(name, curve)
            self.scene().collection.objects.link(obj)
        elif kind == "text":
            font = bpy.data.curves.new(name, "FONT")
            font.body = "Glas"
            obj = bpy.data.objects.new(name, font)
            self.scene().collection.objects.link(obj)
        else:
            obj = bpy.data.objects.new(name, None)
            self.scene().collection.objects.link(obj)
        obj.location = (rng.uniform(-1.0, 1.0), rng.uniform(-0.5, 2.0), rng.uniform(1.0, 2.0))
        if rng.random() < 0.3:
            obj.rotation_euler = (rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), rng.uniform(-0.8, 0.8))
        if obj.type == "MESH":
            self._decorate(obj)
            obj.curved_glass.resolution = rng.choice([8, 12, 16])
            if rng.random() < 0.2:
                obj.curved_glass.facets = rng.randint(0, 8)
        self.remember_new(before)
        if obj.type == "MESH":
            self.model.expected[obj.name] = object_fingerprint(obj)
        else:
            self.model.others.add(obj.name)
        return f"{kind} '{obj.name}'"

    def _decorate(self, obj):
        """What a user's glass may already carry: UV maps, materials, modifiers, properties."""
        import numpy as np

        rng = self.rng
        mesh = obj.data
        if rng.random() < 0.6:
            uv = mesh.uv_layers.new(name="UVMap")
            values = np.array([rng.random() for _ in range(len(mesh.loops) * 2)], dtype=np.float32)
            if len(values):
                uv.data.foreach_set("uv", values)
            if rng.random() < 0.3:
                second = mesh.uv_layers.new(name="Lightmap")
                second.active_render = True
                if rng.random() < 0.5:
                    mesh.uv_layers.active_index = 1
        slots = rng.choice([0, 1, 1, 2])
        for index in range(slots):
            mesh.materials.append(self._material(self.name("User Glass"), (0.6, 0.8, 0.9)))
        if slots and rng.random() < 0.3:
            obj.material_slots[0].link = "OBJECT"
            obj.material_slots[0].material = self._material(self.name("Object Glass"), (0.9, 0.9, 1.0))
        if slots == 2 and len(mesh.polygons) > 1:
            mesh.polygons[0].material_index = 1
        modifier = rng.choice([None, None, None, "BEVEL", "DISPLACE", "SOLIDIFY", "WEIGHTED_NORMAL"])
        if modifier:
            mod = obj.modifiers.new(modifier.title(), modifier)
            if modifier == "BEVEL":
                mod.width = 0.002
            elif modifier == "DISPLACE":
                mod.strength = 0.01
            elif modifier == "SOLIDIFY":
                mod.thickness = 0.004
        if rng.random() < 0.3:
            obj["note"] = "user data"
        if rng.random() < 0.2 and len(mesh.vertices):
            attr = mesh.attributes.new("wetness", "FLOAT", "POINT")
            attr.data.foreach_set("value", np.linspace(0, 1, len(mesh.vertices), dtype=np.float32))

    def pick_mesh(self, glass_only=False):
        candidates = [o for o in self.meshes() if not glass_only or self.is_glass(o)]
        return self.rng.choice(candidates) if candidates else None

    def owned_by(self, obj):
        owned = {kind: set() for kind in KINDS}
        settings = obj.curved_glass
        if settings.image is not None:
            owned["images"].add(settings.image.name)
        if settings.material is not None:
            owned["materials"].add(settings.material.name)
        cams = [item.camera for item in settings.facet_data if item.camera is not None]
        cams += [o for o in obj.children if FACET_CAMERA_KEY in o.keys()]
        for cam in cams:
            owned["objects"].add(cam.name)
            if cam.data is not None:
                owned["cameras"].add(cam.data.name)
        return owned

    def held_by_orphan_meshes(self):
        """Materials (and their atlases) still used by meshes whose objects the user deleted.

        Blender keeps such meshes until the file is saved and reopened; the add-on
        cannot remove a material they use, nor its image. Tolerated, like them.
        """
        held = {kind: set() for kind in KINDS}
        for mesh in self.bpy.data.meshes:
            if mesh.users == 0:
                for mat in mesh.materials:
                    if mat is not None:
                        held["materials"].add(mat.name)
                        for node in (mat.node_tree.nodes if mat.node_tree else ()):
                            if getattr(node, "image", None) is not None:
                                held["images"].add(node.image.name)
        return held

    def owned(self):
        owned = {kind: set() for kind in KINDS}
        for obj in self.glass():
            for kind, names in self.owned_by(obj).items():
                owned[kind] |= names
        return owned

    def act_delete_object(self):
        rng = self.rng
        bpy = self.bpy
        left = sorted(n for n in self.model.orphans["collections"] if n in bpy.data.collections)
        if left and rng.random() < 0.2:
            # Tidying the outliner: a camera collection left by glass deleted without clearing.
            bpy.data.collections.remove(bpy.data.collections[left[0]])
            return f"collection '{left[0]}'"
        # The user's objects, and cameras left behind by glass deleted without clearing.
        pool = [o for o in bpy.data.objects
                if o.name in self.model.user["objects"] or o.name in self.model.orphans["objects"]]
        if not pool:
            return "nothing to delete"
        glass = [o for o in pool if self.is_glass(o)]
        obj = rng.choice(glass) if glass and rng.random() < 0.5 else rng.choice(pool)
        name = obj.name
        orphaned = self.owned_by(obj) if self.is_glass(obj) else None
        data = obj.data
        if orphaned is not None and data is not None:
            for other in bpy.data.objects:
                if other is not obj and other.data == data and other.name in self.model.expected:
                    # Its linked duplicate keeps the glass's mesh data: nothing can clear it now.
                    self.model.expected[other.name] = SHARED
                    self.note("deleting facetized glass leaves its add-on data on a linked duplicate")
        bpy.data.objects.remove(obj)
        if data is not None and data.users == 0 and rng.random() < 0.5:
            getattr(bpy.data, _collection_of(data)).remove(data)
        self.model.expected.pop(name, None)
        self.model.others.discard(name)
        if orphaned is not None:
            # Its data may stay: its mesh, if kept, still uses the material.
            for kind in KINDS:
                self.model.orphans[kind] |= orphaned[kind]
            self.note("a facetized glass was deleted without clearing: its data may stay as orphans")
        return f"'{name}'"

    def act_duplicate_glass(self):
        obj = self.pick_mesh()
        if obj is None:
            return "no mesh"
        before = self.data_names()
        linked = self.rng.random() < 0.3
        copy_obj = obj.copy()
        if not linked:
            copy_obj.data = obj.data.copy()
        copy_obj.name = self.name("Copy")
        self.scene().collection.objects.link(copy_obj)
        copy_obj.location.x += 0.3
        self.remember_new(before)
        expected = self.model.expected.get(obj.name)
        if self.is_glass(obj) or expected == SHARED:
            self.model.expected[copy_obj.name] = copy.deepcopy(expected)
        else:
            self.model.expected[copy_obj.name] = object_fingerprint(copy_obj)
        return f"'{obj.name}' -> '{copy_obj.name}' ({'linked' if linked else 'full'}{', glass' if self.is_glass(obj) else ''})"

    def act_rename_glass(self):
        obj = self.pick_mesh()
        if obj is None:
            return "no mesh"
        old = obj.name
        new = self.name(self.rng.choice(["Glas/..\\ß 🚀", "Fenster", "Vitre ÉÈ", "窓", "a.b"]))
        obj.name = new
        new = obj.name
        self.model.expected[new] = self.model.expected.pop(old)
        self.model.user["objects"].discard(old)
        self.model.user["objects"].add(new)
        return f"'{old}' -> '{new}'"

    def act_glass_setting(self):
        rng = self.rng
        candidates = self.meshes()
        if not candidates:
            return "no mesh"
        obj = rng.choice(candidates)
        settings = obj.curved_glass
        prop, value = self.random_property_value(settings)
        if prop is None:
            return "no settable property"
        setattr(settings, prop, value)
        return f"'{obj.name}'.{prop} = {value!r}"

    def act_scene_setting(self):
        settings = self.scene().curved_glass
        prop, value = self.random_property_value(settings, skip={"live"})
        if prop is None:
            return "no settable property"
        setattr(settings, prop, value)
        return f"scene.{prop} = {value!r}"

    STATE_PROPS = {"facet_data", "material_backup", "image", "material", "collection", "atlas_size", "owns_uv_map",
                   "status", "rna_type", "name"}

    def random_property_value(self, group, skip=()):
        rng = self.rng
        props = [p for p in group.bl_rna.properties
                 if p.identifier not in self.STATE_PROPS and p.identifier not in skip and not p.is_readonly
                 and not p.identifier.startswith(("last_", "previous_", "owns_"))
                 and p.type in ("BOOLEAN", "INT", "FLOAT", "ENUM")]
        if not props:
            return None, None
        prop = rng.choice(props)
        ident = prop.identifier
        if prop.type == "BOOLEAN":
            return ident, rng.random() < 0.5
        if prop.type == "ENUM":
            return ident, rng.choice(prop.enum_items.keys())
        if prop.type == "INT":
            if ident == "resolution":
                return ident, rng.choice([8, 12, 16, 24, 0, -5])  # 0 and -5 are clamped to 8
            if ident == "active_glass_index":
                return ident, rng.randint(-2, 30)
            low, high = max(prop.hard_min, -10), min(prop.soft_max, 32)
            return ident, rng.choice([rng.randint(low, max(low, high)), prop.hard_min, high + 100 if high < 100 else high])
        size = getattr(prop, "array_length", 0)
        low, high = prop.soft_min, prop.soft_max
        values = [rng.uniform(low, high) for _ in range(max(size, 1))]
        if rng.random() < 0.15:
            values = [rng.choice([-1e9, 1e9, 0.0, prop.hard_min, prop.hard_max]) for _ in values]
        return ident, tuple(values) if size else values[0]

    def act_toggle_live(self):
        settings = self.scene().curved_glass
        settings.live = not settings.live
        return f"live = {settings.live}"

    def act_move_camera(self):
        from mathutils import Vector

        rng = self.rng
        cam = self.scene().camera
        if cam is None:
            return "no camera"
        roll = rng.random()
        if roll < 0.7:
            cam.location = (rng.uniform(-2, 2), rng.uniform(-6, -1.5), rng.uniform(0.5, 2.5))
            cam.rotation_euler = (math.radians(90) + rng.uniform(-0.3, 0.3), 0.0, rng.uniform(-0.5, 0.5))
        elif roll < 0.85:
            glass = self.glass()
            if glass:
                # The eye right in (or behind) a pane's plane.
                obj = rng.choice(glass)
                offset = Vector((rng.uniform(-1, 1), rng.uniform(-0.01, 0.01) if rng.random() < 0.5
                                 else rng.uniform(0.2, 2), 0.0))
                cam.location = obj.matrix_world.translation + obj.matrix_world.to_3x3() @ offset
        else:
            cam.location = (rng.uniform(-50, 50), rng.uniform(-50, 50), rng.uniform(-50, 50))
            cam.rotation_euler = (rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-3, 3))
        return tuple(round(v, 2) for v in cam.location)

    def act_camera_kind(self):
        rng = self.rng
        bpy = self.bpy
        scene = self.scene()
        cam = scene.camera
        roll = rng.random()
        if cam is not None and cam.type == "CAMERA" and roll < 0.45:
            cam.data.type = rng.choice(["PERSP", "PERSP", "ORTHO", "PANO"])
            cam.data.lens = rng.choice([15.0, 35.0, 50.0, 200.0])
            return f"type {cam.data.type}, lens {cam.data.lens}"
        if roll < 0.6:
            scene.camera = None
            return "no scene camera"
        if roll < 0.75:
            others = [o for o in scene.objects if o.name in self.model.others and o.type != "CAMERA"]
            if others:
                scene.camera = rng.choice(others)
                return f"scene camera is the {scene.camera.type.lower()} '{scene.camera.name}'"
        before = self.data_names()
        new = bpy.data.objects.new(self.name("Camera"), bpy.data.cameras.new(self.name("Lens")))
        scene.collection.objects.link(new)
        new.location = (rng.uniform(-1, 1), -4.0, 1.5)
        new.rotation_euler = (math.radians(90), 0.0, 0.0)
        scene.camera = new
        self.remember_new(before)
        self.model.others.add(new.name)
        return f"new camera '{new.name}'"

    def act_transform_glass(self):
        rng = self.rng
        obj = self.pick_mesh()
        if obj is None:
            return "no mesh"
        roll = rng.random()
        if roll < 0.4:
            obj.location = (rng.uniform(-1.5, 1.5), rng.uniform(-1, 2.5), rng.uniform(0.5, 2.5))
        elif roll < 0.7:
            obj.rotation_euler = tuple(rng.uniform(-math.pi, math.pi) for _ in range(3))
        elif roll < 0.92:
            obj.scale = tuple(rng.choice([-1.0, 1.0]) * rng.uniform(0.3, 2.0) for _ in range(3))
        else:
            obj.scale = (rng.choice([0.0, 1e-9, 1.0]), 1.0, rng.choice([1.0, 1e6]))
        return f"'{obj.name}' loc {tuple(round(v, 2) for v in obj.location)} scale {tuple(round(v, 2) for v in obj.scale)}"

    def act_edit_vertices(self):
        import numpy as np

        obj = self.pick_mesh()
        if obj is None or len(obj.data.vertices) == 0:
            return "no mesh with vertices"
        mesh = obj.data
        co = np.empty(len(mesh.vertices) * 3, dtype=np.float32)
        mesh.vertices.foreach_get("co", co)
        co += np.array([self.rng.uniform(-0.02, 0.02) for _ in range(len(co))], dtype=np.float32)
        mesh.vertices.foreach_set("co", co)
        mesh.update()
        # This object and any linked duplicate share these vertices.
        for other in self.bpy.data.objects:
            if other.data == mesh and isinstance(self.model.expected.get(other.name), dict):
                self.model.expected[other.name]["vertices"] = co.tobytes()
        return f"'{obj.name}'"

    def act_edit_topology(self):
        import bmesh

        obj = self.pick_mesh()
        if obj is None or len(obj.data.polygons) < 2:
            return "no mesh with faces"
        mesh = obj.data
        bm = bmesh.new()
        bm.from_mesh(mesh)
        bm.faces.ensure_lookup_table()
        if self.rng.random() < 0.5:
            bmesh.ops.delete(bm, geom=[bm.faces[0]], context="FACES_ONLY")
            what = "deleted a face"
        else:
            bmesh.ops.subdivide_edges(bm, edges=list(bm.edges)[:2], cuts=1, use_grid_fill=False)
            what = "subdivided"
        bm.to_mesh(mesh)
        bm.free()
        mesh.update()
        for other in self.bpy.data.objects:
            if other.data == mesh and other.name in self.model.expected and self.model.expected[other.name] != SHARED:
                self.model.expected[other.name] = None  # only the add-on's own data is checked from now on
        return f"'{obj.name}' {what}"

    def act_edit_world(self):
        rng = self.rng
        bpy = self.bpy
        roll = rng.random()
        if roll < 0.3:
            box = bpy.data.objects.get("Box")
            if box is not None:
                box.location = (rng.uniform(-2, 2), rng.uniform(-8, -5), rng.uniform(0.3, 2.5))
                return "moved the box"
        if roll < 0.55:
            mat = bpy.data.materials.get("Box Paint")
            if mat is not None:
                mat.diffuse_color = (rng.random(), rng.random(), rng.random(), 1.0)
                return "repainted the box"
        if roll < 0.75:
            lamp = bpy.data.objects.get("Lamp")
            if lamp is not None:
                lamp.data.energy = rng.choice([0.0, 100.0, 800.0])
                return "changed the lamp"
        if roll < 0.9 and self.scene().world is not None:
            self.scene().world.color = (rng.random(), rng.random(), rng.random())
            return "changed the world colour"
        holder = bpy.data.objects.get("Props Instance")
        if holder is not None:
            holder.location.x = rng.uniform(-2, 2)
            return "moved the instanced props"
        return "nothing"

    def act_frame_change(self):
        frame = self.rng.choice([1, 2, 5, 10, 14, -3, 250])
        self.scene().frame_set(frame)
        return f"frame {frame}"

    def act_delete_addon_data(self):
        rng = self.rng
        bpy = self.bpy
        glass = self.glass()
        if not glass:
            return "no glass"
        obj = rng.choice(glass)
        settings = obj.curved_glass
        choice = rng.choice(["camera", "camera", "image", "unparent", "material"])
        if choice == "camera":
            cams = [i.camera for i in settings.facet_data if i.camera is not None]
            if cams:
                cam = rng.choice(cams)
                name = cam.name
                if cam.data is not None:
                    self.model.orphans["cameras"].add(cam.data.name)  # as any deleted object's data
                bpy.data.objects.remove(cam)
                return f"deleted camera '{name}'"
        if choice == "image" and settings.image is not None:
            # Shared or not: the set makes one new atlas for all its glass at the next update.
            name = settings.image.name
            bpy.data.images.remove(settings.image)
            return f"deleted atlas '{name}'"
        if choice == "unparent":
            cams = [i.camera for i in settings.facet_data if i.camera is not None and i.camera.parent is not None]
            if cams:
                cam = rng.choice(cams)
                cam.parent = None
                return f"cleared the parent of camera '{cam.name}'"
        if choice == "material" and settings.material is not None:
            name = settings.material.name
            for other in glass:
                if other.curved_glass.material == settings.material and not other.curved_glass.material_backup:
                    # Clear cannot tell the slot it added from one the user emptied:
                    # only the add-on's own data are checked on this glass from now on.
                    # So does every object sharing its mesh (linked duplicates): the slot is the mesh's.
                    sharing = [o.name for o in bpy.data.objects if o.data is not None and o.data == other.data]
                    for name_ in sharing:
                        if isinstance(self.model.expected.get(name_), dict):
                            self.model.expected[name_] = None
                            self.note("the glass material of slotless glass was deleted: its added slot may stay")
            bpy.data.materials.remove(settings.material)
            return f"deleted material '{name}'"
        return "nothing deleted"

    # --- undo, files, registration ---------------------------------------------

    def act_undo(self):
        if self.undo_pointer <= 0 or self.undo_run >= 12:
            return "nothing to undo"
        try:
            self.bpy.ops.ed.undo()
        except RuntimeError as error:
            self.fail(f"ed.undo refused with {self.undo_pointer} steps on the stack: {error}")
        self.undo_pointer -= 1
        self.undo_run += 1
        self.model = copy.deepcopy(self.undo_stack[self.undo_pointer])
        self.checks["undo restores the model"] += 1
        return f"to step {self.undo_pointer}"

    def act_redo(self):
        if self.undo_pointer >= len(self.undo_stack) - 1:
            return "nothing to redo"
        try:
            self.bpy.ops.ed.redo()
        except RuntimeError as error:
            self.fail(f"ed.redo refused with {len(self.undo_stack) - 1 - self.undo_pointer} steps to redo: {error}")
        self.undo_pointer += 1
        self.model = copy.deepcopy(self.undo_stack[self.undo_pointer])
        self.checks["redo restores the model"] += 1
        return f"to step {self.undo_pointer}"

    def atlas_pixels(self):
        """Pixels of the atlases of enabled glass, by the name of one glass using each."""
        import numpy as np

        out = {}
        for obj in sorted(self.glass(), key=lambda o: o.name):
            image = obj.curved_glass.image
            if image is None or not obj.curved_glass.enabled or image.name in {v[0] for v in out.values()}:
                continue
            if obj.name not in self.scene().objects:
                continue
            width, height = image.size
            pixels = np.empty(width * height * 4, dtype=np.float32)
            image.pixels.foreach_get(pixels)
            # Only texels inside some pane's tile are ever shown; the rest of the
            # atlas is padding that nothing samples.
            shown = np.zeros((height, width), dtype=bool)
            for member in self.glass():
                if member.curved_glass.image == image:
                    for item in member.curved_glass.facet_data:
                        x, y, w, h = item.tile
                        shown[max(y, 0):y + h, max(x, 0):x + w] = True
            pixels = np.where(np.repeat(shown.ravel(), 4), pixels, 0.0).astype(np.float32)
            out[obj.name] = (image.name, pixels)
        return out

    def forget_previous_frames(self):
        runtime = sys.modules.get(PACKAGE + ".scene.runtime")
        previous = getattr(getattr(runtime, "RUNTIME", None), "previous", None)
        if isinstance(previous, dict):
            previous.clear()

    def full_redraw_flags(self):
        """Scene settings that make an update redraw every pane (where the add-on has them)."""
        settings = self.scene().curved_glass
        saved = {}
        for name, value in (("use_dirty", False), ("use_culling", False)):
            if name in settings.bl_rna.properties:
                saved[name] = getattr(settings, name)
                setattr(settings, name, value)
        return saved

    def restore_flags(self, saved):
        settings = self.scene().curved_glass
        for name, value in saved.items():
            setattr(settings, name, value)

    def compare_atlases(self, before, after, atol, what, atol_for=None):
        """atol_for(glass name), when given, is the tolerance for that glass's atlas instead of atol."""
        import numpy as np

        for name, (image_name, pixels) in before.items():
            limit = atol if atol_for is None else atol_for(name)
            if name not in after:
                continue
            other = after[name][1]
            if other.shape != pixels.shape:
                self.fail(f"{what}: the atlas of '{name}' changed size ({pixels.size // 4} -> {other.size // 4} px)")
            both_nan = np.isnan(other) & np.isnan(pixels)
            difference = np.where(both_nan, 0.0, np.abs(other - pixels))
            worst = float(np.max(np.nan_to_num(difference, nan=np.inf))) if pixels.size else 0.0
            if not worst <= limit:
                self.fail(f"{what}: the atlas of '{name}' differs by up to {worst:.4g} (tolerance {limit})")

    def check_redraw_equivalence(self):
        """An update that redraws only changes shows what one that redraws everything does."""
        settings = self.scene().curved_glass
        if "use_dirty" not in settings.bl_rna.properties or not settings.use_dirty:
            return
        incremental = self.atlas_pixels()
        settings.use_dirty = False
        try:
            outcome = self.call_op("update")
        finally:
            settings.use_dirty = True
        if outcome == "FINISHED":
            self.checks["incremental update == full redraw"] += 1
            # 2e-3: a pane's gutter row can differ by ~1e-3 when it was not redrawn (reported; seed
            # 20240607, step 4970 of the soak); a stale pane differs by far more.
            self.compare_atlases(incremental, self.atlas_pixels(), 2e-3, "redraw only changes vs redraw all")

    def act_check_current(self):
        """With Live on, once the event loop ran, the reflection is current.

        Then: an update that redraws only what changed gives what one that
        redraws everything does.
        """
        scene = self.scene()
        if not scene.curved_glass.live or not self.glass():
            return "live is off or no glass"
        self.event_loop(run_timers=True)
        live = self.atlas_pixels()
        if self.call_op("update") != "FINISHED":
            return "update refused"
        self.checks["live keeps reflections current"] += 1
        recent = list(self.history)[-6:-1]
        # Blender's own viewport draw (the Viewport draw mode) is not bit-stable: its first redraw
        # after an object is deleted differs from the next by one float16 step (1.2e-4; seed
        # 20240607, step 6450 of the soak), with every input of ours the same. A stale pane
        # differs by far more.
        images = {o.curved_glass.image.name for o in self.glass()
                  if o.curved_glass.image is not None and o.curved_glass.draw_mode == "VIEWPORT"}
        # Two sets drawn by Blender's viewport draw show each other with their materials, so each one's
        # atlas holds the other's as it was when it was drawn: one update after a change differs from the
        # next wherever the other changed (seed 20240607, step 5742 of the soak: 0.0034). Not compared.
        mutual = len(images) > 1
        if mutual:
            self.note("two Viewport draw mode sets show each other: their atlases are not compared")
            live = {name: value for name, value in live.items() if value[0] not in images}

        def tolerance(name):
            return 2e-3 if live[name][0] in images else 1e-5

        try:
            self.compare_atlases(live, self.atlas_pixels(), 1e-5, "live mode left a stale reflection", tolerance)
        except FuzzFailure as failure:
            raise FuzzFailure(f"{failure}; the actions before: {recent}") from None
        self.check_redraw_equivalence()
        return "current"

    def act_save_reload(self):
        bpy = self.bpy
        path = str(self.workdir / "fuzz.blend")
        glass = self.glass()
        saved_flags = self.full_redraw_flags() if glass else {}
        before = {}
        # An animated object moved by hand (not keyed) keeps its place on save; whether
        # opening the file puts it back on its animation depends on Blender's version
        # (5.3 does, 4.2 and 4.5 do not; seed 66, step 18). Put it back first, as a frame change does.
        self.scene().frame_set(self.scene().frame_current)
        # Panes not drawn (eye in their plane, culled) keep what they showed before,
        # which a reopened file has never seen: draw from scratch, as after reopening.
        self.forget_previous_frames()
        if glass and self.call_op("update") == "FINISHED":
            before = self.atlas_pixels()
        self.restore_flags(saved_flags)
        # Atlases that were drawn (dirty) or packed before must be packed after; one
        # never drawn is a plain generated image, which the file recreates as it was.
        with_data = [image.name for image in bpy.data.images if image.get(ATLAS_KEY) and image.users
                     and image.has_data and (image.is_dirty or image.packed_file is not None)]
        bpy.ops.wm.save_as_mainfile(filepath=path, check_existing=False)
        self.checks["save packs the atlas"] += 1
        for name in with_data:
            if bpy.data.images[name].packed_file is None:
                self.fail(f"the atlas '{name}' was not packed on save")
        self.saved_atlases = with_data
        self.saved_file = path
        self.saved_model = copy.deepcopy(self.model)
        bpy.ops.wm.open_mainfile(filepath=path)
        self.timers.clear_nonpersistent()
        self.model = copy.deepcopy(self.saved_model)
        self.start_undo()
        after = self.atlas_pixels()
        self.checks["the packed atlas reads back"] += 1
        self.compare_atlases(before, after, 2e-3, "atlas after reopening")
        if before:
            saved_flags = self.full_redraw_flags()
            try:
                outcome = self.call_op("update")
            finally:
                self.restore_flags(saved_flags)
            if outcome == "FINISHED":
                self.checks["save, reopen, update: same reflection"] += 1
                # Blender's own viewport draw (the Viewport draw mode) is not bit-stable across a
                # reopen either: its first redraw differs by float16 steps (2.4e-4; seed 55, step 218).
                viewport = {o.curved_glass.image.name for o in self.glass()
                            if o.curved_glass.image is not None and o.curved_glass.draw_mode == "VIEWPORT"}
                self.compare_atlases(before, self.atlas_pixels(), 1e-5, "update after reopening",
                                     lambda name: 2e-3 if before[name][0] in viewport else 1e-5)
        return f"{len(before)} atlas(es) compared"

    def register(self):
        self.addon.register()
        self.registered = True
        bpy = self.bpy
        if not self.class_names:
            self.class_names = addon_class_names(bpy)

    def addon_leftovers(self):
        bpy = self.bpy
        left = []
        for name in dir(bpy.app.handlers):
            handlers = getattr(bpy.app.handlers, name)
            if isinstance(handlers, list):
                left += [f"handler {name}:{f.__name__}" for f in handlers
                         if getattr(f, "__module__", "").startswith(PACKAGE)]
        left += [f"timer {f.__name__}" for f in self.timers.ours()]
        left += [f"class {n}" for n in self.class_names if hasattr(bpy.types, n)]
        for type_name in ("Object", "Scene", "Mesh", "Material", "Image", "Camera", "Collection", "WindowManager"):
            if "curved_glass" in getattr(bpy.types, type_name).bl_rna.properties:
                left.append(f"property {type_name}.curved_glass")
        if "curved_glass" in dir(bpy.ops) and dir(bpy.ops.curved_glass):
            left += [f"operator curved_glass.{n}" for n in dir(bpy.ops.curved_glass)]
        for menu in ("VIEW3D_MT_object", "VIEW3D_MT_add"):
            funcs = getattr(getattr(bpy.types, menu).draw, "_draw_funcs", [])
            left += [f"menu entry {menu}:{f.__name__}" for f in funcs
                     if getattr(f, "__module__", "").startswith(PACKAGE)]
        return left

    def act_reregister(self):
        bpy = self.bpy
        self.addon.unregister()
        self.registered = False
        self.checks["unregister leaves nothing behind"] += 1
        left = self.addon_leftovers()
        if left:
            self.fail(f"after unregister() these remain: {left}")
        detail = "unregistered"
        if self.saved_file and self.rng.random() < 0.3:
            # A file saved with the add-on opens where it is not installed.
            probe = Capture(None)
            with probe:
                bpy.ops.wm.open_mainfile(filepath=self.saved_file)
                self.timers.clear_nonpersistent()
                bpy.context.view_layer.update()
                bpy.context.scene.frame_set(bpy.context.scene.frame_current)
            sys.stdout.write(probe.text)
            self.checks["opens without the add-on"] += 1
            for name in self.saved_atlases:
                image = bpy.data.images.get(name)
                if image is None or image.packed_file is None:
                    self.fail(f"without the add-on, the atlas '{name}' of the saved file is missing or not packed")
            self.register()
            detail += ", opened the last save without it, registered again"
            self.model = copy.deepcopy(self.saved_model)
            self.start_undo()
        else:
            self.register()
        self.checks["register again works"] += 1
        for cls_name in self.class_names:
            if not hasattr(bpy.types, cls_name):
                self.fail(f"after registering again, {cls_name} is missing")
        self.call_op("update") if self.glass() else None
        return detail

    # --- UI --------------------------------------------------------------------

    def check_ui(self):
        if self.registered:
            draw_ui(self.bpy, self.class_names, self.checks)

    # --- invariants ------------------------------------------------------------

    def check_invariants(self):
        bpy = self.bpy
        if not self.registered:
            self.fail("the add-on is not registered between steps")
        model = self.model
        # No datablock the add-on made outlives its glass.
        owned = self.owned()
        names = self.data_names()
        # A tolerated orphan material (its glass was deleted, its mesh kept) may
        # hold an atlas the add-on drew since: that atlas goes with it.
        for mat in bpy.data.materials:
            if mat.name in model.orphans["materials"] and mat.node_tree is not None:
                for node in mat.node_tree.nodes:
                    if getattr(node, "image", None) is not None:
                        model.orphans["images"].add(node.image.name)
        held = self.held_by_orphan_meshes()
        leaks = {}
        for kind in KINDS:
            extra = (names[kind] - model.user[kind] - owned[kind] - model.orphans[kind] - held[kind]
                     - BLENDER_OWNED.get(kind, set()))
            if kind == "images":
                extra = {n for n in extra if bpy.data.images[n].type not in ("RENDER_RESULT", "COMPOSITING")}
            if extra:
                leaks[kind] = sorted(extra)
        self.checks["no stray datablocks"] += 1
        if leaks:
            self.fail(f"datablocks neither the user's nor owned by facetized glass: {leaks}")
        # Meshes that are not glass are exactly as the user left them.
        glass_meshes = {o.data.name for o in self.glass()}
        for name, expected in sorted(model.expected.items()):
            obj = bpy.data.objects.get(name)
            if obj is None or obj.type != "MESH" or self.is_glass(obj):
                continue
            if obj.data.name in glass_meshes:
                # A linked duplicate of facetized glass: its mesh is the glass's.
                self.notes["a mesh shared with facetized glass carries the glass's data"] += 1
                continue
            if expected == SHARED:
                continue
            self.checks["non-glass meshes untouched / restored"] += 1
            if expected is None:
                mesh = obj.data
                if FACET_ATTRIBUTE in mesh.attributes or UV_MAP in mesh.uv_layers:
                    self.fail(f"'{name}' is not glass but still has the add-on's {FACET_ATTRIBUTE} / {UV_MAP}")
                continue
            now = object_fingerprint(obj)
            if now != expected:
                differs = diff_fingerprints(expected, now)
                self.fail(f"'{name}' differs from what the user made: {differs}")
        # Each handler is in its list once.
        for handler_name in dir(bpy.app.handlers):
            handlers = getattr(bpy.app.handlers, handler_name)
            if isinstance(handlers, list):
                ours = [f for f in handlers if getattr(f, "__module__", "").startswith(PACKAGE)]
                if len(ours) != len(set(ours)):
                    self.fail(f"a handler is registered twice in {handler_name}")
        self.checks["handlers registered once"] += 1


def _collection_of(idblock):
    import bpy

    for kind, cls in (("meshes", bpy.types.Mesh), ("curves", bpy.types.Curve), ("cameras", bpy.types.Camera),
                      ("lights", bpy.types.Light)):
        if isinstance(idblock, cls):
            return kind
    return "meshes"


# ---------------------------------------------------------------------------
# command line: one seed, in this process
# ---------------------------------------------------------------------------

def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--workdir", default=None)
    parser.add_argument("--json", default=None, help="write the summary here")
    parser.add_argument("--verbose", action="store_true")
    args = parser.parse_args(argv)
    workdir = args.workdir or tempfile.mkdtemp(prefix=f"cgr-fuzz-{args.seed}-")
    sys.path.insert(0, str(HERE))
    start = time.perf_counter()
    # A crash's Python stack goes to a file of its own: fds 1 and 2 are captured during steps.
    import faulthandler

    crash_log = open(os.path.join(workdir, "crash.txt"), "w")
    faulthandler.enable(file=crash_log, all_threads=False)
    addon = import_addon()
    fuzzer = Fuzzer(args.seed, workdir, addon, verbose=args.verbose)
    fuzzer.trail = open(os.path.join(workdir, "trail.txt"), "w", encoding="utf-8")
    summary = {"seed": args.seed, "failure": None}
    code = 0
    try:
        summary.update(fuzzer.run(args.steps))
    except Exception as error:  # FuzzFailure, or anything that escaped into the harness
        code = 1
        kind = "invariant failed" if isinstance(error, FuzzFailure) else "exception escaped"
        text = str(error) if isinstance(error, FuzzFailure) else traceback.format_exc()
        summary.update(fuzzer.summary())
        summary["failure"] = (f"seed {args.seed}, step {fuzzer.step_index}: {kind}: {text}\n"
                              f"last actions:\n  " + "\n  ".join(fuzzer.history) +
                              f"\nreplay: {sys.executable} tests/fuzz_actions.py --seed {args.seed} "
                              f"--steps {fuzzer.step_index} --verbose")
        print("FUZZ FAILURE " + summary["failure"], flush=True)
    summary["elapsed_s"] = round(time.perf_counter() - start, 2)
    summary["peak_rss_kb"] = peak_rss_kb()
    if args.json:
        with open(args.json, "w") as out:
            json.dump(summary, out, indent=1, sort_keys=True)
    print(f"fuzz seed {args.seed}: {summary.get('steps', 0)} steps, {summary.get('invariant_checks', 0)} invariant "
          f"checks, {summary['elapsed_s']} s, {'FAILED' if code else 'ok'}", flush=True)
    sys.stdout.flush()
    sys.stderr.flush()
    # bpy can hang in its exit handlers; nothing is left to clean up.
    os._exit(code)


if __name__ == "__main__":
    main()
