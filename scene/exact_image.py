"""The Exact curvature's image: what render/exact_pass.py draws, gathered from a planned set.

The pane images are drawn with their depth in alpha. The glass's own
triangles, at their texture coordinates, with their world positions and
smooth normals (the members' corners, as the planning read them), make the
surface image, kept while the glass and its tiles stay as they are; one flat
quad per tile then runs the search. Each group's row of pane data
(core.exact's layout) is the search's per-pane input.
"""

import time

import numpy as np

from ..core import atlas, exact
from ..render import exact_pass


def scene_bounds(depsgraph, skip):
    """World bounds (min, max) of everything a pane can reflect (skip: names left out), or None."""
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
    if not corners:
        return None
    every = np.concatenate(corners)
    every = every[np.isfinite(every).all(axis=1)]
    return (every.min(axis=0), every.max(axis=0)) if len(every) else None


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


def pane_taus(pixels, planned, groups):
    """tau of each of the groups: the mean distance from its pane to what its tile shows."""
    views = planned.views
    return {g: exact.mean_distance(pixels[views[g].tile.y:views[g].tile.y + views[g].tile.height,
                                          views[g].tile.x:views[g].tile.x + views[g].tile.width, 3],
                                   views[g].camera.near)
            for g in groups}


def pane_rows(planned, taus):
    """(groups, DATA_WIDTH, 4) float32: the camera, tile and mean depth of each group in taus, zeros elsewhere."""
    rows = [None if group not in taus else exact.pane_row(view.camera, view.tile, planned.width, planned.height,
                                                        taus[group])
            for group, view in enumerate(planned.views)]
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


def tile_quads(planned, groups):
    """(uv, pos, nor, group, indices): the groups' tiles whole, their points on their panes' planes (the flat reflection)."""
    uv, pos, nor, group = [], [], [], []
    corners = np.array(((0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)))
    for g, (view, facet) in enumerate(zip(planned.views, planned.group_facets)):
        if view is None or facet is None or g not in groups:
            continue
        t = view.tile
        pos.append(exact.rectangle_points(facet, t, corners, atlas.GUTTER))
        uv.append(np.column_stack(((t.x + corners[:, 0] * t.width) / planned.width,
                                   (t.y + corners[:, 1] * t.height) / planned.height)))
        nor.append(np.repeat(np.asarray(facet.normal, dtype=np.float64)[None], 4, axis=0))
        group.append(np.full(4, g))
    if not uv:
        return _empty()
    base = (np.arange(len(uv)) * 4)[:, None]
    indices = (base + np.array((0, 1, 2, 0, 2, 3))).reshape(-1, 3)
    return (np.concatenate(uv).astype(np.float32), np.concatenate(pos).astype(np.float32),
            np.concatenate(nor).astype(np.float32), np.concatenate(group).astype(np.float32),
            indices.astype(np.int32))


def _empty():
    return (np.zeros((0, 2), np.float32), np.zeros((0, 3), np.float32), np.zeros((0, 3), np.float32),
            np.zeros(0, np.float32), np.zeros((0, 3), np.int32))


def exact_pixels(planned, atlas_pixels, eye, background, pool, timings, redrawn, earlier=None):
    """The set's image under Exact: the search's colour at every texel of the glass; returns (pixels, state).

    redrawn: the groups whose pane images were drawn this update. earlier:
    the state the last update returned (None: none). The surface image
    (position and normal per texel) is drawn again only when the glass or
    its tiles changed. A group's texels depend only on its pane image, the
    eye (which moves every camera, so every group is redrawn) and the
    glass; while the glass is unchanged only the redrawn groups are searched
    again and the rest keep their texels. timings.extra["search_ms"] holds
    the pass's time, which counts as drawing.
    """
    start = time.perf_counter()
    glass_key = tuple(mv.glass.key for mv in planned.members)
    layout = (atlas_pixels.shape, planned.drawn_tiles)
    same_glass = earlier is not None and None not in glass_key and earlier[1] == (glass_key, layout)
    surface = earlier[2] if same_glass else exact_pass.surface_image(planned.width, planned.height,
                                                                     glass_triangles(planned), pool)
    groups = set(redrawn) if same_glass else {g for g, v in enumerate(planned.views) if v is not None}
    if same_glass and not groups:
        pixels = earlier[0]
    else:
        rows = pane_rows(planned, pane_taus(atlas_pixels, planned, groups))  # only the groups searched
        searched = exact_pass.search_image(atlas_pixels, rows, tile_quads(planned, groups), surface, eye.location,
                                           background, pool)
        if same_glass:
            pixels = earlier[0].copy()
            for g in groups:
                t = planned.views[g].tile
                pixels[t.y:t.y + t.height, t.x:t.x + t.width] = searched[t.y:t.y + t.height, t.x:t.x + t.width]
        else:
            pixels = searched
    elapsed = (time.perf_counter() - start) * 1000.0
    timings.extra["search_ms"] = elapsed
    timings.draw_ms += elapsed
    return pixels, (pixels, (glass_key, layout), surface)
