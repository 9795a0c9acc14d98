"""The reflection pipeline: facetize, update, clear.

Glass facetized together forms a *glass set*: one atlas image, one material,
and one virtual camera per group of coplanar facets (core.planning), so a
curtain wall of many flat panels costs one render. A single object is a set
of one.

facetize: cut each glass into facets (core.facets), group coplanar facets,
lay out one tile per group (core.atlas), and create what the add-on owns:
the facet_index attribute, the ReflectionUV map, the atlas image, the glass
material and one camera per group.

update: refit the facet planes to the current (evaluated, world-space) glass,
mirror the scene camera across each group's plane (core.mirror), build the
virtual cameras (core.projection), cull what is not seen, size each tile's
raster to the facet's size on screen, write the texture coordinates, draw
only the groups whose view changed (render.atlas_renderer), and upload.

clear: remove all of it and restore each object exactly.
"""

import time
import uuid
from dataclasses import dataclass

import bpy
import numpy as np

from .. import compat
from ..core import atlas, correction, exact, facets, planning, projection
from ..core.mirror import mirror_point
from ..render import atlas_renderer, scene_batches, shaders
from . import cameras, material, mesh_io, ray_targets, renderers
from . import camera_data_image  # EXACT
from .glass_objects import ATLAS_KEY, FACET_CAMERA_KEY, facet_camera_names, glass_objects, is_glass
from .runtime import RUNTIME


class GlassError(Exception):
    """Something the user can fix; the message says what."""


@dataclass
class FacetPlan:
    """One object's share of a set plan."""

    obj_name: str
    facet_index: np.ndarray
    facets: list
    groups: np.ndarray = None  # set-wide group per facet


@dataclass
class SetPlan:
    plans: list  # FacetPlan per object, in set order
    group_facets: list  # core Facet per group
    layout: atlas.AtlasLayout  # one tile per group

    @property
    def facet_count(self):
        return sum(len(p.facets) for p in self.plans)


def check_editable(obj):
    if obj is None:
        raise GlassError("Select a glass object first")
    if obj.type != "MESH":
        raise GlassError(f"'{obj.name}' is a {obj.type.lower()}, not a mesh: only mesh glass can be facetized")
    if obj.library is not None or obj.data.library is not None:
        raise GlassError(f"'{obj.name}' is linked from another file and cannot be edited: make it local first")
    if obj.override_library is not None:
        raise GlassError(f"'{obj.name}' is a library override: make it local first (Object > Relations > Make Local)")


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


def plan_facets(obj, depsgraph, count, method, tolerance):
    """One object's facets, computed before anything is written."""
    check_editable(obj)
    attr = obj.data.attributes.get(mesh_io.FACET_ATTRIBUTE)
    if attr is not None and not is_glass(obj):
        raise GlassError(f"'{obj.name}' already has an attribute named '{mesh_io.FACET_ATTRIBUTE}' of its own")
    if obj.data.uv_layers.get(mesh_io.UV_MAP) is not None and not is_glass(obj):
        raise GlassError(f"'{obj.name}' already has a UV map named '{mesh_io.UV_MAP}' of its own: rename it first")
    if len(obj.data.polygons) == 0:
        raise GlassError(f"'{obj.name}' has no faces")
    glass = mesh_io.GlassMesh(obj, depsgraph)
    if not glass.is_finite:
        raise GlassError(f"'{obj.name}' has vertices with invalid (NaN or infinite) coordinates")
    try:
        facet_index = facets.divide(glass.surface, count, method, tolerance)
        fitted = facets.fit_facets(glass.surface, facet_index)
    except facets.FacetError as error:
        raise GlassError(f"'{obj.name}': {error}") from error
    if not all(np.isfinite(f.half_size).all() and np.isfinite(f.centre).all() for f in fitted):
        raise GlassError(f"'{obj.name}' is too large or degenerate to fit flat panes to")
    return FacetPlan(obj.name, facet_index, fitted)


def plan_set(plans, resolution, share_angle, share_distance):
    """Group coplanar facets across a set's objects and lay out their tiles."""
    flat = [f for plan in plans for f in plan.facets]
    groups = planning.coplanar_groups(flat, share_angle, share_distance)
    start = 0
    for plan in plans:
        plan.groups = groups[start:start + len(plan.facets)]
        start += len(plan.facets)
    group_facets = [planning.group_facet([f for f, g in zip(flat, groups) if g == index])
                    for index in range(int(groups.max()) + 1)]
    try:
        sizes = [atlas.tile_size(f.half_size, resolution) for f in group_facets]
        layout = atlas.pack(sizes, max_size=min(max_texture_size(), atlas.MAX_ATLAS_SIZE))
    except atlas.AtlasError as error:
        raise GlassError(str(error)) from error
    return SetPlan(plans, group_facets, layout)


