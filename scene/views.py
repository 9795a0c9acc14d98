"""Planning a glass set's views: read its members, then plan a camera per group for the eye.

Gather, compute, write: set_geometry reads what planning needs from the
members into plain arrays (reused while nothing changed); facet_views then
calls core.set_planning for the cameras and texture coordinates. Nothing is
written to Blender here (scene/upload.py does that).
"""

import time
from dataclasses import dataclass

import numpy as np

from ..core import atlas, correction, exact, facets, pane_fit, planning, set_planning
from . import changes, exact_image, glass_checks, mesh_io
from .changes import JOURNAL
from .errors import GlassError
from .eye import current_eye
from .glass_sets import read_settings, set_members
from .runtime import EXACT_FRUSTA, RUNTIME


@dataclass
class MemberView:
    obj_name: str
    glass: mesh_io.GlassMesh
    facets: list
    facet_index: np.ndarray
    groups: np.ndarray  # group per facet
    tiles: list = None  # (x, y, w, h) per facet, as its facet data says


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
    member_loop_groups: list  # loop_groups split member by member
    # Exact's corner coordinates depend on the glass and the tiles drawn alone, not the eye: the last
    # ones, with the tiles they were made for.
    rectangle_uv: tuple = None
    # Exact's ray sample points per member (core.pane_fit.sample_points), made on first use: they depend on
    # the glass alone.
    fit_samples: list = None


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
    member_loop_groups: list = None  # the group of every corner, member by member (-1: no facet)
    interpolation: str = "Linear"  # how the material samples the image (core.set_planning.image_interpolation)
    eye: object = None  # the core.eye.Eye planned for: the caller's, its cameras seeing all the set reflects

    @property
    def facet_count(self):
        return sum(len(m.facets) for m in self.members)

    @property
    def drawn_tiles(self):
        return drawn_tiles(self.views)


def drawn_tiles(views):
    """(x, y, width, height) of the raster each TileView draws (None where a group has none): what Exact's
    coordinates and surface image are kept for."""
    return tuple(None if v is None else (v.tile.x, v.tile.y, v.tile.width, v.tile.height) for v in views)


def facet_data(items):
    """(group per facet, tile per facet (x, y, w, h), their bytes) of a member's facet data."""
    # foreach_get: item by item, property access costs more than the rest for walls of many panels.
    groups = np.empty(len(items), dtype=np.int32)
    items.foreach_get("group", groups)
    tiles = np.empty(len(items) * 4, dtype=np.int32)
    items.foreach_get("tile", tiles)
    return groups.astype(np.int64), tiles.reshape(-1, 4), groups.tobytes() + tiles.tobytes()


def _read_member(member, depsgraph, corrected, trust=None):
    """What planning reads from one member each update: (mesh_io.MeshInputs, facet index, key).

    key says whether anything planning uses changed since the last read; it is
    None where that cannot be known (very large glass: mesh_io.CACHED_LOOPS).
    trust: changes.trusted(depsgraph), kept with the read for _read_members.
    """
    stamp = JOURNAL.stamp()  # taken first: a change reported from now on is newer than this read
    settings = member.curved_glass
    facet_raw, facet_index, facet_count = mesh_io.read_facet_index(member.data)
    glass_checks.check_glass_of_its_own(member)
    if facet_index is None or facet_count != len(settings.facet_data):
        raise GlassError(f"'{member.name}' was edited since it was facetized: facetize it again")
    inputs = mesh_io.read_inputs(member, depsgraph, with_normals=corrected)
    if inputs.key is None:
        return inputs, facet_index, None
    # Only facetize writes the facet data, and it renews plan_id when it does;
    # glass from files made before plan_id has its facet data read instead.
    plan_id = settings.plan_id
    key = (inputs.name, inputs.key, facet_raw, plan_id or facet_data(settings.facet_data)[2])
    if plan_id:  # glass without one is read every update: nothing reports edits of its facet data
        RUNTIME.reads[member.name] = (stamp, trust, member.session_uid, member.data.session_uid, facet_index, key)
    return inputs, facet_index, key


