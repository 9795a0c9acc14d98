"""A world the panes cannot draw node by node, baked by Cycles into an equirectangular sky, once per change.

An architect's exterior is mostly lit by a Sky Texture, and glass reflects
it. Its models (Nishita, Hosek-Wilkie, Blender 5's scattering models)
differ per Blender version, and users mix skies, gradients and Light Path
tricks freely, so the world is not rebuilt here: the same Blender renders
it (scene/world_bake_worker.py, in a process of its own, so that a render
in progress or the user's scene is never touched), and the result is drawn
as an HDRI is (core.sky.Sky). A bake is kept per state of the world's
nodes: a still sky is baked once; an animated one at each frame it changes.
"""

import atexit
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import traceback
from collections import OrderedDict

import bpy
import numpy as np

from ..core import sky as core_sky

WORKER = os.path.join(os.path.dirname(os.path.abspath(__file__)), "world_bake_worker.py")
BAKE_WIDTH = 1024  # 0.35 degrees a texel: finer than a pane texel sees the sky at 256 texels a pane
BAKE_SAMPLES = 4  # a sky is smooth: the samples only anti-alias the sun's disc
TIMEOUT_S = 120.0
KEEP = 4  # bakes kept: a sky flipped between a few states (undo, a keyed change) is not baked again
# A bake's folder is named for the Blender process it belongs to (its pid), so that one left by a Blender that
# was killed or crashed while it baked (about 12 MB) is found and removed by the next bake.
FOLDER_PREFIX = "cgr_world_"
_OWNED_FOLDER = re.compile(re.escape(FOLDER_PREFIX) + r"(\d+)_")

POLL_SECONDS = 0.2  # how often Live looks for a bake running in the background
RETRY_S = 30.0  # a failed bake (a busy or full machine) is tried again after this, not at every update

_bakes = OrderedDict()  # world key -> (Sky or None, note)
_latest = {}  # world name -> its last good (Sky, note): what Live shows while a newer bake runs
_failed_at = {}  # world key -> when its bake failed (time.monotonic)
_job = None  # the BakeJob running in the background, if any
LISTENERS = []  # called once a background bake is kept (scene/handlers.py: Live redraws)
_NODE_BASE = None


def _node_base():
    global _NODE_BASE
    if _NODE_BASE is None:
        _NODE_BASE = {p.identifier for p in bpy.types.Node.bl_rna.properties}
    return _NODE_BASE


STRUCT_DEPTH = 4  # how deep a node's structs are read (a Color Ramp's elements, a curve's points)


