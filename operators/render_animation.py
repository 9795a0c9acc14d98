import os

import bpy
from bpy.props import StringProperty

from .. import compat
from ..render.gpu_context import GPUUnavailable
from ..scene.animation_render import frames_phrase, iter_render_frames, render_frames
from ..scene.errors import GlassError
from ..scene.glass_objects import glass_objects, in_edit_mode
from . import common

ERRORS = (GPUUnavailable, GlassError, OSError, RuntimeError)


class CURVED_GLASS_OT_render_animation(bpy.types.Operator):
    """Render the animation with the scene camera's reflections drawn before every frame. Esc cancels"""

    bl_idname = "curved_glass.render_animation"
    bl_label = "Render Animation with Reflections"
    bl_options = {"REGISTER"}

    directory: StringProperty(name="Folder", subtype="DIR_PATH", options=compat.blend_relative_path_options(),
                              description="Where the frames go; empty: the scene's Output path")
    filter_folder: bpy.props.BoolProperty(default=True, options={"HIDDEN", "SKIP_SAVE"})

    _timer = None
    _steps = None
    _done = 0
    _total = 0
    _folder = ""

    @classmethod
    def poll(cls, context):
        return common.poll_scene_camera(cls, context)

    def invoke(self, context, event):
        # Ask where the frames go, starting from the Output path's folder (unless a caller said).
        if self.directory:
            return self.execute(context)
        self.directory = bpy.path.abspath(os.path.dirname(context.scene.render.filepath) or "//")
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        scene = context.scene
        frames = range(scene.frame_start, scene.frame_end + 1, max(scene.frame_step, 1))
        if len(frames) == 0:
            self.report({"ERROR"}, "The scene's frame range is empty")
            return {"CANCELLED"}
        editing = in_edit_mode(glass_objects(scene))
        if editing:
            self.report({"ERROR"}, f"'{editing}' is in Edit Mode: switch to Object Mode to render its reflections")
            return {"CANCELLED"}
        folder = bpy.path.abspath(self.directory) if self.directory else None
        if folder:
            try:
                os.makedirs(folder, exist_ok=True)
            except OSError as error:
                self.report({"ERROR"}, f"Cannot use the folder {folder}: {error.strerror}")
                return {"CANCELLED"}
            if not os.access(folder, os.W_OK):
                self.report({"ERROR"}, f"The folder {folder} is not writable")
                return {"CANCELLED"}
        wm = context.window_manager
        if context.window is not None and not bpy.app.background:
            return self._start_modal(context, frames, folder)
        wm.progress_begin(0, len(frames))
        try:
            written = render_frames(scene, frames, progress=lambda done, total: wm.progress_update(done),
                                    folder=folder, note=self._warn)
        except ERRORS as error:
            self.report({"ERROR"}, f"Render stopped: {error}")
            return {"CANCELLED"}
        finally:
            wm.progress_end()
        where = os.path.dirname(written[-1]) if written else ""
        self.report({"INFO"}, f"Rendered {frames_phrase(len(written))} to {where}")
        return {"FINISHED"}

    def _start_modal(self, context, frames, folder=None):
        """One frame per timer tick, so the UI shows progress and Esc can stop between frames."""
        self._steps = iter_render_frames(context.scene, frames, folder=folder, note=self._warn)
        self._done = 0
        self._total = len(frames)
        self._folder = folder or ""
        wm = context.window_manager
        wm.progress_begin(0, len(frames))
        self._timer = wm.event_timer_add(0.01, window=context.window)
        wm.modal_handler_add(self)
        self._status(context, f"Rendering with reflections: {frames_phrase(len(frames))} (Esc to cancel)")
        return {"RUNNING_MODAL"}

    def _warn(self, text):
        self.report({"WARNING"}, text)

    @staticmethod
    def _status(context, text):
        if context.workspace is not None:
            context.workspace.status_text_set(text)
        screen = getattr(context, "screen", None)  # tests drive this with a context of their own
        for area in screen.areas if screen is not None else ():
            area.tag_redraw()  # the sidebar's progress bar

    def _finish(self, context):
        common.end_modal(self, context)

    def modal(self, context, event):
        if event.type == "ESC":
            self._steps.close()  # stops between frames and restores the scene's frame
            self._finish(context)
            self.report({"WARNING"}, f"Cancelled after {frames_phrase(self._done)}; the frames written are complete")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        try:
            done, total, path = next(self._steps)
        except StopIteration:
            self._finish(context)
            self.report({"INFO"}, f"Rendered {frames_phrase(self._done)} to {self._folder}")
            return {"FINISHED"}
        except ERRORS as error:
            self._finish(context)
            self.report({"ERROR"}, f"Render stopped after {frames_phrase(self._done)}: {error}")
            return {"CANCELLED"}
        self._done = done
        if path:
            self._folder = os.path.dirname(path)
        context.window_manager.progress_update(done)
        self._status(context, f"Rendering with reflections: frame {done} of {total} done (Esc to cancel)")
        return {"RUNNING_MODAL"}


classes = (CURVED_GLASS_OT_render_animation,)
