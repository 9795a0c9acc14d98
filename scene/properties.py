"""Settings and state the add-on stores on objects and scenes (saved in .blend)."""

import bpy
from bpy.props import (
    BoolProperty,
    CollectionProperty,
    EnumProperty,
    FloatProperty,
    FloatVectorProperty,
    IntProperty,
    IntVectorProperty,
    PointerProperty,
    StringProperty,
)

from ..core.atlas import MAX_RESOLUTION, MIN_RESOLUTION
from ..core.eye import metres_per_unit
from ..core.facets import MAX_FACETS
from ..core.set_settings import MAX_MARGIN, PARALLEL_MARGIN_SCALE
from . import live, solid_view
from .glass_objects import is_glass
from .glass_sets import set_members
from .runtime import RUNTIME

METHOD_ITEMS = (
    ("STRIPS", "Strips", "Vertical bands of equal width across the curve, for cylindrical glass (the paper's method)"),
    ("CLUSTER", "Clusters", "Patches of nearly flat glass, for domes and doubly curved shells"),
)
PROJECTION_ITEMS = (
    ("WINDOW", "Window", "Exact: each pane's reflection image covers exactly that pane"),
    ("PAPER", "Paper", "As published: reflection images aimed at each pane's centre, kept level"),
)
DRAW_MODE_ITEMS = (
    ("FAST", "Fast", "Draw the surroundings with simple shading from their base colours and the scene's lights"),
    ("VIEWPORT", "Viewport", "Draw the surroundings as the 3D Viewport shows them (slower)"),
)
CORRECTION_ITEMS = (
    ("NONE", "Flat Panes", "Each pane reflects like a flat mirror, as in the paper"),
    ("VERTEX", "Follow Curve", "Look each point of the glass up where its own curved surface reflects to. "
     "Smooth curved glass with far fewer panes, for one ray per glass vertex per update"),
    ("PIXEL", "Exact", "Each texel of the glass's reflection image shows where its own smooth reflection meets "
     "the surroundings each pane saw (a search against the panes' depth, on the GPU at every update). Every "
     "engine and viewport shading shows it"),
)
EYE_ITEMS = (
    ("AUTO", "Auto", "The 3D Viewport you navigate, unless it looks through the camera; renders use the camera"),
    ("CAMERA", "Camera", "Always the scene camera"),
    ("VIEWPORT", "Viewport", "The 3D Viewport navigated last, also in camera view; renders use the camera"),
)
ANTI_ALIASING_ITEMS = (
    ("1", "Off", "One sample per texel of each pane's reflection image: fastest; edges and fine textures alias"),
    ("2", "2 x 2", "Four samples per texel, averaged: about twice the drawing time of Off on a software GPU"),
    ("4", "4 x 4", "Sixteen samples per texel, averaged"),
)
SHADING_ITEMS = (
    ("SOLID", "Solid", "Viewport solid shading"),
    ("MATERIAL", "Material", "Viewport material preview"),
    ("RENDERED", "Rendered", "The render engine's look"),
)


def _planning_data_changed(self, _context):
    """Planning reuses a glass's last read while Blender reports no change to it (scene/changes.py).

    The facet data and plan id are no depsgraph data: a write of them forgets that read.
    """
    owner = self.id_data
    if owner is not None:
        RUNTIME.reads.pop(owner.name, None)


class CGR_FacetItem(bpy.types.PropertyGroup):
    camera: PointerProperty(type=bpy.types.Object, name="Camera")
    group: IntProperty(name="Group", description="Coplanar facets of a glass set share a group, its camera and tile",
                       update=_planning_data_changed)
    tile: IntVectorProperty(name="Tile", size=4, description="x, y, width, height in the atlas",
                            update=_planning_data_changed)
    centre: FloatVectorProperty(name="Centre", size=3, subtype="TRANSLATION")
    normal: FloatVectorProperty(name="Normal", size=3, subtype="DIRECTION")
    visible: BoolProperty(name="Visible", default=True)