def _value(value, depth=0):
    """A hashable stand-in for an RNA value: numbers and strings as they are (a NaN as a word: it equals no
    other, and the key would never be found again), arrays as tuples, IDs by state, structs by their
    properties (a Color Ramp, a curve mapping, a texture node's colour mapping)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else repr(value)
    if value is None or isinstance(value, (bool, int, str)):
        return value
    if isinstance(value, bpy.types.Image):
        return ("image", value.name_full, value.filepath_raw, tuple(value.size), value.is_dirty, value.source)
    if isinstance(value, bpy.types.ID):
        return ("id", value.name_full)
    if isinstance(value, bpy.types.bpy_struct):
        return _struct(value, depth + 1)
    try:
        return tuple(_value(v, depth + 1) for v in value)
    except TypeError:
        return type(value).__name__


def _struct(struct, depth):
    if depth > STRUCT_DEPTH:
        return type(struct).__name__
    return tuple((p.identifier, _value(getattr(struct, p.identifier, None), depth))
                 for p in struct.bl_rna.properties if p.identifier != "rna_type")


def _tree_key(tree, seen):
    """The state of a node tree and the groups it uses: every node's settings, inputs, outputs (a Value or
    RGB node keeps its value there) and links."""
    if tree is None or tree.name_full in seen:
        return None
    seen.add(tree.name_full)
    base = _node_base()
    nodes = []
    for node in tree.nodes:
        settings = tuple((p.identifier, _value(getattr(node, p.identifier, None)))
                         for p in node.bl_rna.properties if p.identifier not in base and p.type != "COLLECTION")
        sockets = tuple((s.identifier, s.is_linked, _value(getattr(s, "default_value", None)))
                        for s in (*node.inputs, *node.outputs))
        group = _tree_key(node.node_tree, seen) if node.type == "GROUP" else None
        nodes.append((node.name, node.bl_idname, node.mute, settings, sockets, group))
    links = tuple((link.from_node.name, link.from_socket.identifier, link.to_node.name, link.to_socket.identifier,
                   link.is_muted) for link in tree.links)
    return tuple(nodes), links


def _trees(tree, found):
    """tree and the node groups it uses, each once."""
    if tree is not None and tree not in found:
        found.append(tree)
        for node in tree.nodes:
            if node.type == "GROUP":
                _trees(node.node_tree, found)
    return found


def _animated(world):
    """Whether the world's nodes (or their groups) are keyed or driven: the bake is then the frame's."""
    return any(tree.animation_data is not None
               and (tree.animation_data.action is not None or len(tree.animation_data.drivers))
               for tree in _trees(world.node_tree, []))


def world_key(world, frame):
    """What the bake of world depends on: its nodes' state, and the frame where they are animated (their
    values are read from the file's data, which a render's frame may not have written back)."""
    visibility = getattr(world, "cycles_visibility", None)
    return (world.name_full, bpy.app.version, _tree_key(world.node_tree, set()),
            _value(visibility) if visibility is not None else None, float(frame) if _animated(world) else None)


def _command(arguments):
    """The bake's command line: this Blender's binary, or under the bpy module (no binary) its Python."""
    if bpy.app.binary_path:
        return [bpy.app.binary_path, "-b", "--factory-startup", "--python-exit-code", "1", "--python", WORKER,
                "--", *arguments]
    return [sys.executable, WORKER, "--", *arguments]


def _last_line(text):
    lines = [line for line in text.splitlines() if line.strip()]
    tagged = [line.split("CGR_BAKE_ERROR:", 1)[1].strip() for line in lines if "CGR_BAKE_ERROR:" in line]
    return (tagged or lines or ["no output"])[-1][:200]


def _write_world(world, path):
    """Write world to the .blend at path; returns the name the worker finds it under.

    A world linked from a library would be written as a link to it: a local copy is written instead,
    then removed.
    """
    if world.library is None:
        bpy.data.libraries.write(path, {world}, path_remap="ABSOLUTE", compress=False)
        return world.name
    copy = world.copy()
    try:
        name = copy.name
        bpy.data.libraries.write(path, {copy}, path_remap="ABSOLUTE", compress=False)
    finally:
        bpy.data.worlds.remove(copy)
    return name


def _process_ended(pid):
    """Whether no process has the id pid (POSIX); False where that cannot be told."""
    try:
        os.kill(pid, 0)  # signal 0: only asks whether it exists
    except ProcessLookupError:
        return True
    except OSError:  # someone else's process
        return False
    return False


def remove_stale_folders():
    """Remove the bake folders of Blender processes that ended without removing theirs; returns how many.

    Not on Windows, where os.kill(pid, 0) would signal the process, not ask about it.
    """
    if os.name == "nt":
        return 0
    base, removed = tempfile.gettempdir(), 0
    try:
        names = os.listdir(base)
    except OSError:
        return 0
    for name in names:
        owner = _OWNED_FOLDER.match(name)
        pid = int(owner.group(1)) if owner is not None else None
        if pid is None or pid == os.getpid() or not _process_ended(pid):
            continue
        shutil.rmtree(os.path.join(base, name), ignore_errors=True)
        removed += 1
    return removed


class BakeJob:
    """One bake in its own process: the world written to a temporary folder, the worker started on it."""

    def __init__(self, key, world, frame, what, width=BAKE_WIDTH, samples=BAKE_SAMPLES):
        self.key, self.world_name, self.what = key, world.name_full, what
        self.shape = (width // 2, width, 4)
        remove_stale_folders()
        self.folder = tempfile.mkdtemp(prefix=f"{FOLDER_PREFIX}{os.getpid()}_")
        self.target = os.path.join(self.folder, "world.npy")
        self.log_path = os.path.join(self.folder, "log.txt")
        self.started = time.perf_counter()
        try:
            source = os.path.join(self.folder, "world.blend")
            name = _write_world(world, source)
            # The worker's Blender keeps its own temporary folder in this one: it ends without removing it.
            env = {**os.environ, "TMPDIR": self.folder, "TEMP": self.folder, "TMP": self.folder}
            with open(self.log_path, "w") as log:
                self.process = subprocess.Popen(
                    _command([source, name, repr(float(frame)), self.target, str(width), str(width // 2),
                              str(samples)]), stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                    env=env, creationflags=getattr(subprocess, "CREATE_NO_WINDOW", 0))
        except (OSError, RuntimeError, ValueError, ReferenceError) as error:
            self.stop()
            raise RuntimeError(str(error).splitlines()[0][:200] if str(error) else type(error).__name__) from error

    def running(self):
        return self.process.poll() is None and time.perf_counter() - self.started < TIMEOUT_S

    def seconds(self):
        return time.perf_counter() - self.started

    def finish(self):
        """(height, width, 4) float32 pixels, bottom row first, once the worker ends (waiting for it); the
        process and its folder are gone after. RuntimeError with the worker's last line where it failed."""
        try:
            try:
                self.process.wait(timeout=max(TIMEOUT_S - self.seconds(), 0.0))
            except subprocess.TimeoutExpired as error:
                raise RuntimeError(f"no bake after {TIMEOUT_S:.0f} s") from error
            if self.process.returncode < 0:  # killed: out of memory, or by hand
                raise RuntimeError(f"its Blender process was stopped by signal {-self.process.returncode}")
            if self.process.returncode != 0 or not os.path.exists(self.target):
                with open(self.log_path, errors="replace") as log:
                    raise RuntimeError(_last_line(log.read()))
            pixels = np.load(self.target)
        except (OSError, ValueError) as error:  # the log or the pixels unreadable
            raise RuntimeError(str(error).splitlines()[0][:200] if str(error) else type(error).__name__) from error
        finally:
            self.stop()
        if pixels.shape != self.shape:
            raise RuntimeError(f"the bake wrote {pixels.shape}, not {self.shape}")
        return np.nan_to_num(pixels, nan=0.0, posinf=0.0, neginf=0.0).astype(np.float32)

    def stop(self):
        """End the process if it still runs, and remove its folder."""
        process = getattr(self, "process", None)
        if process is not None and process.poll() is None:
            process.kill()
            process.wait()
        shutil.rmtree(self.folder, ignore_errors=True)


