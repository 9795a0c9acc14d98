"""The reflection pipeline for one glass object: facetize, update, clear.

facetize: cut the glass into facets (core.facets), lay out their tiles
(core.atlas), and create what the add-on owns: the facet_index attribute, the
ReflectionUV map, the atlas image, the glass material and one camera per facet.

update: refit the facet planes to the current (evaluated, world-space) glass,
mirror the scene camera across each of them (core.mirror), build the virtual
cameras (core.projection), write the texture coordinates, draw every camera
into its tile (render.atlas_renderer) and upload the atlas.

clear: remove all of it and restore the object exactly.
"""

import time
from dataclasses import dataclass

import bpy
import numpy as np

from .. import compat
from ..core import atlas, facets, projection
from ..render import atlas_renderer, scene_batches, shaders
from ..render.gpu_context import ensure_gpu
from . import cameras, material, mesh_io
from .glass_objects import FACET_CAMERA_KEY, glass_objects
from .runtime import RUNTIME


class GlassError(Exception):
    """Something the user can fix; the message says what."""


@dataclass
class FacetPlan:
    facet_index: np.ndarray
    facets: list
    layout: atlas.AtlasLayout


def check_editable(obj):
    if obj is None:
        raise GlassError("Select a glass object first")
    if obj.type != "MESH":
        raise GlassError(f"'{obj.name}' is a {obj.type.lower()}, not a mesh: only mesh glass can be facetized")
    if obj.library is not None or obj.data.library is not None:
        raise GlassError(f"'{obj.name}' is linked from another file and cannot be edited: make it local first")
    if obj.override_library is not None and obj.data.library is not None:
        raise GlassError(f"'{obj.name}' is a library override with linked mesh data: make the mesh local first")


def scene_eye(scene, depsgraph):
    cam = scene.camera
    if cam is None:
        raise GlassError("The scene has no camera: add one and make it the active camera")
    if cam.type == "CAMERA" and cam.data.type != "PERSP":
        raise GlassError(
            f"The scene camera '{cam.name}' is {cam.data.type.lower()}: reflections need a perspective camera"
        )
    evaluated = cam.evaluated_get(depsgraph) if depsgraph is not None else cam
    eye = np.array(evaluated.matrix_world.translation, dtype=np.float64)
    if not np.isfinite(eye).all():
        raise GlassError(f"The scene camera '{cam.name}' has an invalid position")
    return eye


def max_texture_size():
    try:
        import gpu

        return int(gpu.capabilities.max_texture_size_get())
    except Exception:
        return atlas.MAX_ATLAS_SIZE


def plan_facets(obj, depsgraph, count, method, tolerance, resolution):
    """Everything facetize will write, computed before anything is written."""
    check_editable(obj)
    attr = obj.data.attributes.get(mesh_io.FACET_ATTRIBUTE)
    if attr is not None and not obj.curved_glass.is_facetized:
        raise GlassError(f"'{obj.name}' already has an attribute named '{mesh_io.FACET_ATTRIBUTE}' of its own")
    if len(obj.data.polygons) == 0:
        raise GlassError(f"'{obj.name}' has no faces")
    glass = mesh_io.GlassMesh(obj, depsgraph)
    if not glass.is_finite:
        raise GlassError(f"'{obj.name}' has vertices with invalid (NaN or infinite) coordinates")
    try:
        facet_index = facets.divide(glass.surface, count, method, tolerance)
        fitted = facets.fit_facets(glass.surface, facet_index)
        sizes = [atlas.tile_size(f.half_size, resolution) for f in fitted]
        layout = atlas.pack(sizes, max_size=min(max_texture_size(), atlas.MAX_ATLAS_SIZE))
    except (facets.FacetError, atlas.AtlasError) as error:
        raise GlassError(f"'{obj.name}': {error}") from error
    return FacetPlan(facet_index, fitted, layout)