def _read_members(members, depsgraph, corrected, trust):
    """_read_member of each member, where the journal (scene/changes.py) allows reusing the last read.

    A member's last read is reused while the journal names neither it nor its
    mesh changed since (then its MeshInputs are None: nothing was read).
    """
    if trust is None:
        return [_read_member(member, depsgraph, corrected) for member in members]
    last_reads, changed, valid_from = RUNTIME.reads, JOURNAL.changed, JOURNAL.valid_from
    out = []
    for member in members:
        # Inlined, cheapest checks first: this is all an update reads of a wall's unchanged panels.
        last = last_reads.get(member.name)
        if last is not None:
            stamp, pointer, object_uid, mesh_uid = last[:4]
            # Its facet data and plan id are not read: writing them forgets the read (scene/properties.py).
            if (pointer == trust and stamp >= valid_from and changed.get(object_uid, 0) < stamp
                    and changed.get(mesh_uid, 0) < stamp and object_uid == member.session_uid
                    and mesh_uid == member.data.session_uid and member.visible_get()):
                out.append((None, last[4], last[5]))
                continue
        out.append(_read_member(member, depsgraph, corrected, trust))
    return out


def _member_view(member, depsgraph, corrected, inputs, facet_index, caches, trust):
    """The MemberView of a member read anew (inputs None: read it now)."""
    if inputs is None:
        inputs, facet_index, _key = _read_member(member, depsgraph, corrected, trust)
    glass = mesh_io.GlassMesh(member, depsgraph, with_normals=corrected, inputs=inputs)
    # Refitting costs more than the rest of the planning: reuse the fit
    # while the glass's world-space geometry is unchanged.
    fit_key = (hash(glass.surface.positions.tobytes()), hash(facet_index.tobytes()))
    fit = caches.fits.get(member.name)
    if fit is not None and fit[0] == fit_key:
        fitted = fit[1]
    else:
        fitted = facets.fit_facets(glass.surface, facet_index)
        caches.fits[member.name] = (fit_key, fitted)
    groups, tile_values, _raw = facet_data(member.curved_glass.facet_data)
    return MemberView(member.name, glass, fitted, facet_index, groups, tile_values.tolist())


def set_geometry(members, depsgraph, corrected, caches):
    """The SetGeometry of members.

    corrected: whether the set's members are read with their corner normals
    (Follow Curve, Exact). caches: the session's (scene.runtime.RUNTIME):
    its fits and set_geometry hold what earlier updates planned.
    """
    trust = changes.trusted(depsgraph)
    reads = _read_members(members, depsgraph, corrected, trust)
    signature = tuple(read[2] for read in reads)
    cache_key = members[0].name
    cached = caches.set_geometry.get(cache_key)
    if None not in signature and cached is not None and cached[0] == signature:
        return cached[1]
    # Members that did not change keep their view of the last planning: a panel moved
    # in a wall of a thousand reads and fits that one panel only.
    kept = {key: mv for key, mv in zip(cached[0], cached[1].members) if key is not None} if cached else {}
    member_views, tiles, group_count = [], {}, 0
    for member, (inputs, facet_index, key) in zip(members, reads):
        mv = kept.get(key) if key is not None else None
        if mv is None:
            mv = _member_view(member, depsgraph, corrected, inputs, facet_index, caches, trust)
        for group, tile in zip(mv.groups.tolist(), mv.tiles):
            if group not in tiles:
                tiles[group] = atlas.Tile(*tile)
        group_count = max(group_count, int(mv.groups.max()) + 1)
        member_views.append(mv)
    grouped = [[] for _ in range(group_count)]
    for mv in member_views:
        for facet, group in zip(mv.facets, mv.groups):
            grouped[group].append(facet)
    # Groups left empty (their glass was cleared from the set) are skipped.
    group_facets = [planning.group_facet(m) if m else None for m in grouped]
    member_loop_groups = [set_planning.corner_groups(mv.facet_index, mv.glass.loop_face, mv.groups)
                          for mv in member_views]
    counts = [len(g) for g in member_loop_groups]
    loop_groups = np.concatenate(member_loop_groups) if member_loop_groups else np.zeros(0, dtype=np.int64)
    positions = (np.concatenate([mv.glass.loop_positions for mv in member_views]) if member_views
                 else np.zeros((0, 3)))
    order, spans = set_planning.group_spans(loop_groups)
    geometry = SetGeometry(member_views, grouped, group_facets, tiles, group_count, loop_groups, positions,
                           order, spans, counts, member_loop_groups)
    if None not in signature:
        caches.set_geometry[cache_key] = (signature, geometry)
    else:
        caches.set_geometry.pop(cache_key, None)
    return geometry