def set_members(obj, scene, glass=None):
    """All glass of the scene in obj's set (obj included), in set order.

    Membership is the set id written by facetize, so it survives the atlas
    image being deleted; glass from files made before set ids is grouped by
    its shared atlas, as then. glass: glass_objects(scene), where the caller
    has it already.
    """
    settings = obj.curved_glass
    if settings.set_id:
        glass = glass_objects(scene) if glass is None else glass
        return [o for o in glass if o.curved_glass.set_id == settings.set_id] or [obj]
    image = settings.image
    if image is None:
        return [obj]
    glass = glass_objects(scene) if glass is None else glass
    return [o for o in glass if not o.curved_glass.set_id and o.curved_glass.image == image] or [obj]


def _same_set(a, b):
    """Whether two glass objects belong to one set (see set_members)."""
    sa, sb = a.curved_glass, b.curved_glass
    if sa.set_id or sb.set_id:
        return sa.set_id == sb.set_id
    return sa.image is not None and sa.image == sb.image


def _ensure_set_id(objects):
    """One set id on all of objects: theirs when they already share one, else a new one."""
    ids = {obj.curved_glass.set_id for obj in objects}
    if len(ids) == 1 and "" not in ids:
        return next(iter(ids))
    # Random, not derived from names: glass appended from another file keeps
    # its id and must not join a set of this file by chance.
    set_id = uuid.uuid4().hex
    for obj in objects:
        obj.curved_glass.set_id = set_id
    return set_id


def _ensure_image(objects, width, height):
    """The set's atlas at this size, made anew when it was deleted; every member points at it."""
    _ensure_set_id(objects)
    images = [o.curved_glass.image for o in objects]
    image = next((i for i in images if i is not None), None)
    if image is not None and tuple(image.size) != (width, height):
        image.scale(width, height)
    if image is None:
        image = bpy.data.images.new(f"{objects[0].name} Reflection", width, height, alpha=True, float_buffer=True)
        image.colorspace_settings.name = compat.linear_colorspace()
        image.file_format = "OPEN_EXR"
        image[ATLAS_KEY] = objects[0].name
    for obj, had in zip(objects, images):
        if had != image:
            obj.curved_glass.image = image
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
        obj.data.materials.clear()
    settings.material_backup.clear()


def apply_set(objects, scene, set_plan, values):
    """Write a SetPlan onto its objects; on any failure, undo all of it."""
    was_facetized = [is_glass(o) for o in objects]
    old_cameras = []
    # Sets merged into this one leave their atlas, material and collection.
    leftovers = {tuple(d.name if d is not None else None
                       for d in (o.curved_glass.image, o.curved_glass.material, o.curved_glass.collection))
                 for o in objects if is_glass(o)}
    try:
        for obj in objects:
            old_cameras += [item.camera for item in obj.curved_glass.facet_data if item.camera is not None]
            for key, value in values.items():
                setattr(obj.curved_glass, key, value)
        layout = set_plan.layout
        image = _ensure_image(objects, layout.width, layout.height)
        first = objects[0].curved_glass
        mat = next((o.curved_glass.material for o in objects if o.curved_glass.material is not None), None)
        if mat is None:
            mat = material.build_material(f"{objects[0].name} Reflective Glass", image, first)
        material.apply_settings(mat, first)
        material.set_image(mat, image)
        collection = cameras.ensure_collection(objects[0], scene)
        reusable = list(dict.fromkeys(old_cameras))
        group_cameras = []
        for index in range(len(set_plan.group_facets)):
            cam = reusable[index] if index < len(reusable) else cameras.facet_camera_object(objects[0], index, collection)
            cam[FACET_CAMERA_KEY] = index
            group_cameras.append(cam)
        for extra in reusable[len(set_plan.group_facets):]:
            data = extra.data
            bpy.data.objects.remove(extra)
            if data is not None and data.users == 0:
                bpy.data.cameras.remove(data)
        plan_id = uuid.uuid4().hex
        for obj, plan in zip(objects, set_plan.plans):
            settings = obj.curved_glass
            mesh = obj.data
            mesh_io.write_facet_index(mesh, plan.facet_index)
            if mesh.uv_layers.get(mesh_io.UV_MAP) is None:
                settings.previous_active_uv = mesh.uv_layers.active_index
                settings.previous_render_uv = next((i for i, l in enumerate(mesh.uv_layers) if l.active_render), -1)
                mesh_io.ensure_uv_map(mesh)
                settings.owns_uv_map = True
                _restore_active_uv(mesh, -1, settings.previous_render_uv)
            # Workbench's texture colour mode reads the active UV map, so the
            # reflection's map is made active; the render UV map is untouched
            # and clear() gives the previous active map back.
            mesh.uv_layers.active = mesh.uv_layers[mesh_io.UV_MAP]
            settings.atlas_size = (layout.width, layout.height)
            _assign_material(obj, mat)
            settings.collection = collection
            settings.facet_data.clear()
            for facet, group in zip(plan.facets, plan.groups):
                tile = layout.tiles[group]
                item = settings.facet_data.add()
                item.group = int(group)
                item.camera = group_cameras[group]
                item.tile = (tile.x, tile.y, tile.width, tile.height)
                item.centre = facet.centre
                item.normal = facet.normal
            settings.plan_id = plan_id
            RUNTIME.last_uv.pop(obj.name, None)
            RUNTIME.stats_for(obj.name).facets = len(plan.facets)
        RUNTIME.previous.pop(image.name, None)
        # By name, once each: several merged objects can name the same leftovers.
        for image_name, material_name, collection_name in leftovers:
            old_image = bpy.data.images.get(image_name) if image_name else None
            old_material = bpy.data.materials.get(material_name) if material_name else None
            old_collection = bpy.data.collections.get(collection_name) if collection_name else None
            if old_collection is not None and old_collection != collection:
                # Cameras reused for the merged set move over first.
                for cam in group_cameras:
                    if cam.name in old_collection.objects:
                        if cam.name not in collection.objects:
                            collection.objects.link(cam)
                        old_collection.objects.unlink(cam)
                cameras.remove_collection(old_collection)
            if old_material is not None and old_material != mat and old_material.users == 0:
                bpy.data.materials.remove(old_material)
            if old_image is not None and old_image != image and old_image.users == 0:
                bpy.data.images.remove(old_image)
    except Exception:
        for obj, was in zip(objects, was_facetized):
            if not was:
                clear_glass(obj, scene)
        raise