def _ensure_image(obj, width, height):
    settings = obj.curved_glass
    image = settings.image
    if image is not None and tuple(image.size) != (width, height):
        image.scale(width, height)
    if image is None:
        image = bpy.data.images.new(f"{obj.name} Reflection", width, height, alpha=True, float_buffer=True)
        image.colorspace_settings.name = compat.linear_colorspace()
        image.file_format = "OPEN_EXR"
        image["curved_glass_atlas"] = obj.name
        settings.image = image
    return image


def _assign_material(obj, mat):
    settings = obj.curved_glass
    if len(settings.material_backup) == 0 and settings.material is None:
        for slot in obj.material_slots:
            backup = settings.material_backup.add()
            backup.material = slot.material
            backup.link = slot.link
        if len(obj.material_slots) == 0:
            obj.data.materials.append(mat)
    for slot in obj.material_slots:
        slot.material = mat
    settings.material = mat


def _restore_materials(obj):
    settings = obj.curved_glass
    backups = list(settings.material_backup)
    if backups:
        for slot, backup in zip(obj.material_slots, backups):
            slot.material = backup.material
    elif settings.material is not None and len(obj.data.materials) == 1 and obj.data.materials[0] == settings.material:
        obj.data.materials.pop()
    settings.material_backup.clear()


def apply_facetize(obj, scene, plan, values):
    """Write a FacetPlan onto the object; on any failure, undo all of it."""
    settings = obj.curved_glass
    was_facetized = settings.is_facetized
    try:
        for key, value in values.items():
            setattr(settings, key, value)
        mesh = obj.data
        mesh_io.write_facet_index(mesh, plan.facet_index)
        if mesh.uv_layers.get(mesh_io.UV_MAP) is None:
            settings.previous_active_uv = mesh.uv_layers.active_index
            settings.previous_render_uv = next((i for i, l in enumerate(mesh.uv_layers) if l.active_render), -1)
            mesh_io.ensure_uv_map(mesh)
            settings.owns_uv_map = True
            _restore_active_uv(mesh, settings.previous_active_uv, settings.previous_render_uv)
        image = _ensure_image(obj, plan.layout.width, plan.layout.height)
        settings.atlas_size = (plan.layout.width, plan.layout.height)
        mat = settings.material or material.build_material(f"{obj.name} Reflective Glass", image, settings)
        material.apply_settings(mat, settings)
        material.set_image(mat, image)
        _assign_material(obj, mat)
        collection = cameras.ensure_collection(obj, scene)
        old_cameras = [item.camera for item in settings.facet_data]
        settings.facet_data.clear()
        for index, (facet, tile) in enumerate(zip(plan.facets, plan.layout.tiles)):
            item = settings.facet_data.add()
            reused = old_cameras[index] if index < len(old_cameras) else None
            item.camera = reused if reused is not None else cameras.facet_camera_object(obj, index, collection)
            item.tile = (tile.x, tile.y, tile.width, tile.height)
            item.centre = facet.centre
            item.normal = facet.normal
        for extra in old_cameras[len(plan.facets):]:
            if extra is not None:
                data = extra.data
                bpy.data.objects.remove(extra)
                if data.users == 0:
                    bpy.data.cameras.remove(data)
        RUNTIME.last_uv.pop(obj.name, None)
        RUNTIME.stats_for(obj.name).facets = len(plan.facets)
    except Exception:
        if not was_facetized:
            clear_glass(obj)
        raise


def _restore_active_uv(mesh, active, render):
    if 0 <= active < len(mesh.uv_layers):
        mesh.uv_layers.active_index = active
    if 0 <= render < len(mesh.uv_layers):
        mesh.uv_layers[render].active_render = True


