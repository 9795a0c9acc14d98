import bpy
from bpy.props import EnumProperty, IntProperty, StringProperty

from .. import compat
from ..render.gpu_context import GPUUnavailable
from ..scene import bake
from ..scene.errors import GlassError
from . import common


class CURVED_GLASS_OT_bake(bpy.types.Operator):
    """Write the reflections of a frame range as image sequences and switch the glass to them, for render farms"""

    bl_idname = "curved_glass.bake"
    bl_label = "Bake Reflections"
    bl_options = {"REGISTER"}

    directory: StringProperty(name="Folder", subtype="DIR_PATH", options=compat.blend_relative_path_options(),
                              description="Where the image sequences go")
    frame_start: IntProperty(name="Start", default=1)
    frame_end: IntProperty(name="End", default=250)
    file_format: EnumProperty(
        name="Format",
        items=(("OPEN_EXR", "OpenEXR", "Linear float images, exact"), ("PNG", "PNG", "8-bit sRGB, smaller")),
        default="OPEN_EXR",
    )

    _timer = None
    _steps = None

    @classmethod
    def poll(cls, context):
        return common.poll_scene_glass(cls, context)

    def _frames(self):
        if self.frame_end < self.frame_start:
            raise bake.BakeError(f"the frame range {self.frame_start}-{self.frame_end} is reversed")
        return range(self.frame_start, self.frame_end + 1)

    def _folder(self):
        if not self.directory.strip():
            raise bake.BakeError("choose a folder for the image sequences")
        # An unsaved file's // has no folder to be relative to: it read as the filesystem's root.
        if self.directory.startswith("//") and not bpy.data.filepath:
            raise bake.BakeError("the folder is relative to the .blend, which is not saved yet: save it or "
                                 "choose an absolute folder")
        return bpy.path.abspath(self.directory)

    def invoke(self, context, event):
        self.frame_start, self.frame_end = context.scene.frame_start, context.scene.frame_end
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        if context.window is not None and not bpy.app.background:
            return self._start_modal(context)
        flattened = bake.corrected_glass(context.scene)
        try:
            done = bake.bake_sequence(context.scene, self._frames(), self._folder(), self.file_format)
        except (bake.BakeError, GlassError, GPUUnavailable) as error:
            self.report({"ERROR"}, f"Bake stopped: {error}")
            return {"CANCELLED"}
        self._report_flattened(flattened)
        self.report({"INFO"}, f"Baked {len(done)} frames into {self.directory}")
        return {"FINISHED"}

    def _report_flattened(self, names):
        if names:
            self.report({"WARNING"}, f"Curvature set to Flat Panes on {', '.join(names)}: "
                                     "baked frames share one UV map, which cannot follow the curve per frame")

    def _start_modal(self, context):
        self._flattened = bake.corrected_glass(context.scene)
        try:
            self._steps = bake.iter_bake(context.scene, self._frames(), self._folder(), self.file_format)
        except bake.BakeError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        wm = context.window_manager
        wm.progress_begin(0, max(1, self.frame_end - self.frame_start + 1))
        self._timer = wm.event_timer_add(0.01, window=context.window)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def _finish(self, context):
        common.end_modal(self, context)

    def modal(self, context, event):
        if event.type == "ESC":
            self._steps.close()  # restores the frame; whole frames only were written
            self._finish(context)
            self.report({"WARNING"}, "Bake cancelled; the frames written so far are complete")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        try:
            done, total = next(self._steps)
        except StopIteration:
            self._finish(context)
            self._report_flattened(self._flattened)
            self.report({"INFO"}, f"Baked reflections into {self.directory}")
            return {"FINISHED"}
        except (bake.BakeError, GlassError, GPUUnavailable) as error:
            self._finish(context)
            self.report({"ERROR"}, f"Bake stopped: {error}")
            return {"CANCELLED"}
        context.window_manager.progress_update(done)
        context.workspace.status_text_set(f"Baking reflections: frame {done} of {total} (Esc to cancel)")
        return {"RUNNING_MODAL"}


classes = (CURVED_GLASS_OT_bake,)
