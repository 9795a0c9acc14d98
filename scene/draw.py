"""Drawing a glass set's reflections for an eye, redrawing only what changed.

With change tracking, a group is drawn only when its camera moved or an
object whose bounds meet its reflection frustum changed, and then only
where that object was or is, if that is all (scene/pane_changes.py); the
others keep their last pixels (RUNTIME.previous). Culled groups keep theirs too. Which
renderer draws is scene/renderers.py's choice. Nothing is written to Blender
data here: the GlassFrame goes to scene/upload.py.
"""

import time
from typing import NamedTuple

import bpy

from ..core import atlas
from ..core.set_settings import NONE
from ..core.ray_scene import RayScene
from ..render import gpu_context, scene_batches, shaders, surface_looks
from . import exact_casts, exact_image, glass_checks, material, pane_changes, ray_targets, renderers, world_sky
from . import visibility as scene_visibility
from .eye import current_eye, stereo_note
from .glass_frame import frame_of
from .glass_objects import facet_camera_names, glass_objects
from .glass_sets import read_settings, set_members
from .render_state import STATE, render_running
from .runtime import RUNTIME
from .views import facet_views

# Other glass is drawn with its base transparency, not its reflection.
OTHER_GLASS_OPACITY = 0.25


class PaneViews(NamedTuple):
    """The pane images' atlas: the planned views with their tiles at scale (SetSettings.pane_scale)."""

    views: list  # TileView or None per group
    width: int
    height: int
    scale: int


def pane_views(planned, scale):
    """The PaneViews of planned at scale: Exact searches the glass's image at that scale too."""
    if scale * max(planned.width, planned.height) > atlas.MAX_ATLAS_SIZE:
        scale = 1  # the GPU's largest texture: the panes keep the glass's texels
    if scale == 1:
        return PaneViews(planned.views, planned.width, planned.height, 1)
    views = [atlas.TileView(atlas.scaled_tile(v.tile, scale), v.camera) if v is not None else None
             for v in planned.views]
    return PaneViews(views, planned.width * scale, planned.height * scale, scale)


def correction_scene(settings, depsgraph, skip, see_through, cache_name, items=None, visibility=None):
    """The RayScene for the curvature correction, or None when the set does not follow the curve."""
    return (ray_scene(depsgraph, skip, see_through, cache_name, items=items, visibility=visibility)
            if settings.corrected else None)


def ray_scene(depsgraph, skip, see_through, cache_name, shaded=False, items=None, visibility=None):
    """The RayScene of what the glass set reflects (skip, see_through: names left out).

    shaded: its targets keep their TriangleSurfaces, for shading hits (Exact's cast rays), and what moved
    is cast in world space (Exact keeps casts, which must match fresh ones). items: the DrawItems of this
    update's walk, when drawn with the GPU: the targets come from them while no mesh changed. visibility:
    a render's scene.visibility.RenderVisibility (None: what the viewport shows).
    """
    if shaded and RUNTIME.shaded_triangles is None:
        RUNTIME.shaded_triangles = ray_targets.TriangleCache(with_surface=True)
    if not shaded and RUNTIME.triangles is None:
        RUNTIME.triangles = ray_targets.TriangleCache()
    cache = RUNTIME.shaded_triangles if shaded else RUNTIME.triangles
    targets = ray_targets.targets_from_items(items, cache, see_through) if items is not None else None
    if targets is None:
        targets = ray_targets.collect_ray_targets(depsgraph, cache, skip, see_through, visibility)
    # One cache per glass set: it remembers what moved since that set's last update.
    return RayScene(targets, RUNTIME.bvh.setdefault(cache_name, {}), world_space=shaded)


def note_unfollowed(planned, members):
    """Note the members whose modifiers change their faces: planning read their meshes without them."""
    by_name = {m.name: m for m in members}
    for mv in planned.members:
        if not mv.glass.uses_evaluated and mv.obj_name in by_name:
            note = glass_checks.unfollowed_note(by_name[mv.obj_name])
            if note:
                renderers.add_note([mv.obj_name], note)


