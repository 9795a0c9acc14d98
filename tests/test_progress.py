"""Progress and cancelling: Update across many glass sets, Render Animation frame by frame.

Under the bpy module there is no window, so operators run their exec paths
(synchronously); the modal path of Render Animation is driven here by
calling its own methods with a fake window manager and fake events, as the
event loop would.
"""

import math
import types

import pytest

bpy = pytest.importorskip("bpy")

from blender_support import fresh_file, mesh_object, select_only  # noqa: E402
from surfaces import flat_panel  # noqa: E402


class FakeWindowManager:
    """Records what an operator asks of the window manager."""

    def __init__(self):
        self.calls = []
        self.timers = []

    def progress_begin(self, low, high):
        self.calls.append(("begin", low, high))

    def progress_update(self, value):
        self.calls.append(("update", value))

    def progress_end(self):
        self.calls.append(("end",))

    def event_timer_add(self, step, window=None):
        timer = object()
        self.timers.append(timer)
        return timer

    def event_timer_remove(self, timer):
        self.timers.remove(timer)

    def modal_handler_add(self, operator):
        self.calls.append(("modal",))


class FakeWorkspace:
    def __init__(self):
        self.status = []

    def status_text_set(self, text):
        self.status.append(text)


def fake_context(scene):
    return types.SimpleNamespace(scene=scene, window=object(), window_manager=FakeWindowManager(),
                                 workspace=FakeWorkspace(),
                                 evaluated_depsgraph_get=bpy.context.evaluated_depsgraph_get)


def driver(operator_class):
    """An object that runs an operator's own methods, with its reports recorded."""
    namespace = {name: value for name, value in vars(operator_class).items()
                 if callable(value) or isinstance(value, (staticmethod, classmethod))}
    namespace["report"] = lambda self, kind, message: self.reports.append((set(kind), message))
    instance = type("Driver", (), namespace)()
    instance.reports = []
    return instance


def panels_scene(count=3):
    """A camera and `count` separate flat panes, each facetized as its own glass set."""
    fresh_file()
    scene = bpy.context.scene
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    cam.location = (0.0, -2.0, 1.0)
    cam.rotation_euler = (math.radians(90), 0.0, 0.0)
    scene.camera = cam
    mesh_object("Box", [(x, y, z) for z in (0, 1) for y in (-4, -3) for x in (-1, 1)],
                [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)])
    panes = []
    for index in range(count):
        positions, quads = flat_panel(width=0.5, height=0.5, nx=1, ny=1, centre=(-0.8 + 0.8 * index, 1.0, 1.0))
        pane = mesh_object(f"Pane {index}", positions, quads)
        select_only(pane)
        assert bpy.ops.curved_glass.facetize(facets=1, resolution=16) == {"FINISHED"}
        panes.append(pane)
    return scene, panes


def test_update_moves_the_progress_bar_once_per_glass_set(addon):
    from curved_glass_reflections.operators.update import CURVED_GLASS_OT_update

    scene, panes = panels_scene(3)
    op = driver(CURVED_GLASS_OT_update)
    context = fake_context(scene)
    assert op.execute(context) == {"FINISHED"}
    assert context.window_manager.calls == [("begin", 0, 3), ("update", 1), ("update", 2), ("update", 3), ("end",)]
    assert any("Updated 3 glass object(s)" in message for _kind, message in op.reports)
    # And through Blender's own operator call.
    assert bpy.ops.curved_glass.update() == {"FINISHED"}


def animation_scene(tmp_path, frames=4):
    scene, panes = panels_scene(1)
    scene.render.engine = "BLENDER_WORKBENCH"
    scene.render.resolution_x, scene.render.resolution_y = 32, 24
    scene.render.image_settings.file_format = "PNG"
    scene.render.filepath = str(tmp_path / "frame_")
    scene.frame_start, scene.frame_end = 1, frames
    box = bpy.data.objects["Box"]
    for frame in range(1, frames + 1):
        box.location.x = 0.2 * frame
        box.keyframe_insert("location", frame=frame)
    scene.frame_set(3)
    return scene


def test_render_animation_exec_renders_every_frame_and_restores_the_frame(addon, tmp_path):
    scene = animation_scene(tmp_path)
    assert bpy.ops.curved_glass.render_animation() == {"FINISHED"}
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"frame_{f:04d}.png" for f in range(1, 5)]
    assert scene.frame_current == 3


def test_render_animation_modal_step_and_escape(addon, tmp_path):
    from curved_glass_reflections.operators.render_animation import CURVED_GLASS_OT_render_animation

    scene = animation_scene(tmp_path, frames=5)
    op = driver(CURVED_GLASS_OT_render_animation)
    context = fake_context(scene)
    wm = context.window_manager
    assert op._start_modal(context, range(1, 6)) == {"RUNNING_MODAL"}
    assert len(wm.timers) == 1 and ("modal",) in wm.calls
    timer, escape = types.SimpleNamespace(type="TIMER"), types.SimpleNamespace(type="ESC")
    # Events that are not the timer pass through and render nothing.
    assert op.modal(context, types.SimpleNamespace(type="MOUSEMOVE")) == {"PASS_THROUGH"}
    assert list(tmp_path.iterdir()) == []
    assert op.modal(context, timer) == {"RUNNING_MODAL"}
    assert op.modal(context, timer) == {"RUNNING_MODAL"}
    assert scene.frame_current == 2, "the frame being rendered"
    assert "frame 2 of 5" in context.workspace.status[-1] and "Esc" in context.workspace.status[-1]
    assert op.modal(context, escape) == {"CANCELLED"}
    # Cancelled cleanly: whole frames written, nothing partial, the frame back, no timer, no progress bar.
    assert sorted(p.name for p in tmp_path.iterdir()) == ["frame_0001.png", "frame_0002.png"]
    assert scene.frame_current == 3
    assert wm.timers == [] and wm.calls[-1] == ("end",)
    assert ("update", 1) in wm.calls and ("update", 2) in wm.calls
    assert context.workspace.status[-1] is None
    assert op.reports[-1][0] == {"WARNING"} and "Cancelled after 2 frames" in op.reports[-1][1]


def test_render_animation_modal_runs_to_the_end(addon, tmp_path):
    from curved_glass_reflections.operators.render_animation import CURVED_GLASS_OT_render_animation

    scene = animation_scene(tmp_path, frames=2)
    op = driver(CURVED_GLASS_OT_render_animation)
    context = fake_context(scene)
    op._start_modal(context, range(1, 3))
    timer = types.SimpleNamespace(type="TIMER")
    results = [op.modal(context, timer) for _ in range(3)]
    assert results == [{"RUNNING_MODAL"}, {"RUNNING_MODAL"}, {"FINISHED"}]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["frame_0001.png", "frame_0002.png"]
    assert scene.frame_current == 3
    assert context.window_manager.timers == []
    assert op.reports[-1] == ({"INFO"}, f"Rendered 2 frames to {tmp_path}")
