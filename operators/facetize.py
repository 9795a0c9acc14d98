import bpy
from bpy.props import EnumProperty, FloatProperty, IntProperty

from ..core.facets import MAX_FACETS
from ..render.gpu_context import GPUUnavailable
from ..scene import pipeline, renderers
from ..scene.glass_objects import is_glass
from ..scene.properties import METHOD_ITEMS, PROJECTION_ITEMS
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
                            default=256, min=0, soft_min=8, soft_max=4096)

    @classmethod
    def poll(cls, context):
        if not any(obj.type == "MESH" for obj in context.selected_objects):
            cls.poll_message_set("Select a mesh object to use as glass")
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
            self.report({"ERROR"}, "Select a mesh object to use as glass")
            return {"CANCELLED"}
        if self.facets > MAX_FACETS:
            self.report({"ERROR"}, f"At most {MAX_FACETS} panes per glass object, not {self.facets}")
            return {"CANCELLED"}
        if self.resolution < 8 or self.resolution > 4096:
            self.report({"ERROR"}, f"Resolution must be between 8 and 4096 pixels, not {self.resolution}")
            return {"CANCELLED"}
        depsgraph = context.evaluated_depsgraph_get()
        scene = context.scene
        values = {key: getattr(self, key) for key in SETTINGS}
        # Glass already in a set with the selection is planned again with it.
        names = {obj.name for obj in targets}
        for obj in list(targets):
            if is_glass(obj):
                for member in pipeline.set_members(obj, scene):
                    if member.name not in names:
                        targets.append(member)
                        names.add(member.name)
        targets.sort(key=lambda obj: obj.name)
        editing = [obj.name for obj in targets if obj.mode == "EDIT"]
        if editing:
            # Data written to a mesh in Edit Mode is lost when Edit Mode ends.
            self.report({"ERROR"}, f"'{editing[0]}' is in Edit Mode: switch to Object Mode to facetize it")
            return {"CANCELLED"}
        shared = scene.curved_glass
        try:
            pipeline.scene_eye(scene, depsgraph)
            plans = [pipeline.plan_facets(obj, depsgraph, self.facets, self.method, self.tolerance) for obj in targets]
            set_plan = pipeline.plan_set(plans, self.resolution, shared.share_angle, shared.share_distance)
        except pipeline.GlassError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        try:
            pipeline.apply_set(targets, scene, set_plan, values)
        except Exception as error:
            self.report({"ERROR"}, f"Facetize failed, nothing was changed: {error}")
            return {"CANCELLED"}
        groups = len(set_plan.group_facets)
        message = (f"{len(targets)} object(s), {set_plan.facet_count} panes, {groups} reflection camera(s)")
        try:
            pipeline.update_glass(targets[0], scene, context.evaluated_depsgraph_get())
        except GPUUnavailable as error:
            self.report({"WARNING"}, f"Facetized ({message}), but reflections could not be drawn: {error}")
            return {"FINISHED"}
        except pipeline.GlassError as error:
            self.report({"WARNING"}, f"Facetized ({message}); update failed: {error}")
            return {"FINISHED"}
        for note in renderers.notes(obj.name for obj in targets):
            self.report({"WARNING"}, note)
        self.report({"INFO"}, f"Facetized {message}")
        return {"FINISHED"}


classes = (CURVED_GLASS_OT_facetize,)