def _restore_active_uv(mesh, active, render):
    if 0 <= active < len(mesh.uv_layers):
        mesh.uv_layers.active_index = active
    if 0 <= render < len(mesh.uv_layers):
        mesh.uv_layers[render].active_render = True


def clear_glass(obj, scene=None):
    """Remove everything the add-on made for this glass; the object is as before.

    Data the object shares with other glass of its set (atlas, material,
    cameras of groups they still use) stays for them.
    """
    settings = obj.curved_glass
    exact_leftovers = camera_data_image.leftovers(obj)  # EXACT
    others = [o for o in (scene.objects if scene is not None else bpy.data.objects)
              if o != obj and is_glass(o) and _same_set(o, obj)]
    still_used = {item.camera for o in others for item in o.curved_glass.facet_data if item.camera is not None}
    for item in settings.facet_data:
        cam = item.camera
        item.camera = None
        if cam is not None and cam not in still_used and cam.name in bpy.data.objects:
            data = cam.data
            bpy.data.objects.remove(cam)
            if data is not None and data.users == 0:
                bpy.data.cameras.remove(data)
    collection = settings.collection
    settings.collection = None
    if collection is not None and not others:
        cameras.remove_collection(collection)
    _restore_materials(obj)
    mat = settings.material
    settings.material = None
    if mat is not None and mat.users == 0:
        bpy.data.materials.remove(mat)
    image = settings.image
    settings.image = None
    if image is not None and image.users == 0:
        RUNTIME.previous.pop(image.name, None)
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
    for cache in (RUNTIME.stats, RUNTIME.last_uv, RUNTIME.rays, RUNTIME.meshes, RUNTIME.fits, RUNTIME.set_geometry):
        cache.pop(obj.name, None)
    obj.property_unset("curved_glass")
    camera_data_image.remove_leftovers(exact_leftovers)  # EXACT


def _tile(item):
    return atlas.Tile(*item.tile)


def _glass_opacity(obj):
    # Other glass is drawn with its base transparency, not its reflection.
    return 0.25


@dataclass
class MemberView:
    obj_name: str
    glass: mesh_io.GlassMesh
    facets: list
    facet_index: np.ndarray
    groups: np.ndarray  # group per facet


@dataclass
class SetViews:
    """The virtual cameras of one glass set for the current eye."""

    members: list  # MemberView
    group_facets: list  # core Facet per group, refitted
    tiles: list  # full atlas Tile per group
    views: list  # TileView per group (the raster actually drawn), None if degenerate
    visible: list  # bool per group
    culled: dict  # reason -> count
    width: int
    height: int
    loop_uv: dict  # obj name -> (loops, 2) float32
    correction: object = None  # core.correction.CorrectionStats, when the curvature correction ran

    @property
    def facet_count(self):
        return sum(len(m.facets) for m in self.members)


def scene_view_projection(scene, depsgraph):
    cam = scene.camera.evaluated_get(depsgraph)
    r = scene.render
    width = max(1, int(r.resolution_x * r.resolution_percentage / 100))
    height = max(1, int(r.resolution_y * r.resolution_percentage / 100))
    projection_matrix = np.array(cam.calc_matrix_camera(depsgraph, x=width, y=height,
                                                        scale_x=r.pixel_aspect_x, scale_y=r.pixel_aspect_y))
    view = np.linalg.inv(np.array(cam.matrix_world))
    return projection_matrix @ view, width, height


