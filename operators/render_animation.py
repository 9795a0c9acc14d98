import os

import bpy

from ..render.gpu_context import GPUUnavailable
from ..scene import pipeline
from ..scene.animation_render import iter_render_frames, render_frames
from ..scene.glass_objects import glass_objects
from . import common

ERRORS = (GPUUnavailable, pipeline.GlassError, OSError, RuntimeError)


class CURVED_GLASS_OT_render_animation(bpy.types.Operator):
    """Render the animation with reflections updated before every frame (safe with GPU reflections). Esc cancels"""

    bl_idname = "curved_glass.render_animation"
    bl_label = "Render Animation with Reflections"
    bl_options = {"REGISTER"}

    _timer = None
    _steps = None
    _done = 0
    _folder = ""

    @classmethod
    def poll(cls, context):
        if context.scene is None or context.scene.camera is None:
            cls.poll_message_set("The scene needs a camera to render")
            return False
        return True

    def execute(self, context):
        scene = context.scene
        frames = range(scene.frame_start, scene.frame_end + 1, max(scene.frame_step, 1))
        if len(frames) == 0:
            self.report({"ERROR"}, "The scene's frame range is empty")
            return {"CANCELLED"}
        editing = [obj.name for obj in glass_objects(scene) if obj.mode == "EDIT"]
        if editing:
            self.report({"ERROR"}, f"'{editing[0]}' is in Edit Mode: switch to Object Mode to render its reflections")
            return {"CANCELLED"}
        wm = context.window_manager
        if context.window is not None and not bpy.app.background:
            return self._start_modal(context, frames)
        wm.progress_begin(0, len(frames))
        try:
            written = render_frames(scene, frames, progress=lambda done, total: wm.progress_update(done))
        except ERRORS as error:
            self.report({"ERROR"}, f"Render stopped: {error}")
            return {"CANCELLED"}
        finally:
            wm.progress_end()
        self.report({"INFO"}, f"Rendered {len(written)} frames to {os.path.dirname(written[-1]) if written else ''}")
        return {"FINISHED"}

    def _start_modal(self, context, frames):
        """One frame per timer tick, so the UI shows progress and Esc can stop between frames."""
        self._steps = iter_render_frames(context.scene, frames)
        self._done = 0
        self._folder = ""
        wm = context.window_manager
        wm.progress_begin(0, len(frames))
        self._timer = wm.event_timer_add(0.01, window=context.window)
        wm.modal_handler_add(self)
        self._status(context, f"Rendering with reflections: {len(frames)} frames (Esc to cancel)")
        return {"RUNNING_MODAL"}

    @staticmethod
    def _status(context, text):
        if context.workspace is not None:
            context.workspace.status_text_set(text)

    def _finish(self, context):
        common.end_modal(self, context)

    def modal(self, context, event):
        if event.type == "ESC":
            self._steps.close()  # stops between frames and restores the scene's frame
            self._finish(context)
            self.report({"WARNING"}, f"Cancelled after {self._done} frames; the frames written are complete")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        try:
            done, total, path = next(self._steps)
        except StopIteration:
            self._finish(context)
            self.report({"INFO"}, f"Rendered {self._done} frames to {self._folder}")
            return {"FINISHED"}
        except ERRORS as error:
            self._finish(context)
            self.report({"ERROR"}, f"Render stopped after {self._done} frames: {error}")
            return {"CANCELLED"}
        self._done = done
        if path:
            self._folder = os.path.dirname(path)
        context.window_manager.progress_update(done)
        self._status(context, f"Rendering with reflections: frame {done} of {total} done (Esc to cancel)")
        return {"RUNNING_MODAL"}


classes = (CURVED_GLASS_OT_render_animation,)
