"""Render Image with Reflections: F12, with the scene camera's reflection drawn first.

Blender's F12 renders in a job thread, where no reflection can be drawn. This
operator draws the camera's reflections on the main thread, then starts the
ordinary render; live updates leave the atlas alone while it runs, and the
viewer's reflections come back when it ends (scene/handlers.py).
"""

import bpy

from ..render.gpu_context import GPUUnavailable
from ..scene.errors import GlassError
from ..scene.glass_objects import glass_objects, in_edit_mode
from ..scene.render_state import STATE
from ..scene import persistent_data, viewer
from ..scene.update import update_all
from . import common


class CURVED_GLASS_OT_render_image(bpy.types.Operator):
    """Render the current frame (as F12) with the reflections seen from the scene camera"""

    bl_idname = "curved_glass.render_image"
    bl_label = "Render Image with Reflections"
    bl_options = {"REGISTER"}

    @classmethod
    def poll(cls, context):
        return common.poll_scene_camera(cls, context)

    def execute(self, context):
        scene = context.scene
        editing = in_edit_mode(glass_objects(scene))
        if editing:
            self.report({"ERROR"}, f"'{editing}' is in Edit Mode: switch to Object Mode to render its reflections")
            return {"CANCELLED"}
        STATE.updating = True
        try:
            results = update_all(scene, context.evaluated_depsgraph_get(), for_render=True)
        except (GlassError, GPUUnavailable) as error:
            self.report({"ERROR"}, f"Reflections could not be drawn for the camera: {error}")
            return {"CANCELLED"}
        finally:
            STATE.updating = False
        failed = [error for error in results.values() if error]
        if failed:
            self.report({"ERROR"}, failed[0])
            return {"CANCELLED"}
        # The atlas shows the camera's reflection until the render ends: the live paths wait for it.
        STATE.render_running = True
        if persistent_data.turn_off(scene):  # back on when the render ends (scene/handlers.py)
            STATE.persistent_data_off = scene.name
            self.report({"INFO"}, persistent_data.NOTE)
        if context.window is not None and not bpy.app.background:
            bpy.ops.render.render("INVOKE_DEFAULT", write_still=False)
            viewer.redraw_for_viewer()  # once the render has ended
            self.report({"INFO"}, "Rendering with the scene camera's reflections")
            return {"FINISHED"}
        try:
            bpy.ops.render.render(write_still=False)
        finally:
            STATE.render_running = False
        return {"FINISHED"}


classes = (CURVED_GLASS_OT_render_image,)