@dataclass
class SetGeometry:
    """What a set's planning takes from its glass alone, whatever the eye.

    Rebuilt only when a member's geometry, facet index or facet data changed:
    a wall of a thousand panels is otherwise only read, not planned again.
    """

    members: list  # MemberView
    grouped: list  # the facets of each group
    group_facets: list  # one core Facet per group, None for a group with no glass
    tiles: dict  # group -> full atlas Tile
    group_count: int
    loop_groups: np.ndarray  # the group of every corner, members one after another (-1: no facet)
    loop_positions: np.ndarray  # (corners, 3) world space
    loop_order: np.ndarray  # the corners sorted by group
    group_spans: list  # (group, start, end) into loop_order, for groups >= 0
    loop_counts: list  # corners per member


def _read_member(member, depsgraph, corrected):
    """What planning reads from one member each update: (glass, facet index, key).

    key says whether anything planning uses changed since the last read; it is
    None where that cannot be known (glass read with its corner normals).
    """
    facet_raw, facet_index, facet_count = mesh_io.read_facet_index(member.data)
    settings = member.curved_glass
    if facet_index is None or facet_count != len(settings.facet_data):
        raise GlassError(f"'{member.name}' was edited since it was facetized: facetize it again")
    glass = mesh_io.GlassMesh(member, depsgraph, with_normals=corrected)
    if glass.key is None:
        return glass, facet_index, None
    # Only facetize writes the facet data, and it renews plan_id when it does;
    # glass from files made before plan_id has its facet data read instead.
    plan = settings.plan_id or _facet_data(settings.facet_data)[2]
    return glass, facet_index, (member.name, glass.key, facet_raw, plan)


def _facet_data(items):
    """(group per facet, tile per facet (x, y, w, h), their bytes) of a member's facet data."""
    # foreach_get: item by item, property access costs more than the rest for walls of many panels.
    groups = np.empty(len(items), dtype=np.int32)
    items.foreach_get("group", groups)
    tiles = np.empty(len(items) * 4, dtype=np.int32)
    items.foreach_get("tile", tiles)
    return groups.astype(np.int64), tiles.reshape(-1, 4), groups.tobytes() + tiles.tobytes()


def set_geometry(members, depsgraph, corrected):
    """The SetGeometry of members; corrected: names of the members with curvature correction."""
    reads = [_read_member(member, depsgraph, member.name in corrected) for member in members]
    signature = tuple(read[2] for read in reads)
    cache_key = members[0].name
    cached = RUNTIME.set_geometry.get(cache_key)
    if None not in signature and cached is not None and cached[0] == signature:
        return cached[1]
    member_views, tiles, group_count = [], {}, 0
    for member, (glass, facet_index, _key) in zip(members, reads):
        # Refitting costs more than the rest of the planning: reuse the fit
        # while the glass's world-space geometry is unchanged.
        fit_key = (hash(glass.surface.positions.tobytes()), hash(facet_index.tobytes()))
        fit = RUNTIME.fits.get(member.name)
        if fit is not None and fit[0] == fit_key:
            fitted = fit[1]
        else:
            fitted = facets.fit_facets(glass.surface, facet_index)
            RUNTIME.fits[member.name] = (fit_key, fitted)
        groups, tile_values, _raw = _facet_data(member.curved_glass.facet_data)
        for group, tile in zip(groups.tolist(), tile_values.tolist()):
            if group not in tiles:
                tiles[group] = atlas.Tile(*tile)
        group_count = max(group_count, int(groups.max()) + 1)
        member_views.append(MemberView(member.name, glass, fitted, facet_index, groups))
    grouped = [[] for _ in range(group_count)]
    for mv in member_views:
        for facet, group in zip(mv.facets, mv.groups):
            grouped[group].append(facet)
    # Groups left empty (their glass was cleared from the set) are skipped.
    group_facets = [planning.group_facet(m) if m else None for m in grouped]
    loop_groups = [_loop_groups(mv) for mv in member_views]
    counts = [len(g) for g in loop_groups]
    loop_groups = np.concatenate(loop_groups) if loop_groups else np.zeros(0, dtype=np.int64)
    positions = (np.concatenate([mv.glass.loop_positions for mv in member_views]) if member_views
                 else np.zeros((0, 3)))
    order = np.argsort(loop_groups, kind="stable")
    sorted_groups = loop_groups[order]
    starts = np.flatnonzero(np.r_[True, sorted_groups[1:] != sorted_groups[:-1]]) if len(order) else np.zeros(0, int)
    ends = np.r_[starts[1:], len(order)].astype(int)
    spans = [(int(sorted_groups[a]), int(a), int(e)) for a, e in zip(starts, ends) if sorted_groups[a] >= 0]
    geometry = SetGeometry(member_views, grouped, group_facets, tiles, group_count, loop_groups, positions,
                           order, spans, counts)
    if None not in signature:
        RUNTIME.set_geometry[cache_key] = (signature, geometry)
    else:
        RUNTIME.set_geometry.pop(cache_key, None)
    return geometry