def _frustum_hits(member_views, eye, ray_scene, caches, samples):
    """Where the rays from Exact's sample points (_fit_samples) meet the scene, member by member.

    Kept per glass apart from Follow Curve's corner rays (runtime.EXACT_FRUSTA). Returns
    [(points, valid) or None per member].
    """
    stats, out = correction.CorrectionStats(), []
    for mv, (points, normals, _groups) in zip(member_views, samples):
        if not len(points):
            out.append(None)
            continue
        tracker = caches.rays.setdefault(mv.obj_name + EXACT_FRUSTA, correction.ReflectionRays())
        out.append(tracker.update(eye.location, points, normals, ray_scene, eye.far, stats))
    return out


def _reflected_points(member_views, eye, ray_scene, caches):
    """Where each corner's smooth reflection meets the scene (Follow Curve), member by member.

    Returns ([(points (L, 3), valid (L,)) or None per member], CorrectionStats).
    """
    stats = correction.CorrectionStats()
    out = []
    for mv in member_views:
        normals = mv.glass.loop_normals
        if normals is None or not len(normals):
            out.append(None)
            continue
        if len(normals) > correction.MAX_CORNERS:
            # A ray per corner per update would stall the viewport: this glass stays flat.
            stats.skipped.append(mv.obj_name)
            out.append(None)
            continue
        tracker = caches.rays.setdefault(mv.obj_name, correction.ReflectionRays())
        out.append(tracker.update(eye.location, mv.glass.loop_positions, normals, ray_scene, eye.far, stats))
    return out, stats


def _all_corners(reflected, counts):
    """The members' reflected points joined into one (points, valid) for every corner of the set."""
    points = [r[0] if r is not None else np.zeros((n, 3)) for r, n in zip(reflected, counts)]
    valid = [r[1] if r is not None else np.zeros(n, dtype=bool) for r, n in zip(reflected, counts)]
    return np.concatenate(points), np.concatenate(valid)


def _fit_samples(geometry):
    """Each member's (points, normals, groups) that Exact's frusta are fitted to, kept with the geometry."""
    if geometry.fit_samples is None:
        empty = (np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, dtype=np.int64))
        geometry.fit_samples = [
            pane_fit.sample_points(mv.glass.loop_positions, mv.glass.loop_normals, mv.glass.loop_tris, groups,
                                   geometry.group_facets) if mv.glass.loop_normals is not None else empty
            for mv, groups in zip(geometry.members, geometry.member_loop_groups)]
    return geometry.fit_samples


