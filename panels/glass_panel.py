"""Sidebar panels: glass list, settings, actions, stats and preview.

draw() only reads properties and the cached stats in scene/runtime.py;
nothing is computed here.
"""

import bpy

from ..scene.eye import viewer_in_use
from ..scene.glass_objects import glass_objects, is_glass
from ..scene.glass_sets import set_members
from ..scene.persistent_data import PANEL_NOTE, keeps_stale_reflections
from ..scene.render_state import STATE
from ..scene.runtime import RUNTIME

LIVE_ICON = {True: "PAUSE", False: "PLAY"}  # what pressing Live does next, as Blender's playback buttons show


def _wrapped(layout, text, icon="NONE", width=34):
    """A long message as several labels: the sidebar cuts one label off at its width."""
    words, line, lines = text.split(), "", []
    for word in words:
        if line and len(line) + 1 + len(word) > width:
            lines.append(line)
            line = word
        else:
            line = f"{line} {word}".strip()
    lines.append(line)
    col = layout.column(align=True)
    for index, part in enumerate(lines):
        col.label(text=part, icon=icon if index == 0 else "BLANK1" if icon != "NONE" else "NONE")


class CURVED_GLASS_UL_glass(bpy.types.UIList):
    bl_idname = "CURVED_GLASS_UL_glass"

    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index):
        settings = item.curved_glass
        stats = RUNTIME.stats.get(item.name)
        row = layout.row(align=True)
        row.label(text=item.name, icon="MESH_DATA")
        row.label(text=f"{len(settings.facet_data)} panes")
        if stats is not None and stats.error:
            row.label(text="", icon="ERROR")
        else:
            row.label(text="", icon="CHECKMARK" if stats is not None and stats.status else "DOT")
        # The state, not the action: the Live button itself shows what pressing it does.
        row.label(text="", icon="RADIOBUT_ON" if context.scene.curved_glass.live else "RADIOBUT_OFF")

    def filter_items(self, context, data, propname):
        # The list shows the scene's objects, filtered to the managed glass.
        objects = getattr(data, propname)
        flags = [self.bitflag_filter_item if is_glass(o) else 0
                 for o in objects]
        return flags, []


class _GlassTab:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Glass"


class CURVED_GLASS_PT_main(_GlassTab, bpy.types.Panel):
    bl_idname = "CURVED_GLASS_PT_main"
    bl_label = "Curved Glass Reflections"

    def draw(self, context):
        layout = self.layout
        scene = context.scene
        obj = context.active_object
        shared = scene.curved_glass
        if scene.camera is None:
            _wrapped(layout, "Add a scene camera: renders show its reflections", icon="ERROR")
        if RUNTIME.gpu_fallback:
            _wrapped(layout, "No GPU: reflections are rendered with the render engine (slow)", icon="ERROR")
            _wrapped(layout, "Live follows frame changes only; press Update after edits")
        elif RUNTIME.force_engine_fallback:
            _wrapped(layout, "Reflections rendered with the render engine (slow, forced)", icon="INFO")
        layout.prop(shared, "live", toggle=True, icon=LIVE_ICON[bool(shared.live)])
        row = layout.row(align=True)
        row.prop(shared, "eye", expand=True)
        viewer = viewer_in_use(scene)
        seen_from = viewer.label if viewer is not None else (
            f"Scene camera '{scene.camera.name}'" if scene.camera is not None else "no camera")
        _wrapped(layout, f"Seen from: {seen_from}", icon="HIDE_OFF")
        if viewer is not None:
            _wrapped(layout, "F12 shows this view's reflection: use Render Image with Reflections", icon="INFO")
        if STATE.stale_animation:
            _wrapped(layout, STATE.stale_animation, icon="ERROR")
        if keeps_stale_reflections(scene):
            _wrapped(layout, PANEL_NOTE, icon="ERROR")
        progress = RUNTIME.render_progress
        if progress is not None and hasattr(layout, "progress"):
            done, total = progress
            layout.progress(factor=done / max(total, 1), type="BAR", text=f"Rendering {done} of {total}")
        items = glass_objects(scene)
        if items:
            layout.template_list(CURVED_GLASS_UL_glass.bl_idname, "", scene, "objects",
                                 scene.curved_glass, "active_glass_index", rows=3)
        if obj is None or obj.type != "MESH":
            layout.label(text="Select a mesh to use as glass", icon="INFO")
            return
        settings = obj.curved_glass
        col = layout.column(align=True)
        # Labels in their own column: beside an enum's menu, "Projection" is cut off at the sidebar's width.
        col.use_property_split = True
        col.use_property_decorate = False
        col.prop(settings, "facets")
        col.prop(settings, "tolerance")
        col.prop(settings, "method")
        col.prop(settings, "projection")
        col.prop(settings, "resolution")
        row = layout.row(align=True)
        op = row.operator("curved_glass.facetize", icon="MOD_WIREFRAME")
        op.facets, op.method, op.tolerance = settings.facets, settings.method, settings.tolerance
        op.projection, op.resolution = settings.projection, settings.resolution
        row.operator("curved_glass.clear", text="", icon="X")
        if not settings.is_facetized:
            layout.label(text="Not facetized yet: press Facetize", icon="INFO")
            return
        layout.operator("curved_glass.update", icon="FILE_REFRESH")
        layout.operator("curved_glass.render_image", icon="RENDER_STILL")
        layout.operator("curved_glass.render_animation", icon="RENDER_ANIMATION")
        layout.operator("curved_glass.bake", text="Bake…", icon="RENDER_RESULT")