def facet_views(obj, scene, depsgraph, culling=None, lod=None, ray_scene=None, members=None):
    """Refit the facets of obj's set and mirror the eye across each group's plane.

    members: set_members(obj, scene), where the caller has it already.
    """
    members = set_members(obj, scene) if members is None else members
    first = members[0].curved_glass
    scene_settings = scene.curved_glass
    culling = scene_settings.use_culling if culling is None else culling
    lod = scene_settings.use_lod if lod is None else lod
    eye = scene_eye(scene, depsgraph)
    width, height = first.atlas_size
    corrected = {m.name for m in members if m.curved_glass.correction == "VERTEX"} if ray_scene is not None else ()
    exact_names = {m.name for m in members if m.curved_glass.correction == "PIXEL"}  # EXACT
    corrected = set(corrected) | exact_names  # EXACT: corner normals for the widening
    geometry = set_geometry(members, depsgraph, corrected)
    member_views, grouped, group_facets = geometry.members, geometry.grouped, geometry.group_facets
    group_count, tiles = geometry.group_count, geometry.tiles
    if culling or lod:
        view_projection, screen_w, screen_h = scene_view_projection(scene, depsgraph)
    far = _far_distance(scene)
    start = time.perf_counter()
    reflected, fix_stats = _reflected_points([mv for mv in member_views if mv.obj_name not in exact_names],  # EXACT
                                             eye, ray_scene, far)
    uv_reflected = reflected  # EXACT: the Exact glass keeps flat UVs (Solid/Texture), its frusta widen to the far points
    bounds = camera_data_image.scene_bounds(depsgraph, {m.name for m in members}) if exact_names else None  # EXACT
    reflected = dict(reflected, **{mv.obj_name: exact.cached_far_points(
        eye, mv.glass.loop_positions, mv.glass.loop_normals, far, *(bounds or (None, None)))
        for mv in member_views if mv.obj_name in exact_names})
    fix_stats.extra["ms"] = (time.perf_counter() - start) * 1000.0  # the ray casts: the correction's cost
    # The set's corner groups, already worked out, split back member by member.
    member_loop_groups = np.split(geometry.loop_groups, np.cumsum(geometry.loop_counts)[:-1])
    group_points = _points_per_group(member_views, member_loop_groups, reflected, group_count)
    views, visible, culled = [], [], {}
    tile_list = [tiles.get(g, atlas.Tile(0, 0, 1, 1)) for g in range(group_count)]
    for group, facet in enumerate(group_facets):
        tile = tile_list[group]
        if facet is None:
            views.append(None)
            visible.append(False)
            continue
        seen, extent = True, float(max(tile.width, tile.height))
        if culling or lod:
            shown, reasons, pixels = planning.visible_on_screen_many(grouped[group], eye, view_projection,
                                                                     screen_w, screen_h)
            seen = bool(shown.any())
            extent = float(pixels.max())
            if not seen:
                culled[reasons[0]] = culled.get(reasons[0], 0) + 1
        raster_w, raster_h = tile.width, tile.height
        if lod and seen:
            raster_w, raster_h = planning.lod_raster(tile.width, tile.height, extent, atlas.GUTTER)
        drawn = atlas.Tile(tile.x, tile.y, raster_w, raster_h)
        grew = False  # EXACT
        if group_points[group] is not None and first.correction_margin > 0.0:
            # The frustum grows to hold what the curve reflects, within the margin.
            virtual_eye = mirror_point(eye, facet.centre, facet.normal)
            widen = exact.cached_widened_facet if exact_names else correction.widened_facet  # EXACT: remembered
            facet, grew = widen(facet, virtual_eye, group_points[group], first.correction_margin)
            fix_stats.widened += int(grew)
        try:
            if exact_names and grew:  # EXACT: a widened pane keeps its whole tile along both axes (unsquare pixels)
                cam = exact.fit_to_tile(projection.facet_camera(first.projection, eye, facet, None, far), drawn,
                                        atlas.GUTTER)
            else:
                cam = projection.facet_camera(first.projection, eye, facet, drawn.raster(), far)
        except projection.DegenerateView:
            views.append(None)
            visible.append(False)
            continue
        views.append(atlas_renderer.TileView(drawn, cam))
        visible.append(seen or not culling)
    layout = atlas.AtlasLayout(width, height, [v.tile if v is not None else t for v, t in zip(views, tile_list)])
    loop_uv = _loop_coordinates(geometry, views, layout, uv_reflected, fix_stats)  # EXACT: uv_reflected
    return SetViews(member_views, group_facets, tile_list, views, visible, culled, width, height, loop_uv,
                    fix_stats if reflected or fix_stats.skipped else None)


def _loop_groups(mv):
    """The group of each corner of a member; -1 for faces too degenerate for a facet."""
    loop_facet = mv.facet_index[mv.glass.loop_face]
    return np.where(loop_facet >= 0, mv.groups[np.maximum(loop_facet, 0)], -1)