class CGR_MaterialBackup(bpy.types.PropertyGroup):
    material: PointerProperty(type=bpy.types.Material)
    link: StringProperty(default="DATA")


def _glass_setting_changed(self, context):
    live.request_update(getattr(context, "scene", None))


def _live_changed(self, context):
    if self.live:
        # The default Solid shading shows no reflection unless it colours by texture.
        solid_view.show_in_solid(self.id_data)
    live.request_update(self.id_data)


def _share_with_set(name):
    """The update of a set-wide setting: the same value on every member of the set, then an update."""

    def changed(self, context):
        obj = self.id_data
        scene = getattr(context, "scene", None) or bpy.context.scene
        value = getattr(self, name)
        if scene is not None and is_glass(obj):
            for member in set_members(obj, scene):
                other = member.curved_glass
                # Compared first: setting a member runs its own update, which stops here.
                if member != obj and tuple(_as_tuple(getattr(other, name))) != tuple(_as_tuple(value)):
                    setattr(other, name, value)
        if name in ("draw_mode", "viewport_shading") and self.image is not None:
            # Change tracking does not know how the tiles were drawn: redraw them all.
            RUNTIME.previous.pop(self.image.name, None)
        live.request_update(scene)

    return changed


def _as_tuple(value):
    return tuple(value) if hasattr(value, "__len__") and not isinstance(value, str) else (value,)