def facet_views(members, eye, settings, depsgraph, caches, ray_scene=None, bounds=None):
    """Plan the cameras of a glass set for the eye (core.eye.Eye) under its SetSettings.

    ray_scene: the scene the curvature correction casts into, when the set follows the curve, and Exact's
    frusta are fitted in (None: Exact's frusta hold where the rays leave the scene). bounds: the (min, max)
    of what the set reflects (exact_image.drawn_bounds), where the caller has them; read here if None.
    The plan's eye is eye with its cameras seeing all of that from every pane (core.eye.Eye.reaching).
    """
    width, height = members[0].curved_glass.atlas_size
    corrected = settings.corrected and ray_scene is not None
    geometry = set_geometry(members, depsgraph, corrected or settings.exact, caches)
    low, high = bounds if bounds is not None else exact_image.scene_bounds(depsgraph, {m.name for m in members})
    eye = eye.reaching(low, high, [(f.centre, f.normal) for f in geometry.group_facets if f is not None])
    member_views, group_count = geometry.members, geometry.group_count
    start = time.perf_counter()
    reflected, fix_stats = (_reflected_points(member_views, eye, ray_scene, caches) if corrected
                            else ([None] * len(member_views), correction.CorrectionStats()))
    fix_stats.extra["ms"] = (time.perf_counter() - start) * 1000.0  # the ray casts: the correction's cost
    any_reflected = any(r is not None for r in reflected)
    # What the frusta widen to hold: the corners' ray hits (Follow Curve), the hits of rays from Exact's sample
    # points, or (Exact with no rays cast) where each corner's reflected ray leaves the scene.
    widen_to, widen_groups, hits = reflected, geometry.member_loop_groups, True
    samples = _fit_samples(geometry) if settings.exact and ray_scene is not None else None
    if samples is not None and sum(len(p) for p, _n, _g in samples) <= correction.MAX_CORNERS:
        # Exact fits each pane's frustum to where rays from its glass meet the scene (core.pane_fit);
        # glass too large for a ray per sample each update falls back to where its rays leave the scene.
        widen_to = _frustum_hits(member_views, eye, ray_scene, caches, samples)
        widen_groups = [groups for _points, _normals, groups in samples]
    elif settings.exact:
        widen_to = [exact.cached_far_points(eye.location, mv.glass.loop_positions, mv.glass.loop_normals, eye.far,
                                            low, high) if mv.glass.loop_normals is not None else None
                    for mv in member_views]
        hits = False
    group_points = (set_planning.points_per_group(widen_groups, widen_to, group_count)
                    if any(w is not None for w in widen_to) else [None] * group_count)
    tile_list = [geometry.tiles.get(g, atlas.Tile(0, 0, 1, 1)) for g in range(group_count)]
    views, visible, culled = [], [], {}
    sights = (set_planning.group_sights(geometry.grouped, eye) if settings.culling or settings.lod
              else [None] * group_count)
    for group, facet in enumerate(geometry.group_facets):
        planned = set_planning.plan_group_view(facet, geometry.grouped[group], tile_list[group], eye, settings,
                                               group_points[group], sights[group], hits)
        if planned.culled_reason and planned.view is not None:
            culled[planned.culled_reason] = culled.get(planned.culled_reason, 0) + 1
        fix_stats.widened += int(planned.widened)
        views.append(planned.view)
        visible.append(planned.visible)
    layout = atlas.AtlasLayout(width, height, [v.tile if v is not None else t for v, t in zip(views, tile_list)])
    loop_uv = {}
    if geometry.loop_counts:
        all_reflected = _all_corners(reflected, geometry.loop_counts) if any_reflected else None
        if settings.exact:
            drawn = drawn_tiles(views)
            if geometry.rectangle_uv is None or geometry.rectangle_uv[0] != (drawn, width, height):
                uv = set_planning.rectangle_loop_coordinates(geometry.loop_positions, geometry.loop_order,
                                                             geometry.group_spans, geometry.group_facets, views,
                                                             layout)
                uv.setflags(write=False)  # shared by every update that reuses it
                geometry.rectangle_uv = ((drawn, width, height), uv)
            uv = geometry.rectangle_uv[1]
        else:
            uv, kept_flat = set_planning.loop_coordinates(geometry.loop_positions, geometry.loop_order,
                                                          geometry.group_spans, views, layout, all_reflected)
            fix_stats.outside += kept_flat
        bounds = np.cumsum([0] + geometry.loop_counts).tolist()
        loop_uv = {mv.obj_name: uv[a:b] for mv, a, b in zip(member_views, bounds[:-1], bounds[1:])}
    return SetViews(member_views, geometry.group_facets, tile_list, views, visible, culled, width, height, loop_uv,
                    fix_stats if any_reflected or fix_stats.skipped else None, geometry.member_loop_groups,
                    set_planning.image_interpolation(
                        geometry.group_facets, [v.tile if v is not None else None for v in views], eye), eye)


def plan_views(obj, scene, depsgraph, eye=None, **overrides):
    """facet_views of obj's set, gathered here: its members, its settings (with overrides) and the eye.

    Without the curvature correction's ray casts (the bench's planning figures and the tests read it).
    """
    members = set_members(obj, scene)
    settings = read_settings(members, scene).with_overrides(**overrides)
    eye = current_eye(scene, depsgraph) if eye is None else eye
    return facet_views(members, eye, settings, depsgraph, RUNTIME)