def _loop_coordinates(geometry, views, layout, reflected, stats):
    """The ReflectionUV of every member's corners, {glass name: (loops, 2) float32}.

    The corners of all members are projected group by group, all of a group's
    at once, so a wall of many panels sharing one camera costs one projection.
    """
    member_views, counts = geometry.members, geometry.loop_counts
    if not counts:
        return {}
    positions = geometry.loop_positions
    corrected = bool(reflected)
    if corrected:
        fixes, valids = [], []
        for mv, count in zip(member_views, counts):
            points, valid = reflected.get(mv.obj_name, (None, None))
            fixes.append(points if points is not None else np.zeros((count, 3)))
            valids.append(valid if valid is not None else np.zeros(count, dtype=bool))
        fixes, valids = np.concatenate(fixes), np.concatenate(valids)
    uv = np.zeros((len(positions), 2), dtype=np.float64)
    for group, start, end in geometry.group_spans:
        if views[group] is None:
            continue
        picked = geometry.loop_order[start:end]
        camera = views[group].camera
        image_uv = camera.project(positions[picked])
        if corrected:
            image_uv, kept_flat = correction.corrected_coordinates(camera, fixes[picked], image_uv, valids[picked])
            stats.outside += int((kept_flat & valids[picked]).sum())
        uv[picked] = layout.to_atlas_uv(group, image_uv)
    uv = np.nan_to_num(uv, nan=0.0, posinf=0.0, neginf=0.0).astype(np.float32)
    bounds = np.cumsum([0] + counts)
    return {mv.obj_name: uv[a:b] for mv, a, b in zip(member_views, bounds[:-1], bounds[1:])}


def _reflected_points(member_views, eye, ray_scene, far):
    """Where each corner's smooth reflection meets the scene, for glass with curvature correction.

    Returns ({glass name: (points (L, 3), valid (L,))}, CorrectionStats).
    """
    stats = correction.CorrectionStats()
    out = {}
    for mv in member_views:
        normals = mv.glass.loop_normals
        if normals is None or not len(normals):
            continue
        if len(normals) > correction.MAX_CORNERS:
            # A ray per corner per update would stall the viewport: this glass stays flat.
            stats.skipped.append(mv.obj_name)
            continue
        tracker = RUNTIME.rays.setdefault(mv.obj_name, correction.ReflectionRays())
        out[mv.obj_name] = tracker.update(eye, mv.glass.loop_positions, normals, ray_scene, far, stats)
    return out, stats


def _points_per_group(member_views, loop_groups, reflected, group_count):
    """The reflected points each group's camera should show, or None where no glass is corrected.

    loop_groups: the group of each member's corners (_loop_groups), member by member.
    """
    collected = [[] for _ in range(group_count)]
    for mv, loop_group in zip(member_views, loop_groups):
        if mv.obj_name not in reflected:
            continue
        points, valid = reflected[mv.obj_name]
        valid = valid & (loop_group >= 0)
        for group in np.unique(loop_group[valid]):
            collected[group].append(points[valid & (loop_group == group)])
    return [np.concatenate(p) if p else None for p in collected]


@dataclass
class GlassFrame:
    """One update's results for one glass set: everything apply_frame writes."""

    image_name: str
    members: list  # object names
    pixels: np.ndarray  # (H, W, 4) float32 atlas
    loop_uv: dict  # obj name -> (loops, 2) float32
    cameras: list  # (group, VirtualCamera, drawn Tile)
    timings: object  # atlas_renderer.RenderTimings
    facet_count: int
    group_count: int
    culled: dict
    correction: object = None  # core.correction.CorrectionStats or None
    member_facets: list = None  # facets of each member, as members
    exact_taus: dict = None  # EXACT: group -> mean depth, for sets with Exact curvature


def _item_state(item):
    """What an object contributes to a reflection, as bytes for comparison."""
    looks = tuple((tuple(look.base_color), tuple(look.emission), look.image.name if look.image else "", look.unlit)
                  for look in item.looks)
    return (item.owner, np.asarray(item.matrix, dtype=np.float64).tobytes(), item.fingerprint, looks, item.alpha)


def correction_scene(members, depsgraph, skip, see_through, cache_name):
    """The RayScene for the curvature correction, or None when no member uses it."""
    if not any(m.curved_glass.correction == "VERTEX" for m in members):
        return None
    if RUNTIME.triangles is None:
        RUNTIME.triangles = ray_targets.TriangleCache()
    targets = ray_targets.collect_ray_targets(depsgraph, RUNTIME.triangles, skip, see_through)
    # One cache per glass set: it remembers what moved since that set's last update.
    return correction.RayScene(targets, RUNTIME.bvh.setdefault(cache_name, {}))