class CGR_GlassSettings(bpy.types.PropertyGroup):
    enabled: BoolProperty(
        name="Reflections",
        description="Show live reflections on this glass",
        default=True, update=_share_with_set("enabled"))
    facets: IntProperty(
        name="Panes",
        description="How many flat panes approximate the curved glass. 0 picks the fewest panes "
        "that stay within the tolerance. More panes look smoother but take longer to update",
        default=0,
        min=0,
        soft_max=64,
        max=MAX_FACETS,
    )
    method: EnumProperty(name="Division", items=METHOD_ITEMS, default="STRIPS",
                         description="How the glass is cut into flat panes")
    tolerance: FloatProperty(
        name="Tolerance",
        description="With automatic panes: how far, in degrees, the real glass may bend away from "
        "its flat pane. Smaller is more accurate and uses more panes",
        default=1.0,
        min=0.01,
        max=45.0,
        subtype="NONE",
    )
    projection: EnumProperty(name="Projection", items=PROJECTION_ITEMS, default="WINDOW",
                             description="How each pane's reflection image is framed",
                             update=_share_with_set("projection"))
    correction: EnumProperty(name="Curvature", items=CORRECTION_ITEMS, default="NONE",
                             description="How each pane's reflection image is laid on the curved glass",
                             update=_share_with_set("correction"))
    correction_margin: FloatProperty(
        name="Margin",
        description="With Follow Curve or Exact: how far past its pane, as a fraction of the pane's half size, "
        "a pane's reflection image may reach to hold what the curve reflects. More holds stronger "
        "curves, at fewer pixels per pane. An orthographic view, whose panes see along parallel rays, "
        f"reaches {PARALLEL_MARGIN_SCALE:g} times as far (at most {MAX_MARGIN:g})",
        default=2.0, min=0.0, max=MAX_MARGIN, update=_share_with_set("correction_margin"))
    resolution: IntProperty(
        name="Resolution",
        description="Pixels along the long side of each pane's reflection image. "
        "Higher is sharper and slower",
        default=256,
        min=MIN_RESOLUTION,
        max=MAX_RESOLUTION,
        update=_share_with_set("resolution"))
    render_anti_aliasing: EnumProperty(
        name="Render", items=ANTI_ALIASING_ITEMS, default="4",
        description="Samples per texel of the reflection images drawn for renders: the add-on's Render "
        "operators, batch and command-line renders, bakes and saving. The Fast draw mode only",
        update=_share_with_set("render_anti_aliasing"))
    viewport_anti_aliasing: EnumProperty(
        name="Viewport", items=ANTI_ALIASING_ITEMS, default="1",
        description="Samples per texel of the reflection images drawn while you work: Live, Update and the "
        "viewport's eye. The Fast draw mode only",
        update=_share_with_set("viewport_anti_aliasing"))
    draw_mode: EnumProperty(name="Draw", items=DRAW_MODE_ITEMS, default="FAST",
                            description="How the surroundings are drawn into the reflections. Viewport needs "
                            "an open 3D Viewport; without one (background renders) Fast is used",
                            update=_share_with_set("draw_mode"))
    viewport_shading: EnumProperty(name="Shading", items=SHADING_ITEMS, default="SOLID",
                                   description="The viewport look used by the Viewport draw mode",
                                   update=_share_with_set("viewport_shading"))
    reflectivity: FloatProperty(
        name="Reflectivity",
        description="Strength of the reflection. 1 is physically plausible glass",
        default=1.0,
        min=0.0,
        soft_max=2.0,
        max=10.0, update=_share_with_set("reflectivity"))
    ior: FloatProperty(
        name="IOR",
        description="Index of refraction of the glass; it sets how much the glass reflects "
        "head-on (1.52 is common float glass)",
        default=1.52,
        min=1.0,
        max=3.0, update=_share_with_set("ior"))
    tint: FloatVectorProperty(
        name="Tint",
        description="Colour of the light passing through the glass",
        subtype="COLOR",
        size=3,
        min=0.0,
        max=1.0,
        default=(0.92, 0.96, 0.95), update=_share_with_set("tint"))
    use_fresnel: BoolProperty(
        name="Fresnel",
        description="Reflect more at grazing angles, as real glass does. Off shows the bare mirror image",
        default=True, update=_share_with_set("use_fresnel"))

    # State, written by the add-on.
    set_id: StringProperty(
        name="Glass Set",
        description="Glass facetized together shares this id, and with it one atlas, material and cameras",
        default="",
    )
    glass_id: StringProperty(
        description="This object's own id, new at each Facetize: a copy of the object carries it too, and so "
        "becomes glass of its own (scene/glass_copies.py)",
        default="",
    )
    facet_data: CollectionProperty(type=CGR_FacetItem)
    plan_id: StringProperty(
        description="New each time facetize writes the facet data, which planning then need not read again",
        default="", update=_planning_data_changed,
    )
    material_backup: CollectionProperty(type=CGR_MaterialBackup)
    image: PointerProperty(type=bpy.types.Image)
    material: PointerProperty(type=bpy.types.Material)
    collection: PointerProperty(
        type=bpy.types.Collection,
        description="The camera collection of files saved by earlier versions, folded into the glass when read",
    )
    atlas_size: IntVectorProperty(size=2, default=(0, 0))
    owns_uv_map: BoolProperty(default=False)
    previous_active_uv: IntProperty(default=-1)
    previous_render_uv: IntProperty(default=-1)
    status: StringProperty(name="Status", default="")
    last_draw_ms: FloatProperty(default=0.0)
    last_readback_ms: FloatProperty(default=0.0)
    last_upload_ms: FloatProperty(default=0.0)
    last_rendered: IntProperty(default=0)

    @property
    def is_facetized(self):
        return len(self.facet_data) > 0


# Coplanar Distance, in metres whatever the scene's Unit Scale: a millimetre file's panels set back by a
# millimetre or two share cameras as a metre file's do (5 mm read as 0.005 units gave a façade of 12
# coplanar panels 11 cameras and 4 times the update time, where metres gave it one).
SHARE_DISTANCE_METRES = 0.005
MAX_SHARE_DISTANCE_METRES = 1.0


def _metres_per_unit(settings):
    return metres_per_unit(settings.id_data.unit_settings.scale_length)


