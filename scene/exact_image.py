"""The Exact curvature's image: what render/exact_pass.py draws, gathered from a planned set.

The pane images are drawn with their depth in alpha. The glass's own
triangles, at their texture coordinates, with their world positions and
smooth normals (the members' corners, as the planning read them), make the
surface image, kept while the glass and its tiles stay as they are (its
normals padded into the gutters beside the glass); one flat quad per tile
then runs the search. Each group's row of pane data (core.exact's layout)
is the search's per-pane input, kept while the pane's camera stands still.
"""

import time
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..core import atlas, cast_rays, exact, padding
from ..core.correction import reflect_rays
from ..core.ray_scene import RayHits
from ..render import exact_pass, hit_colours


def _bounds(corners):
    """(min, max) of the finite points among the (N, 3) arrays, or (None, None)."""
    if not corners:
        return None, None
    every = np.concatenate(corners)
    every = every[np.isfinite(every).all(axis=1)]
    return (every.min(axis=0), every.max(axis=0)) if len(every) else (None, None)


def drawn_bounds(items):
    """World bounds (min, max) of the drawn items (render.scene_batches.DrawItem), or (None, None)."""
    return _bounds([item.bounds for item in items])


def scene_bounds(depsgraph, skip):
    """World bounds (min, max) of everything a pane can reflect (skip: names left out), or (None, None)."""
    corners = []
    for inst in depsgraph.object_instances:
        obj = inst.object
        if obj.type not in {"MESH", "CURVE", "SURFACE", "META", "FONT", "CURVES", "POINTCLOUD", "VOLUME"}:
            continue
        original = obj.original if obj.original else obj
        if original.name in skip:
            continue
        box = np.array([tuple(c) for c in obj.bound_box], dtype=np.float64)
        matrix = np.array(inst.matrix_world, dtype=np.float64)
        corners.append(box @ matrix[:3, :3].T + matrix[:3, 3])
    return _bounds(corners)


def depth_into_alpha(pixels, timings, views):
    """Where the drawing kept no depth (the Viewport draw mode), the drawn views' alpha gets SKY_DEPTH.

    Every ray then reads its vanishing point: a reflection of the surroundings at infinity.
    """
    if timings.extra.pop("depth_in_alpha", False):
        return pixels
    for view in views:
        t = view.tile
        pixels[t.y:t.y + t.height, t.x:t.x + t.width, 3] = exact.SKY_DEPTH
    return pixels


def pane_taus(pixels, views, groups):
    """tau of each of the groups: the mean distance from its pane to what its tile (of views) shows."""
    return {g: exact.mean_distance(pixels[views[g].tile.y:views[g].tile.y + views[g].tile.height,
                                          views[g].tile.x:views[g].tile.x + views[g].tile.width, 3],
                                   views[g].camera.near)
            for g in groups}


def pane_rows(panes, taus, known=None):
    """(groups, DATA_WIDTH, 4) float32: the camera, tile and mean depth of each group in taus, zeros elsewhere.

    panes: the pane images' scene.draw.PaneViews.
    known: {group: (camera key, row)} of earlier updates, brought up to date here: a pane whose camera
    and tile stand still keeps its row, with only its tau new (the falling apple moves no camera).
    """
    known = {} if known is None else known
    rows = [None] * len(panes.views)
    for group, tau in taus.items():
        view = panes.views[group]
        cam = view.camera
        key = (cam.matrix_world.tobytes(), cam.left, cam.right, cam.bottom, cam.top, cam.near, view.tile,
               panes.width, panes.height)
        entry = known.get(group)
        if entry is None or entry[0] != key:
            entry = (key, exact.pane_row(cam, view.tile, panes.width, panes.height, tau))
            known[group] = entry
        row = entry[1].copy()
        row[3, 3] = tau
        rows[group] = row
    return exact.data_pixels(rows)