def render_glass(obj, scene, depsgraph, dirty=None, culling=None, lod=None, scene_glass=None):
    """Draw the reflections of obj's glass set on the GPU; writes nothing to Blender data.

    With dirty tracking, a group is drawn only when its camera moved or an
    object whose bounds meet its reflection frustum changed; the others keep
    their last pixels. Culled groups keep theirs too. scene_glass:
    glass_objects(scene), where the caller has it already.
    """
    engine = renderers.engine_needed()
    if engine:
        renderers.check_engine_allowed()
    dirty = scene.curved_glass.use_dirty if dirty is None else dirty
    glass = glass_objects(scene) if scene_glass is None else scene_glass  # scanned once: a façade has thousands
    members = set_members(obj, scene, glass)
    image = members[0].curved_glass.image
    image_name = image.name if image is not None else members[0].name
    member_names = {m.name for m in members}
    skip = member_names | facet_camera_names(scene)
    others = {g.name: _glass_opacity(g) for g in glass if g.name not in member_names}
    planned = facet_views(obj, scene, depsgraph, culling, lod,
                          correction_scene(members, depsgraph, skip, others, image_name), members)
    if engine:  # no GPU: the slow path, each camera rendered with the render engine
        return renderers.render_without_gpu(planned, members, image_name, scene, depsgraph)
    cache, pool = RUNTIME.caches()
    shader = shaders.surface_shader()
    items = scene_batches.collect_draw_items(depsgraph, cache, shader, skip, others)
    lighting = scene_batches.scene_lighting(scene, depsgraph)
    background = scene_batches.world_color(scene)
    global_key = (tuple(map(tuple, lighting.positions)), tuple(map(tuple, lighting.colors)),
                  tuple(lighting.ambient), tuple(background),
                  camera_data_image.uses_exact(members))  # EXACT: a tile kept from before Exact has no depth
    previous = RUNTIME.previous.get(image_name)
    if previous is not None and previous[0].shape[:2] != (planned.height, planned.width):
        previous = None
    boxes = np.array([item.bounds for item in items]) if items else np.zeros((0, 8, 3))
    states = [_item_state(item) for item in items] if dirty else []
    keys, draw = {}, []
    for group, view in enumerate(planned.views):
        if view is None or not planned.visible[group]:
            continue
        if not dirty:
            draw.append(group)
            continue
        seen = planning.boxes_in_frustum(planning.frustum_planes(view.camera), boxes)
        cam = view.camera
        keys[group] = (global_key, cam.matrix_world.tobytes(), (cam.left, cam.right, cam.bottom, cam.top, cam.near),
                       (view.tile.width, view.tile.height), tuple(s for s, inside in zip(states, seen) if inside))
        if not dirty or previous is None or previous[1].get(group) != keys[group]:
            draw.append(group)
    with_depth = camera_data_image.uses_exact(members)  # EXACT
    pixels, timings = renderers.draw_atlas(members, scene, planned.width, planned.height,
                                           [planned.views[g] for g in draw], items, lighting, background, pool,
                                           with_depth=with_depth)
    if with_depth:  # EXACT: the depth goes into the atlas alpha
        camera_data_image.depth_into_alpha(pixels, timings, [planned.views[g] for g in draw])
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
            t = planned.tiles[group]
            pixels[t.y:t.y + t.height, t.x:t.x + t.width] = previous[0][t.y:t.y + t.height, t.x:t.x + t.width]
    for group in draw:
        # Drawn without tracking: forget the key, so tracking redraws it next time.
        if group in keys:
            known[group] = keys[group]
        else:
            known.pop(group, None)
    RUNTIME.previous[image_name] = (pixels.copy(), known)
    placed = [(g, v.camera, v.tile) for g, v in enumerate(planned.views) if v is not None]
    taus = camera_data_image.pane_taus(pixels, placed) if with_depth else None  # EXACT
    return GlassFrame(image_name, [m.name for m in members], pixels, planned.loop_uv, placed, timings,
                      planned.facet_count, len(planned.views), planned.culled, planned.correction,
                      [len(mv.facets) for mv in planned.members], taus)