def clear_glass(obj):
    """Remove everything the add-on made for this glass; the object is as before."""
    settings = obj.curved_glass
    cameras.remove_cameras(obj)
    _restore_materials(obj)
    mat = settings.material
    settings.material = None
    if mat is not None and mat.users == 0:
        bpy.data.materials.remove(mat)
    image = settings.image
    settings.image = None
    if image is not None and image.users == 0:
        bpy.data.images.remove(image)
    mesh = obj.data
    attr = mesh.attributes.get(mesh_io.FACET_ATTRIBUTE)
    if attr is not None:
        mesh.attributes.remove(attr)
    if settings.owns_uv_map:
        layer = mesh.uv_layers.get(mesh_io.UV_MAP)
        if layer is not None:
            mesh.uv_layers.remove(layer)
        _restore_active_uv(mesh, settings.previous_active_uv, settings.previous_render_uv)
    settings.facet_data.clear()
    RUNTIME.stats.pop(obj.name, None)
    RUNTIME.last_uv.pop(obj.name, None)
    obj.property_unset("curved_glass")


def _tile(item):
    return atlas.Tile(*item.tile)


def _glass_opacity(obj):
    # Other glass is drawn with its base transparency, not its reflection.
    return 0.25


@dataclass
class FacetViews:
    """The virtual cameras of one glass for the current eye, and its UVs."""

    glass: mesh_io.GlassMesh
    facets: list
    layout: atlas.AtlasLayout
    views: list  # atlas_renderer.TileView, facet index -> view or None
    loop_uv: np.ndarray


def facet_views(obj, scene, depsgraph):
    """Refit the facets to the glass as it is now and mirror the eye across each."""
    settings = obj.curved_glass
    facet_index = mesh_io.read_facet_index(obj.data)
    if facet_index is None or facet_index.max() + 1 != len(settings.facet_data):
        raise GlassError(f"'{obj.name}' was edited since it was facetized: facetize it again")
    eye = scene_eye(scene, depsgraph)
    width, height = settings.atlas_size
    glass = mesh_io.GlassMesh(obj, depsgraph)
    fitted = facets.fit_facets(glass.surface, facet_index)
    layout = atlas.AtlasLayout(width, height, [_tile(item) for item in settings.facet_data])
    loop_facet = facet_index[glass.loop_face]
    loop_uv = np.zeros((len(loop_facet), 2), dtype=np.float64)
    far = _far_distance(scene)
    views = []
    for index, facet in enumerate(fitted):
        tile = layout.tiles[index]
        try:
            cam = projection.facet_camera(settings.projection, eye, facet, tile.raster(), far)
        except projection.DegenerateView:
            views.append(None)
            continue
        views.append(atlas_renderer.TileView(tile, cam))
        picked = loop_facet == index
        loop_uv[picked] = layout.to_atlas_uv(index, cam.project(glass.loop_positions[picked]))
    loop_uv = np.nan_to_num(loop_uv, nan=0.0, posinf=0.0, neginf=0.0).astype(np.float32)
    return FacetViews(glass, fitted, layout, views, loop_uv)


@dataclass
class GlassFrame:
    """One update's results for one glass: everything apply_frame writes."""

    pixels: np.ndarray  # (H, W, 4) float32 atlas
    loop_uv: np.ndarray  # (loops, 2) float32
    cameras: list  # (facet index, VirtualCamera, tile) for the views drawn
    timings: object  # atlas_renderer.RenderTimings
    facet_count: int


def render_glass(obj, scene, depsgraph):
    """Draw the reflections of one glass on the GPU; writes nothing to Blender data."""
    ensure_gpu()
    planned = facet_views(obj, scene, depsgraph)
    width, height = planned.layout.width, planned.layout.height
    cache, pool = RUNTIME.caches()
    shader = shaders.surface_shader()
    skip = {obj.name} | {o.name for o in scene.objects if FACET_CAMERA_KEY in o.keys()}
    others = {g.name: _glass_opacity(g) for g in glass_objects(scene) if g.name != obj.name}
    items = scene_batches.collect_draw_items(depsgraph, cache, shader, skip, others)
    lighting = scene_batches.scene_lighting(scene, depsgraph)
    background = scene_batches.world_color(scene)
    views = [view for view in planned.views if view is not None]
    pixels, timings = atlas_renderer.render_atlas(width, height, views, items, lighting, background, pool)
    placed = [(i, v.camera, v.tile) for i, v in enumerate(planned.views) if v is not None]
    return GlassFrame(pixels, planned.loop_uv, placed, timings, len(planned.facets))


