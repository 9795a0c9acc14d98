import bpy

from ..scene.errors import GlassError
from ..scene.facetize import check_clearable, clear_glass
from .common import poll_selection, selected_glass


class CURVED_GLASS_OT_clear(bpy.types.Operator):
    """Remove the reflection panes, cameras, image and material from the selected glass, restoring it as it was"""

    bl_idname = "curved_glass.clear"
    bl_label = "Clear Glass Reflections"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return poll_selection(cls, context, need_facetized=True)

    def execute(self, context):
        targets = selected_glass(context)
        if not targets:
            self.report({"ERROR"}, "None of the selected objects has reflections to clear")
            return {"CANCELLED"}
        try:
            clearing = {obj.name for obj in targets}
            for obj in targets:  # all checked before any is cleared: nothing is half done
                check_clearable(obj, clearing)
        except GlassError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        for obj in targets:
            clear_glass(obj, context.scene)
        self.report({"INFO"}, f"Cleared {len(targets)} glass object(s)")
        return {"FINISHED"}


classes = (CURVED_GLASS_OT_clear,)