def apply_frame(obj, scene, frame):
    """Write a GlassFrame into Blender: atlas pixels, UVs and group cameras (CPU only)."""
    objects = bpy.data.objects
    # Looking a name up in bpy.data walks the list: a set of many glass builds a table once.
    find = objects.get if len(frame.members) < 16 else {o.name: o for o in objects}.get
    found = [(name, obj) for name, obj in zip(frame.members, map(find, frame.members)) if obj is not None]
    members = [member for _name, member in found]
    height, width = frame.pixels.shape[:2]
    image = _ensure_image(members, width, height)
    mat = members[0].curved_glass.material
    if mat is not None:
        material.set_image(mat, image)
        material.apply_settings(mat, members[0].curved_glass)
    group_cameras = {}
    missing = {group for group, _camera, _tile in frame.cameras}
    for member in members:
        # A wall of panels sharing one camera finds it in its first member.
        if not missing:
            break
        for item in member.curved_glass.facet_data:
            group = item.group
            if group in missing and item.camera is not None and item.camera.name in objects:
                group_cameras[group] = item.camera
                missing.discard(group)
    collection = None
    for group, virtual_camera, tile in frame.cameras:
        cam = group_cameras.get(group)
        if cam is None:
            collection = collection or cameras.ensure_collection(members[0], scene)
            cam = cameras.facet_camera_object(members[0], group, collection)
            for member in members:
                for item in member.curved_glass.facet_data:
                    if item.group == group:
                        item.camera = cam
        cameras.place_camera(cam, virtual_camera, tile.width, tile.height)
    for name, member in found:
        uv = frame.loop_uv.get(name)
        if uv is None:
            continue
        uv_bytes = uv.tobytes()
        if RUNTIME.last_uv.get(name) != uv_bytes:
            mesh_io.write_uvs(member.data, uv)
            RUNTIME.last_uv[name] = uv_bytes
    if mat is not None:  # EXACT: the data image, and the material's search switched on or off
        camera_data_image.apply(members, mat, image, frame)
    start = time.perf_counter()
    image.pixels.foreach_set(frame.pixels.ravel())
    image.update()
    timings = frame.timings
    timings.upload_ms = (time.perf_counter() - start) * 1000.0
    culled = ", ".join(f"{n} {reason}" for reason, n in sorted(frame.culled.items()))
    status = (f"{timings.rendered}/{frame.group_count} cameras redrawn in {timings.total_ms:.1f} ms"
              + (f" (culled: {culled})" if culled else ""))
    member_facets = dict(zip(frame.members, frame.member_facets)) if frame.member_facets else {}
    for name, member in found:
        stats = RUNTIME.stats_for(name)
        facet_count = member_facets.get(name)
        stats.facets = len(member.curved_glass.facet_data) if facet_count is None else facet_count
        stats.groups = frame.group_count
        stats.rendered = timings.rendered
        stats.draw_ms, stats.readback_ms, stats.upload_ms = timings.draw_ms, timings.readback_ms, timings.upload_ms
        stats.texture_bytes = width * height * 16
        stats.status = status
        stats.error = ""
        stats.correction_stats = frame.correction
    return RUNTIME.stats_for(obj.name)


def update_glass(obj, scene, depsgraph, **options):
    """Re-render the reflections of obj's glass set; returns obj's GlassStats."""
    return apply_frame(obj, scene, render_glass(obj, scene, depsgraph, **options))


def _far_distance(scene):
    cam = scene.camera
    clip = cam.data.clip_end if cam is not None and cam.type == "CAMERA" else 1000.0
    return max(clip * 2.0, 100.0)


def glass_sets(scene, glass=None):
    """The scene's glass grouped by shared atlas: one list per set. glass: glass_objects(scene), if known."""
    sets, seen = [], set()
    glass = glass_objects(scene) if glass is None else glass
    for obj in glass:
        if obj.name in seen or not obj.curved_glass.enabled:
            continue
        members = set_members(obj, scene, glass)
        seen.update(m.name for m in members)
        sets.append(members)
    return sets


def iter_update_all(scene, depsgraph, scene_glass=None, **options):
    """Update each enabled glass set; yields (done, total, {name: error or None}) after each.

    During a batch animation render the frames were drawn ahead of time (see
    prerender_frames): they are only uploaded here, which needs no GPU. Sets
    in the Viewport draw mode are redrawn in full: what the viewport shows
    (its shading options) is not part of the change tracking. scene_glass:
    glass_objects(scene), where the caller has it already.
    """
    frame = scene.frame_current
    # Scanned once for all sets: a façade has thousands of objects.
    glass = glass_objects(scene) if scene_glass is None else scene_glass
    sets = glass_sets(scene, glass)
    # Planning kept for sets that no longer exist (their first glass deleted or renamed) goes.
    firsts = {members[0].name for members in sets}
    for name in [name for name in RUNTIME.set_geometry if name not in firsts]:
        del RUNTIME.set_geometry[name]
    for done, members in enumerate(sets, start=1):
        obj = members[0]
        set_options = dict(options, dirty=False) if obj.curved_glass.draw_mode == "VIEWPORT" else options
        try:
            image = obj.curved_glass.image
            ahead = RUNTIME.prerendered.get((image.name if image else obj.name, frame))
            if ahead is not None:
                apply_frame(obj, scene, ahead)
            else:
                update_glass(obj, scene, depsgraph, scene_glass=glass, **set_options)
            results = {m.name: None for m in members}
        except GlassError as error:
            for m in members:
                RUNTIME.stats_for(m.name).error = str(error)
            results = {m.name: str(error) for m in members}
        yield done, len(sets), results


def update_all(scene, depsgraph, scene_glass=None, **options):
    """Update every enabled glass set of the scene; returns {name: error or None}."""
    results = {}
    for _done, _total, finished in iter_update_all(scene, depsgraph, scene_glass, **options):
        results.update(finished)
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
            for members in glass_sets(scene):
                result = render_glass(members[0], scene, depsgraph)
                used += result.pixels.nbytes + sum(uv.nbytes for uv in result.loop_uv.values())
                RUNTIME.prerendered[(result.image_name, frame)] = result
            done += 1
            if used > budget_bytes:
                print(f"curved_glass: reflections drawn ahead for {done} frames only (memory); "
                      "render longer animations with `--command curved_glass render` or bake them")
                break
    finally:
        scene.frame_set(original)
    return done