def glass_triangles(planned):
    """(uv, pos, nor, indices) of every member's triangles whose corners all belong to a drawn pane."""
    parts, offset = [], 0
    groups_of = planned.member_loop_groups or []
    drawn = np.array([v is not None for v in planned.views] + [False], dtype=bool)
    for mv, loop_groups in zip(planned.members, groups_of):
        uv = planned.loop_uv.get(mv.obj_name)
        glass = mv.glass
        if uv is None or glass.loop_normals is None or not len(glass.loop_tris):
            continue
        tris = glass.loop_tris.reshape(-1, 3).astype(np.int64)
        tri_groups = loop_groups[tris]
        keep = (tri_groups >= 0).all(axis=1) & drawn[tri_groups].all(axis=1)
        parts.append((uv, glass.loop_positions, glass.loop_normals, tris[keep] + offset))
        offset += len(uv)
    if not parts:
        return (np.zeros((0, 2), np.float32), np.zeros((0, 3), np.float32), np.zeros((0, 3), np.float32),
                np.zeros((0, 3), np.int32))
    return tuple(np.concatenate([p[k] for p in parts]).astype(np.float32 if k < 3 else np.int32) for k in range(4))


class TileQuads(NamedTuple):
    """Every drawn group's tile whole, its corners' points on its pane's plane (where no glass lies)."""

    uv: np.ndarray  # (Q, 4, 2) atlas coordinates
    pos: np.ndarray  # (Q, 4, 3)
    nor: np.ndarray  # (Q, 3) the pane's normal
    group: np.ndarray  # (Q,)

    def of(self, groups):
        """(uv, pos, nor, group, indices) of the groups' quads, as render.exact_pass.search_image draws them."""
        pick = np.isin(self.group, np.fromiter(groups, dtype=np.int64, count=len(groups)))
        count = int(pick.sum())
        indices = ((np.arange(count) * 4)[:, None] + np.array((0, 1, 2, 0, 2, 3))).reshape(-1, 3)
        return (self.uv[pick].reshape(-1, 2), self.pos[pick].reshape(-1, 3),
                np.repeat(self.nor[pick], 4, axis=0), np.repeat(self.group[pick], 4).astype(np.float32),
                indices.astype(np.int32))


def padded_surface(planned, panes, pool):
    """The glass's Surface at the panes' scale, its normals padded into each tile beside the glass (core.padding)."""
    surface = exact_pass.surface_image(panes.width, panes.height, glass_triangles(planned), pool)
    pad = padding.padding_map(surface.points[..., 3] > 0.5, [v.tile for v in panes.views if v is not None])
    return exact_pass.with_normals(surface, padding.padded(surface.normals, pad))


def tile_quads(planned):
    """The TileQuads of the set's drawn groups: they depend on its glass and tiles only."""
    uv, pos, nor, group = [], [], [], []
    corners = np.array(((0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)))
    for g, (view, facet) in enumerate(zip(planned.views, planned.group_facets)):
        if view is None or facet is None:
            continue
        t = view.tile
        pos.append(exact.rectangle_points(facet, t, corners, atlas.GUTTER))
        uv.append(np.column_stack(((t.x + corners[:, 0] * t.width) / planned.width,
                                   (t.y + corners[:, 1] * t.height) / planned.height)))
        nor.append(np.asarray(facet.normal, dtype=np.float64))
        group.append(g)
    return TileQuads(np.array(uv, dtype=np.float32).reshape(-1, 4, 2),
                     np.array(pos, dtype=np.float32).reshape(-1, 4, 3),
                     np.array(nor, dtype=np.float32).reshape(-1, 3), np.array(group, dtype=np.int64))


@dataclass
class CastScene:
    """What Exact's cast rays read: the scene's triangles and how the panes draw it."""

    ray_scene: object  # core.ray_scene.RayScene whose targets keep their surfaces (the frusta's rays' too)
    items: list  # render.scene_batches.DrawItem of everything drawn
    lighting: object  # render.scene_batches.Lighting
    scene_key: object  # differs whenever anything drawn, or its lighting, changed
    shade_key: object  # differs whenever a look or the lighting changed
    cycles_filtering: bool = False  # textures filtered as a Cycles render filters them (SetSettings)


def _items_by_target(items):
    """{(object name, occurrence): DrawItem}, as core.ray_scene.RayTarget keys name the instances."""
    out, counts = {}, {}
    for item in items:
        occurrence = counts.get(item.owner, 0)
        counts[item.owner] = occurrence + 1
        out[(item.owner, occurrence)] = item
    return out