def render_glass(obj, scene, depsgraph, eye=None, settings=None, scene_glass=None, members=None, **overrides):
    """Draw the reflections of obj's glass set for the eye (core.eye.Eye); returns a GlassFrame.

    eye: current_eye(scene, depsgraph) when not given. settings: the set's
    SetSettings, read here when not given, with overrides (culling, lod,
    dirty) applied. scene_glass: glass_objects(scene), and members:
    set_members(obj, scene), where the caller has them.
    """
    gpu_context.ensure_window_context()  # the shaders and images below are GPU work too
    try:
        return _drawn_frame(obj, scene, depsgraph, eye, settings, scene_glass, members, overrides)
    finally:
        if RUNTIME.offscreens is not None:
            RUNTIME.offscreens.settle()  # while every window it drew in is open (render/atlas_renderer.py)


def _drawn_frame(obj, scene, depsgraph, eye, settings, scene_glass, members, overrides):
    started = time.perf_counter()
    eye = current_eye(scene, depsgraph) if eye is None else eye
    engine = renderers.engine_needed()
    if engine:
        renderers.check_engine_allowed()
    glass = glass_objects(scene) if scene_glass is None else scene_glass  # scanned once: a façade has thousands
    members = set_members(obj, scene, glass) if members is None else members
    settings = (read_settings(members, scene) if settings is None else settings).with_overrides(**overrides)
    exact_shown_flat = engine and settings.exact
    if exact_shown_flat:
        # Exact's search runs on the GPU: without one the panes are shown flat.
        settings = settings.with_overrides(correction=NONE)
    render_notes, visibility = [], None
    if settings.in_render:  # what the render shows: its view layer, and its visibility
        depsgraph = scene_visibility.render_depsgraph(scene, depsgraph, members)
        visibility = scene_visibility.render_visibility(scene, scene.render.engine)
        render_notes = [scene_visibility.rendered_layer_note(scene, depsgraph.view_layer),
                        scene_visibility.viewport_hidden_note(depsgraph.view_layer, visibility), stereo_note(scene)]
    image = members[0].curved_glass.image
    image_name = image.name if image is not None else members[0].name
    member_names = {m.name for m in members}
    skip = member_names | facet_camera_names(scene)
    others = {g.name: OTHER_GLASS_OPACITY for g in glass if g.name not in member_names}
    items = None
    if not engine:
        # Other glass shows its tint as its settings say now: its material takes them only when its own
        # set is updated, which may come after this one (a tint changed with Live on showed stale here).
        other_looks = {g.name: surface_looks.SurfaceLook(base_color=material.display_color(g.curved_glass))
                       for g in glass if g.name in others}
        # One walk of the depsgraph: what is drawn is also what the rays meet and what bounds the scene.
        cache, pool = RUNTIME.caches()
        shader = shaders.surface_shader()
        items = scene_batches.collect_draw_items(depsgraph, cache, shader, skip, others, other_looks, visibility)
    # Exact's one ray scene: its frusta grow to the hits of rays from its glass, and its unseen texels are
    # cast into it (neither while the viewer's view moves).
    exact_scene = (ray_scene(depsgraph, skip, others, image_name, shaded=True, items=items, visibility=visibility)
                   if settings.exact and settings.exact_casts and items is not None else None)
    planned = facet_views(members, eye, settings, depsgraph, RUNTIME,
                          exact_scene if exact_scene is not None
                          else correction_scene(settings, depsgraph, skip, others, image_name, items, visibility),
                          exact_image.drawn_bounds(items) if items is not None else None)
    # Its cameras see all the set reflects: the viewer's Clip End limits what it sees directly, not its reflections.
    eye = planned.eye
    if engine:  # no GPU: the slow path, each camera rendered with the render engine
        pixels, timings = renderers.render_without_gpu(planned, members, image_name, scene, depsgraph,
                                                       exact_shown_flat)
        note_unfollowed(planned, members)
        timings.extra["update_ms"] = (time.perf_counter() - started) * 1000.0
        return frame_of(planned, members, image_name, pixels, timings, eye)
    # Live in the UI does not wait for the world's bake (seconds): it draws the last one until the new one lands.
    interactive = STATE.updating and not settings.in_render and not bpy.app.background and not render_running()
    sky, sky_note = world_sky.read_sky(scene.world, scene.frame_current_final, wait=not interactive)
    # Where the world shows a sky, what meets nothing, and the light a surface gets from the world, is its mean.
    background = sky.mean() if sky is not None else scene_batches.world_color(scene)
    lighting = scene_batches.scene_lighting(scene, depsgraph, visibility, ambient=background,
                                            world_sun=sky.light()[1] if sky is not None else None)
    render_notes.append(sky_note)
    render_notes.append(surface_looks.unfollowed_note(look for item in items for look in item.looks))
    if lighting.left_out:
        render_notes.append(f"Reflections are lit by the {len(lighting.positions)} strongest of the scene's "
                            f"{len(lighting.positions) + lighting.left_out} lights: the weakest "
                            f"{lighting.left_out} are left out")
    # Exact in the key: a tile kept from before Exact has no depth in its alpha; and a tile drawn with
    # other anti-aliasing or texture filtering (a render's, then the viewport's) is drawn again.
    global_key = (tuple(map(tuple, lighting.positions)), tuple(map(tuple, lighting.colors)),
                  tuple(map(tuple, lighting.spots)),
                  tuple(lighting.ambient), tuple(background), settings.exact, settings.supersampling,
                  settings.cycles_filtering, sky.key if sky is not None else None)
    panes = pane_views(planned, settings.pane_scale)
    previous = RUNTIME.previous.get(image_name)
    if previous is not None and previous[0].shape[:2] != (panes.height, panes.width):
        previous = None
    tracking = settings.tracks_changes
    states = [pane_changes.item_state(item) for item in items] if tracking or settings.exact else None
    keys = pane_changes.view_keys(planned, items, states, global_key, tracking)
    draw, regions = pane_changes.redraws(planned, panes, keys, previous[1] if previous is not None else None,
                                         tracking)
    drawn = [panes.views[g] for g in draw]
    pixels, timings = renderers.draw_atlas(members, settings, scene, panes.width, panes.height, drawn, items,
                                           lighting, background, pool, with_depth=settings.exact,
                                           regions=[regions.get(g) for g in draw], sky=sky)
    timings.extra["pane_scale"] = panes.scale
    note_unfollowed(planned, members)  # after draw_atlas, which says this update's note first
    for note in filter(None, render_notes):
        renderers.add_note([m.name for m in members], note)
    timings.extra["drawn_in_part"] = sum(1 for _x, _y, w, h in regions.values() if w > 0 and h > 0)
    if regions:  # their tiles' other texels are the last update's
        pane_changes.keep_outside(pixels, previous[0], panes.views, regions)
    # The Exact search reads each texel's depth from the atlas alpha; with none kept, nothing is cast.
    cast = (exact_casts.CastScene(exact_scene,
                                  items, lighting,
                                  (global_key, tuple(states)), (global_key, tuple((s[0], s[3], s[4]) for s in states)),
                                  settings.cycles_filtering)
            if settings.exact and settings.exact_casts and timings.extra.get("depth_in_alpha") else None)
    if settings.exact:
        exact_image.depth_into_alpha(pixels, timings, drawn)
    known = {}
    if previous is not None:
        # Groups not drawn this time keep what they showed before. Groups with no
        # glass now (cleared from the set) have no tile to keep: their keys go too,
        # so glass that undo brings back is redrawn.
        known = {group: key for group, key in previous[1].items()
                 if group < len(planned.views) and planned.group_facets[group] is not None}
        for group in range(len(planned.views)):
            if group in draw or planned.group_facets[group] is None:
                continue
            t = atlas.scaled_tile(planned.tiles[group], panes.scale)
            pixels[t.y:t.y + t.height, t.x:t.x + t.width] = previous[0][t.y:t.y + t.height, t.x:t.x + t.width]
    for group in draw:
        # Drawn without tracking: forget the key, so tracking redraws it next time.
        if group in keys:
            known[group] = keys[group]
        else:
            known.pop(group, None)
    kept = (pixels.copy(), known)
    if settings.exact:  # the glass's own image: the search's colour at every texel
        with_state = previous is not None and len(previous) > 2
        earlier, earlier_atlas = (previous[2], previous[0]) if with_state else (None, None)
        pixels, state = exact_image.exact_pixels(planned, panes, pixels, eye, background, pool, timings, draw,
                                                 earlier, cast, earlier_atlas, sky=sky)
        kept += (state,)
    RUNTIME.previous[image_name] = kept
    timings.extra["update_ms"] = (time.perf_counter() - started) * 1000.0  # planning and the ray casts too
    return frame_of(planned, members, image_name, pixels, timings, eye)