def apply_frame(obj, scene, frame):
    """Write a GlassFrame into Blender: atlas pixels, UVs and facet cameras (CPU only)."""
    settings = obj.curved_glass
    height, width = frame.pixels.shape[:2]
    image = settings.image
    if image is None or tuple(image.size) != (width, height):
        image = _ensure_image(obj, width, height)
        if settings.material is not None:
            material.set_image(settings.material, image)
    collection = None
    for index, virtual_camera, tile in frame.cameras:
        item = settings.facet_data[index]
        if item.camera is None or item.camera.name not in bpy.data.objects:
            collection = collection or cameras.ensure_collection(obj, scene)
            item.camera = cameras.facet_camera_object(obj, index, collection)
        cameras.place_camera(item.camera, virtual_camera, tile.width, tile.height)
    uv_bytes = frame.loop_uv.tobytes()
    if RUNTIME.last_uv.get(obj.name) != uv_bytes:
        mesh_io.write_uvs(obj.data, frame.loop_uv)
        RUNTIME.last_uv[obj.name] = uv_bytes
    start = time.perf_counter()
    image.pixels.foreach_set(frame.pixels.ravel())
    image.update()
    timings = frame.timings
    timings.upload_ms = (time.perf_counter() - start) * 1000.0

    stats = RUNTIME.stats_for(obj.name)
    stats.facets = frame.facet_count
    stats.rendered = timings.rendered
    stats.draw_ms, stats.readback_ms, stats.upload_ms = timings.draw_ms, timings.readback_ms, timings.upload_ms
    stats.texture_bytes = width * height * 16
    stats.status = f"{timings.rendered}/{frame.facet_count} facets in {timings.total_ms:.1f} ms"
    stats.error = ""
    return stats


def update_glass(obj, scene, depsgraph):
    """Re-render the reflections of one facetized glass; returns its GlassStats."""
    return apply_frame(obj, scene, render_glass(obj, scene, depsgraph))


def _far_distance(scene):
    cam = scene.camera
    clip = cam.data.clip_end if cam is not None and cam.type == "CAMERA" else 1000.0
    return max(clip * 2.0, 100.0)


def update_all(scene, depsgraph):
    """Update every enabled glass of the scene; returns {name: error or None}.

    During a batch animation render the frames were drawn ahead of time (see
    prerender_frames): they are only uploaded here, which needs no GPU.
    """
    results = {}
    frame = scene.frame_current
    for obj in glass_objects(scene):
        if not obj.curved_glass.enabled:
            continue
        try:
            ahead = RUNTIME.prerendered.get((obj.name, frame))
            if ahead is not None:
                apply_frame(obj, scene, ahead)
            else:
                update_glass(obj, scene, depsgraph)
            results[obj.name] = None
        except GlassError as error:
            RUNTIME.stats_for(obj.name).error = str(error)
            results[obj.name] = str(error)
    return results


def prerender_frames(scene, frames, budget_bytes=2 * 2**30):
    """Draw the reflections of a frame range now, for a render that follows.

    Blender's batch animation render leaves no GPU context between frames,
    so the frames are drawn while one exists (when the render starts) and
    each is uploaded when its frame comes. Returns how many frames were
    drawn; it stops early, with a warning, past the memory budget.
    """
    original = scene.frame_current
    used = 0
    done = 0
    try:
        for frame in frames:
            scene.frame_set(frame)
            depsgraph = bpy.context.evaluated_depsgraph_get()
            for obj in glass_objects(scene):
                if not obj.curved_glass.enabled:
                    continue
                result = render_glass(obj, scene, depsgraph)
                used += result.pixels.nbytes + result.loop_uv.nbytes
                RUNTIME.prerendered[(obj.name, frame)] = result
            done += 1
            if used > budget_bytes:
                print(f"curved_glass: reflections drawn ahead for {done} frames only (memory); "
                      "render longer animations with `--command curved_glass render` or bake them")
                break
    finally:
        scene.frame_set(original)
    return done
