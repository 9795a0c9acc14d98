import bpy
from bpy.props import EnumProperty, FloatProperty, IntProperty

from ..core.atlas import MAX_RESOLUTION, MIN_RESOLUTION
from ..core.facets import MAX_FACETS
from ..render.gpu_context import GPUUnavailable
from ..scene import facetize, glass_checks, renderers
from ..scene.errors import GlassError
from ..scene.properties import METHOD_ITEMS, PROJECTION_ITEMS
from ..scene.update import update_glass
from .common import selected_meshes

SETTINGS = ("facets", "method", "tolerance", "projection", "resolution")


class CURVED_GLASS_OT_facetize(bpy.types.Operator):
    """Cut the selected glass into flat panes, each with a mirrored camera, and show its reflections"""

    bl_idname = "curved_glass.facetize"
    bl_label = "Facetize Glass"
    bl_options = {"REGISTER", "UNDO"}

    facets: IntProperty(name="Panes", description="Number of flat panes; 0 chooses automatically",
                        default=0, min=0, soft_max=MAX_FACETS)
    method: EnumProperty(name="Division", items=METHOD_ITEMS, default="STRIPS")
    tolerance: FloatProperty(name="Tolerance", description="Degrees the glass may bend away from its pane",
                             default=1.0, min=0.01, max=45.0)
    projection: EnumProperty(name="Projection", items=PROJECTION_ITEMS, default="WINDOW")
    resolution: IntProperty(name="Resolution", description="Pixels along each pane's long side",
                            default=256, min=0, soft_min=MIN_RESOLUTION, soft_max=MAX_RESOLUTION)

    @classmethod
    def poll(cls, context):
        if not any(obj.type == "MESH" for obj in context.selected_objects):
            cls.poll_message_set(glass_checks.not_a_mesh_message(context.selected_objects))
            return False
        return True

    def invoke(self, context, event):
        obj = context.active_object
        if obj is not None and obj.type == "MESH":
            for key in SETTINGS:
                setattr(self, key, getattr(obj.curved_glass, key))
        return self.execute(context)

    def execute(self, context):
        targets = selected_meshes(context)
        if not targets:
            self.report({"ERROR"}, glass_checks.not_a_mesh_message(context.selected_objects))
            return {"CANCELLED"}
        if self.facets > MAX_FACETS:
            self.report({"ERROR"}, f"At most {MAX_FACETS} panes per glass object, not {self.facets}")
            return {"CANCELLED"}
        if not MIN_RESOLUTION <= self.resolution <= MAX_RESOLUTION:
            self.report({"ERROR"}, f"Resolution must be between {MIN_RESOLUTION} and {MAX_RESOLUTION} pixels, "
                                   f"not {self.resolution}")
            return {"CANCELLED"}
        scene = context.scene
        shared = scene.curved_glass
        values = {key: getattr(self, key) for key in SETTINGS}
        try:
            result = facetize.facetize(targets, scene, context.evaluated_depsgraph_get(), values,
                                       shared.share_angle, shared.share_distance)
        except GlassError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        objects, set_plan = result.objects, result.set_plan
        for note in result.notes:
            self.report({"WARNING"}, note)
        message = (f"{len(objects)} object(s), {set_plan.facet_count} panes, "
                   f"{len(set_plan.group_facets)} reflection camera(s)")
        try:
            update_glass(objects[0], scene, context.evaluated_depsgraph_get())
        except GPUUnavailable as error:
            self.report({"WARNING"}, f"Facetized ({message}), but reflections could not be drawn: {error}")
            return {"FINISHED"}
        except GlassError as error:
            self.report({"WARNING"}, f"Facetized ({message}); update failed: {error}")
            return {"FINISHED"}
        for note in renderers.notes(obj.name for obj in objects):
            self.report({"WARNING"}, note)
        self.report({"INFO"}, f"Facetized {message}")
        return {"FINISHED"}


classes = (CURVED_GLASS_OT_facetize,)