def _hit_looks(scene, hits, items, wanted):
    """(world normals, texture coordinates, look index (-1: none), looks) of the wanted hits, from their triangles.

    looks: the render.scene_batches.SurfaceLooks the indices name.
    """
    count = len(hits.points)
    normals, uv, which, looks = np.zeros((count, 3)), np.zeros((count, 2)), np.full(count, -1), []
    by_key = _items_by_target(items)
    for t in np.unique(hits.target[wanted]):
        target, mine = scene.targets[t], wanted & (hits.target == t)
        item = by_key.get(target.key)
        attributes = (cast_rays.hit_attributes(target.surface, target.triangles, target.matrix, hits.triangle[mine],
                                               hits.points[mine]) if target.surface is not None else None)
        if attributes is None or item is None:
            continue
        normals[mine], uv[mine], slots = attributes
        which[mine] = len(looks) + np.minimum(slots, len(item.looks) - 1)
        looks.extend(item.looks)
    return normals, uv, which, looks


def _merged_hits(before, kept, fresh_hits, fresh, states):
    """RayHits of every texel: before's where kept (index >= 0), fresh_hits' in order where fresh.

    Kept hits' targets are renumbered as the targets are now (states: their target_states).
    """
    fields = ("points", "distance", "hit", "target", "triangle")
    merged = {}
    for name in fields:
        part = getattr(fresh_hits, name)
        out = np.empty((len(kept),) + part.shape[1:], dtype=part.dtype)
        out[fresh] = part
        if before is not None and (~fresh).any():
            old = getattr(before.hits, name)[kept[~fresh]]
            out[~fresh] = cast_rays.targets_now(before, states)[old] if name == "target" else old
        merged[name] = out
    return RayHits(**merged)


def cast_unseen(pixels, texels, surface, eye, background, cast, pool, timings, before, ray_key):
    """Write, at the texels (H, W) bool, the colour their reflected rays really meet; returns the TexelCasts.

    The rays are cast into the scene, their hits drawn as the panes draw
    surfaces. before: the TexelCasts of the last update (None: none); a
    texel's earlier cast and colour are kept while they hold (kept_casts,
    the shade key). A ray that meets nothing shows the world's colour; one
    whose hit cannot be shaded (no surface kept for it) keeps what the pixels
    hold. timings.extra gets "cast" (texels), "recast" (rays cast this
    update), "cast_missed" (rays that met nothing) and "cast_ms".
    """
    start = time.perf_counter()
    ys, xs = np.nonzero(texels)
    flat = ys * texels.shape[1] + xs
    if before is not None and before.ray_key == ray_key and np.array_equal(before.texels, flat):
        origins, directions = before.origins, before.directions  # the same eye, glass and texels
    else:
        origins = surface.points[ys, xs, :3].astype(np.float64)
        directions, _valid = reflect_rays(eye.location, origins, surface.normals[ys, xs, :3])
    ray_scene = cast.ray_scene
    states = cast_rays.target_states(ray_scene.targets)
    kept = cast_rays.kept_casts(before, flat, ray_key, states)
    fresh = kept < 0
    hits = _merged_hits(before, kept, ray_scene.cast(origins[fresh], directions[fresh], eye.far), fresh, states)
    colours = np.tile(np.asarray(background[:3], dtype=np.float32), (len(ys), 1))
    shade = fresh.copy() if before is not None and before.shade_key == cast.shade_key else np.ones(len(ys), bool)
    if (~shade).any():
        colours[~shade] = before.colours[kept[~shade]]
    normals, uv, which, looks = _hit_looks(ray_scene, hits, cast.items, shade & hits.hit)
    drawn = which >= 0
    colours[drawn] = hit_colours.hit_colours(hits.points[drawn], normals[drawn], uv[drawn], which[drawn], looks,
                                             cast.lighting, pool, cast.cycles_filtering)
    shown = ~shade | drawn | ~hits.hit
    pixels[ys[shown], xs[shown], :3] = colours[shown]
    timings.extra.update(cast=len(ys), recast=int(fresh.sum()), cast_missed=int((~hits.hit).sum()),
                         cast_ms=(time.perf_counter() - start) * 1000.0)
    return cast_rays.TexelCasts(flat, origins, directions, hits, colours, ray_key, cast.shade_key, states)


@dataclass
class ExactState:
    """What an Exact update keeps for the next: its image, what it was drawn for, and its unseen texels."""

    pixels: np.ndarray  # the glass's image at the panes' scale
    key: tuple  # (glass, layout): the surface image is kept while it holds
    surface: object  # render.exact_pass.Surface
    unseen: np.ndarray  # (H, W) bool: the texels whose rays were cast
    cast_key: object  # CastScene.scene_key the casts saw
    casts: object = None  # core.cast_rays.TexelCasts of the unseen texels
    quads: TileQuads = None  # of the glass and tiles of key
    rows: dict = None  # pane_rows' known rows


