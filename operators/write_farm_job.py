import bpy

from ..scene import farm
from . import common


class CURVED_GLASS_OT_write_farm_job(bpy.types.Operator):
    """Write a render-farm job for this scene: bake the reflections, then render the baked file in chunks"""

    bl_idname = "curved_glass.write_farm_job"
    bl_label = "Write Farm Job"
    bl_options = {"REGISTER"}

    @classmethod
    def poll(cls, context):
        return common.poll_scene_glass(cls, context)

    def execute(self, context):
        settings = context.scene.curved_glass_farm
        if settings.directory.startswith("//") and not bpy.data.filepath:
            self.report({"ERROR"}, "Farm job not written: the folder is relative to the .blend, "
                                   "which is not saved yet: save it or choose an absolute folder")
            return {"CANCELLED"}
        scene = context.scene
        first, last = ((scene.frame_start, scene.frame_end) if settings.use_scene_range
                       else (settings.frame_start, settings.frame_end))
        request = farm.FarmRequest(
            engine=settings.engine, first=first, last=last,
            chunk_size=settings.chunk_size, folder=bpy.path.abspath(settings.directory),
            step=max(scene.frame_step, 1),
        )
        try:
            result = farm.write_farm_job(scene, request)
        except farm.FarmError as error:
            self.report({"ERROR"}, f"Farm job not written: {error}")
            return {"CANCELLED"}
        settings.last_folder = result.folder
        settings.last_next_steps = result.next_steps
        for note in result.notes:
            self.report({"WARNING"}, f"Farm job: {note}")
        self.report({"INFO"}, f"Wrote the farm job into {result.folder}. Next: {result.next_steps}")
        return {"FINISHED"}


classes = (CURVED_GLASS_OT_write_farm_job,)