def _get_share_distance(self):
    # A file saved before the setting was kept in share_distance_set holds it under its own name.
    saved = self.get("share_distance")
    value = (self.share_distance_set if self.share_distance_set >= 0.0
             else saved if isinstance(saved, float) and saved >= 0.0
             else SHARE_DISTANCE_METRES / _metres_per_unit(self))
    return min(value, MAX_SHARE_DISTANCE_METRES / _metres_per_unit(self))  # also after the Unit Scale changed


def _set_share_distance(self, value):
    # Reset to Default sets the property's default, -1: the default length in this file's units. Any other
    # value below 0 is a typed one, clamped to 0 as Blender clamps a field to its minimum.
    value = float(value)
    self.share_distance_set = (-1.0 if value == -1.0
                               else min(max(value, 0.0), MAX_SHARE_DISTANCE_METRES / _metres_per_unit(self)))


class CGR_SceneSettings(bpy.types.PropertyGroup):
    live: BoolProperty(
        name="Live",
        description="Keep reflections up to date while the animation plays and while you edit",
        default=False,
        update=_live_changed,
    )
    share_angle: FloatProperty(
        name="Coplanar Angle",
        description="Panes whose planes differ by less than this many degrees share one reflection camera",
        default=0.5, min=0.0, max=10.0)
    share_distance: FloatProperty(
        name="Coplanar Distance",
        description="Panes whose planes lie closer than this share one reflection camera (at most 1 m)",
        default=-1.0, min=-1.0, soft_min=0.0, subtype="DISTANCE", get=_get_share_distance, set=_set_share_distance)
    # What share_distance was set to, in scene units; -1: not set (SHARE_DISTANCE_METRES in the scene's units).
    share_distance_set: FloatProperty(default=-1.0, options={"HIDDEN"})
    # What an update may skip: Live draws again when it changes (skipped panes are drawn, full detail back).
    use_culling: BoolProperty(
        name="Skip Unseen Panes",
        description="Do not redraw panes that face away, lie off screen or are smaller than a pixel",
        default=True, update=_glass_setting_changed)
    use_lod: BoolProperty(
        name="Detail Follows Size",
        description="Draw far and grazing panes with fewer pixels (never more than their Resolution)",
        default=True, update=_glass_setting_changed)
    use_dirty: BoolProperty(
        name="Redraw Only Changes",
        description="Redraw a pane only when something it reflects has changed",
        default=True, update=_glass_setting_changed)
    fallback_samples: IntProperty(
        name="Engine Samples",
        description="Without a GPU the render engine renders each reflection camera: Cycles samples per camera "
                    "(the scene's own sample count is left as it is)",
        default=16, min=1, max=4096)
    eye: EnumProperty(name="Eye", items=EYE_ITEMS, default="AUTO", update=_glass_setting_changed,
                      description="Whose view the reflections are drawn for while you work. Renders always "
                      "use the scene camera")
    solid_color_backup: StringProperty(
        default="", description="The Solid viewports Live switched to Texture colour, and their colour before")
    active_glass_index: IntProperty(name="Glass", default=0, update=lambda self, ctx: _select_listed_glass(ctx))
    last_update_ms: FloatProperty(default=0.0)


def _select_listed_glass(context):
    # The glass list shows scene.objects filtered, so the index is into scene.objects.
    scene = context.scene
    index = scene.curved_glass.active_glass_index
    if 0 <= index < len(scene.objects):
        obj = scene.objects[index]
        if context.view_layer.objects.get(obj.name) is not None:
            context.view_layer.objects.active = obj


classes = (CGR_FacetItem, CGR_MaterialBackup, CGR_GlassSettings, CGR_SceneSettings)


_register_classes, _unregister_classes = bpy.utils.register_classes_factory(classes)


def register():
    _register_classes()
    bpy.types.Object.curved_glass = PointerProperty(type=CGR_GlassSettings)
    bpy.types.Scene.curved_glass = PointerProperty(type=CGR_SceneSettings)


def unregister():
    del bpy.types.Scene.curved_glass
    del bpy.types.Object.curved_glass
    _unregister_classes()