def exact_pixels(planned, panes, atlas_pixels, eye, background, pool, timings, redrawn, earlier=None, cast=None):
    """The set's image under Exact: the search's colour at every texel of the glass; returns (pixels, ExactState).

    panes: the scene.draw.PaneViews atlas_pixels holds (the pane images, at their scale). The glass's image
    is searched at that scale too, texel for pane texel, and is returned at it: the material reads it through
    the same texture coordinates, and a renderer's pixel, filtering the finer image, averages the rays over
    it (averaged down to planned's size first, R = 200 cm and 80 cm lost 2.5 dB at 16 and 64 facets).
    redrawn: the groups whose pane images were drawn this update. earlier:
    the ExactState the last update returned (None: none). The surface image
    (position and normal per texel) is drawn again only when the glass or
    its tiles changed. A group's searched texels depend only on its pane
    image, the eye (which moves every camera, so every group is redrawn) and
    the glass; while the glass is unchanged only the redrawn groups are
    searched again and the rest keep their texels. cast: the CastScene the
    rays the search flags unseen are cast into (None: nothing is cast).
    timings.extra["search_ms"] holds the pass's time, with the casts, which
    counts as drawing.
    """
    start = time.perf_counter()
    glass_key = tuple(mv.glass.key for mv in planned.members)
    key = (glass_key, (atlas_pixels.shape, planned.drawn_tiles))
    same_glass = earlier is not None and None not in glass_key and earlier.key == key
    surface = earlier.surface if same_glass else padded_surface(planned, panes, pool)
    quads = earlier.quads if same_glass else tile_quads(planned)
    known_rows = earlier.rows if same_glass else {}
    groups = set(redrawn) if same_glass else {g for g, v in enumerate(planned.views) if v is not None}
    searched_texels = np.zeros((panes.height, panes.width), dtype=bool)
    if same_glass and not groups:
        pixels, unseen = earlier.pixels, earlier.unseen
    else:
        rows = pane_rows(panes, pane_taus(atlas_pixels, panes.views, groups), known_rows)  # only the groups searched
        searched = exact_pass.search_image(atlas_pixels, rows, quads.of(groups), surface, eye.location,
                                           background, pool)
        pixels, unseen = (earlier.pixels.copy(), earlier.unseen.copy()) if same_glass else (searched, None)
        if unseen is None:
            unseen = np.zeros((panes.height, panes.width), dtype=bool)
        for g in groups:
            t = panes.views[g].tile
            window = (slice(t.y, t.y + t.height), slice(t.x, t.x + t.width))
            pixels[window] = searched[window]
            unseen[window] = searched[window][..., 3] < 0.5
            searched_texels[window] = True
        pixels[..., 3] = 1.0
    cast_key, casts = (earlier.cast_key, earlier.casts) if earlier is not None else (None, None)
    if cast is None and searched_texels.any():
        cast_key, casts = None, None  # searched again and not cast: the next update with casts casts them all
    if cast is not None and unseen.any() and (cast_key != cast.scene_key or searched_texels.any()):
        # A cast ray may meet what no pane's frustum holds: with anything changed, every unseen texel
        # is looked at again (its cast kept where nothing it could meet changed).
        pixels = pixels.copy() if earlier is not None and pixels is earlier.pixels else pixels
        casts = cast_unseen(pixels, unseen, surface, eye, background, cast, pool, timings, casts,
                            (np.asarray(eye.location, dtype=np.float64).tobytes(), float(eye.far),
                             key if None not in glass_key else object()))  # glass read afresh: nothing kept
    if cast is not None:
        cast_key = cast.scene_key
        # Nothing looked at this update: the counts of the casts kept.
        missed = int((~casts.hits.hit).sum()) if casts is not None else 0
        for name, value in (("cast", int(unseen.sum())), ("recast", 0), ("cast_missed", missed), ("cast_ms", 0.0)):
            timings.extra.setdefault(name, value)
    elapsed = (time.perf_counter() - start) * 1000.0
    timings.extra["search_ms"] = elapsed
    timings.draw_ms += elapsed
    state = ExactState(pixels, key, surface, unseen, cast_key, casts, quads, known_rows)
    return pixels, state