class CURVED_GLASS_PT_look(_GlassTab, bpy.types.Panel):
    bl_idname = "CURVED_GLASS_PT_look"
    bl_label = "Look"
    bl_parent_id = CURVED_GLASS_PT_main.bl_idname

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        return is_glass(obj)

    def draw(self, context):
        obj = context.active_object
        settings = obj.curved_glass
        count = len(set_members(obj, context.scene))
        if count > 1:
            _wrapped(self.layout, f"Glass set of {count} objects: these settings apply to all of them", icon="LINKED")
        col = self.layout.column()
        col.use_property_split = True
        col.use_property_decorate = False
        col.prop(settings, "enabled")
        col.prop(settings, "reflectivity")
        col.prop(settings, "ior")
        col.prop(settings, "use_fresnel")
        col.prop(settings, "tint")
        col.prop(settings, "correction")
        if settings.correction in {"VERTEX", "PIXEL"}:
            col.prop(settings, "correction_margin")
        col.prop(settings, "draw_mode")
        if settings.draw_mode == "FAST":
            sub = col.column(align=True, heading="Anti-Aliasing")
            sub.prop(settings, "render_anti_aliasing")
            sub.prop(settings, "viewport_anti_aliasing")
        if settings.draw_mode == "VIEWPORT":
            col.prop(settings, "viewport_shading")
        # How the last update drew (a world being baked, lights or materials left out): open by default,
        # where the Stats below are not.
        stats = RUNTIME.stats.get(obj.name)
        if stats is not None and stats.note:
            _wrapped(self.layout, stats.note, icon="INFO")


class CURVED_GLASS_PT_stats(_GlassTab, bpy.types.Panel):
    bl_idname = "CURVED_GLASS_PT_stats"
    bl_label = "Stats"
    bl_parent_id = CURVED_GLASS_PT_main.bl_idname
    bl_options = {"DEFAULT_CLOSED"}

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        return is_glass(obj)

    def draw(self, context):
        obj = context.active_object
        stats = RUNTIME.stats.get(obj.name)
        col = self.layout.column(align=True)
        col.label(text=f"Panes: {len(obj.curved_glass.facet_data)}")
        if stats is None:
            col.label(text="Not updated in this session yet")
            return
        col.label(text=f"Draw: {stats.draw_ms:.1f} ms")
        col.label(text=f"Readback: {stats.readback_ms:.1f} ms")
        col.label(text=f"Upload: {stats.upload_ms:.1f} ms")
        # Cameras belong to the set: a wall of panels in many objects shares one.
        col.label(text=f"Redrawn: {stats.rendered} of {stats.groups} cameras")
        col.label(text=f"Texture: {stats.texture_bytes / 2**20:.1f} MiB")
        factor, wanted, scale = stats.supersampling, stats.supersampling_wanted, stats.pane_scale
        if factor > 1 or wanted > 1 or scale > 1:
            limited = f" ({wanted} x {wanted} would pass the GPU's limits)" if wanted > factor else ""
            drawn = f"{factor} x {factor}" if factor > 1 else "off"
            panes = f", panes and image at {scale} x the texels" if scale > 1 else ""
            _wrapped(col, f"Anti-aliasing: {drawn}{limited}{panes}")
        if stats.eye:
            _wrapped(col, f"For: {stats.eye}")
        if stats.correction:
            _wrapped(col, f"Curve: {stats.correction_ms:.1f} ms, {stats.correction}")
        if stats.note:
            _wrapped(col, stats.note, icon="INFO")
        if stats.error:
            _wrapped(col, stats.error, icon="ERROR")
        image = obj.curved_glass.image
        if image is not None:
            self.layout.template_ID_preview(obj.curved_glass, "image", hide_buttons=True)


class CURVED_GLASS_PT_performance(_GlassTab, bpy.types.Panel):
    """The scene's update settings: what an update may skip, and what shares a camera."""

    bl_idname = "CURVED_GLASS_PT_performance"
    bl_label = "Performance"
    bl_parent_id = CURVED_GLASS_PT_main.bl_idname
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        shared = context.scene.curved_glass
        col = self.layout.column()
        col.prop(shared, "use_dirty")
        col.prop(shared, "use_culling")
        col.prop(shared, "use_lod")
        col = self.layout.column(align=True)
        col.label(text="Share a camera (at Facetize):")
        col.prop(shared, "share_angle")
        col.prop(shared, "share_distance")
        col = self.layout.column()
        col.active = RUNTIME.gpu_fallback or RUNTIME.force_engine_fallback
        col.prop(shared, "fallback_samples")


classes = (CURVED_GLASS_UL_glass, CURVED_GLASS_PT_main, CURVED_GLASS_PT_look, CURVED_GLASS_PT_performance,
           CURVED_GLASS_PT_stats)

register, unregister = bpy.utils.register_classes_factory(classes)