def _failed(key, what, error):
    _failed_at[key] = time.monotonic()
    return (None, f"The world's {what} could not be baked for reflections ({error}): reflected as the "
                  f"Background's own colour")


def _keep(key, result):
    _bakes[key] = result
    while len(_bakes) > KEEP:
        _bakes.popitem(last=False)
    return result


def _finished(job):
    """Keep what the job baked under its key: (Sky or None, note)."""
    try:
        texels = job.finish()
    except RuntimeError as error:
        return _keep(job.key, _failed(job.key, job.what, error))
    sky = core_sky.Sky(None, np.eye(4), 1.0, core_sky.reduced(texels), ("baked",) + job.key, texels)
    result = (sky, f"The world's {job.what} is reflected from a {texels.shape[1]} x {texels.shape[0]} bake by "
                   f"Cycles, made again when the world changes ({job.seconds():.1f} s)")
    _latest[job.world_name] = result
    return _keep(job.key, result)


def _watch():
    """A timer: once the running bake ends, keep its result and tell the listeners (Live redraws)."""
    global _job
    if _job is None:
        return None
    if _job.running():
        return POLL_SECONDS
    job, _job = _job, None
    if _finished(job)[0] is None and not bpy.app.timers.is_registered(_tell_listeners):
        # Failed (a busy machine, a killed process): Live asks again once the failure may be tried again.
        bpy.app.timers.register(_tell_listeners, first_interval=RETRY_S + POLL_SECONDS)
    _tell_listeners()
    return None


def _tell_listeners():
    for listener in list(LISTENERS):
        try:
            listener()
        except Exception:  # a timer must never raise into Blender
            traceback.print_exc()
    return None


def baked_sky(world, frame, what, wait=True):
    """(core.sky.Sky or None, note): world baked (what: the node the world shows, in words), or why not.

    wait False (Live in the UI): a bake not made yet runs in the background, the last bake of the world
    (or None) is returned meanwhile, and LISTENERS are called once it is kept; a newer state of the world
    replaces a bake still running, so a dragged slider is baked where it stops.
    """
    global _job
    key = world_key(world, frame)
    if key in _bakes and (_bakes[key][0] is not None or time.monotonic() - _failed_at.get(key, 0.0) < RETRY_S):
        _bakes.move_to_end(key)
        return _bakes[key]
    stopped = _job is not None and _job.key != key
    if stopped:
        _job.stop()
        _job = None
    if _job is None:
        try:
            _job = BakeJob(key, world, frame, what)
        except RuntimeError as error:
            return _keep(key, _failed(key, what, error))
    if wait:
        job, _job = _job, None
        result = _finished(job)
        if stopped:
            # Another world's (or state's) bake was stopped for this one: Live asks again for what it shows
            # (helper 29: a second scene's bake stopped by an Update of the first stayed unbaked). Not where
            # Live itself replaces a bake: two scenes' Live would stop each other's without end.
            _tell_listeners()
        return result
    if not bpy.app.timers.is_registered(_watch):
        bpy.app.timers.register(_watch, first_interval=POLL_SECONDS)
    last = _latest.get(world.name_full)
    shown = "the world's last bake" if last is not None else "the Background's own colour"
    return (last[0] if last is not None else None,
            f"The world's {what} is being baked for reflections: they show {shown} meanwhile")


def forget():
    """Drop the bakes and end one still running (a new file, unregister)."""
    global _job
    if _job is not None:
        _job.stop()
        _job = None
    for timer in (_watch, _tell_listeners):
        if bpy.app.timers.is_registered(timer):
            bpy.app.timers.unregister(timer)
    _bakes.clear()
    _latest.clear()
    _failed_at.clear()


atexit.register(forget)  # a bake still running when Blender quits leaves no process or folder behind
