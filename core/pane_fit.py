"""Exact's pane frusta: each pane's camera grown to where its glass's reflected rays land.

A pane's image serves Exact only through the search: its texels count where
the smooth glass's reflected rays meet the scene. So the frustum grows, about
the pane's centre, to the image of the hits of rays cast from sample points
of the pane's glass (sample_points), not towards where the rays leave the
scene's bounds: in an open scene (a street) those lie far beyond what the
rays meet, and a frustum grown to them spreads the tile thin.

Along an axis whose hits stay inside what the pane's own camera shows (its
tile's gutter included), the frustum keeps that camera's extent exactly:
the pane image's texels on that axis are then the glass image's
(core.exact.pane_window). A frustum moved off the pane's centre towards its
hits scored 2-4 dB higher or lower from case to case (the orthographic
panel at 8 and 16 facets, the street façade), so it stays centred.

Where no hits are cast (no GPU scene walk, or while the viewer's view moves),
the frustum holds where the corners' rays leave the scene (include_pane), as
before.
"""

from dataclasses import replace

import numpy as np

from .correction import plane_coordinates

# Sample points per pane along each axis: mesh edges longer than a pane's extent over this many are
# sampled along their length, so glass meshed as one row of quads is sampled inside too.
SAMPLES_PER_PANE = 8
# Finely meshed glass keeps one sample per cell of a grid this many cells along each axis of its pane: a ray
# per corner cost Exact's update more as the mesh grew denser (every corner cast and fitted each update).
CELLS_PER_PANE = 2 * SAMPLES_PER_PANE


def fitted_facet(facet, virtual_eye, points, margin, inner, full, include_pane=False):
    """The facet's rectangle grown about its centre to the points' image from the virtual eye; returns
    (facet, grown).

    inner, full: the half extents the pane's own (square-texel) camera shows
    without and with its gutter; margin: how far past the facet, as a
    fraction of its half size, the rectangle may reach. include_pane: the
    points bound the rays from beyond (not their hits). grown False: the
    pane's own camera serves.
    """
    if not len(points):
        return facet, False
    uv, ok = plane_coordinates(virtual_eye, facet, points)
    if not ok.any():
        return facet, False
    half = np.asarray(facet.half_size, dtype=np.float64)
    reach = np.abs(uv[ok]).max(axis=0)
    if include_pane:
        reach = np.maximum(reach, half)
    # Inside the pane's own image along an axis: that axis keeps its texels (see above).
    inside = reach <= np.asarray(full, dtype=np.float64)
    if inside.all():
        return facet, False
    limit = half * (1.0 + max(float(margin), 0.0))
    grown = np.where(inside, np.asarray(inner, dtype=np.float64), np.maximum(np.minimum(reach, limit), inner))
    return replace(facet, half_size=grown), True


def sample_points(positions, normals, triangles, loop_groups, group_facets, per_pane=None):
    """Points of the smooth glass, with their smooth normals, whose rays a pane's frustum is fitted to.

    positions, normals: (L, 3) per corner; triangles: (T, 3) corner indices;
    loop_groups: the group of each corner (-1: none); group_facets: the
    groups' Facets (None: no glass). Every corner, and along each triangle
    edge longer than a pane's extent / per_pane, points spaced so (normals
    interpolated as smooth shading does; per_pane None: SAMPLES_PER_PANE).
    Where more than one point falls in a cell of a CELLS_PER_PANE grid over
    its pane, two stand for the cell: the one farthest from the pane's
    centre (a smooth pane's rays reach farthest from its rim) and the one
    whose normal leans most off the pane's (a bevel or crease inside it).
    Returns (points, normals, groups).
    """
    points, point_normals, groups = _dense_samples(positions, normals, triangles, loop_groups, group_facets,
                                                   SAMPLES_PER_PANE if per_pane is None else per_pane)
    kept = _few_per_cell(points, point_normals, groups, group_facets, CELLS_PER_PANE)
    return points[kept], point_normals[kept], groups[kept]


def _few_per_cell(points, normals, groups, group_facets, cells):
    """Indices of points, in their order: in each grid cell of its pane, the farthest from the pane's centre
    and the one whose normal leans most off the pane's (one index where they are the same point).

    Points of no group (-1) are left out: no frustum is fitted to them.
    """
    mine = np.flatnonzero(groups >= 0)
    points, normals, groups = points[mine], normals[mine], groups[mine]
    centres = np.zeros((len(group_facets), 3))
    frames = np.zeros((len(group_facets), 3, 3))  # axis u, axis v, normal
    half = np.ones((len(group_facets), 2))
    for g, facet in enumerate(group_facets):
        if facet is not None:
            centres[g] = facet.centre
            frames[g] = (facet.axis_u, facet.axis_v, facet.normal)
            half[g] = np.maximum(np.asarray(facet.half_size, dtype=np.float64), 1e-12)
    local = np.einsum("pk,pak->pa", points - centres[groups], frames[groups][:, :2])
    uv = local / half[groups]  # -1..1 across the pane
    cell = np.clip(np.floor((uv + 1.0) * 0.5 * cells), 0, cells - 1).astype(np.int64)
    key = (groups * cells + cell[:, 0]) * cells + cell[:, 1]
    along = np.einsum("pk,pk->p", normals, frames[groups][:, 2])
    lean = 1.0 - along * along / np.maximum(np.einsum("pk,pk->p", normals, normals), 1e-30)
    kept = [_first_per_key(key, -np.einsum("pa,pa->p", uv, uv)), _first_per_key(key, -lean)]
    return mine[np.unique(np.concatenate(kept))]


def _first_per_key(key, rank):
    """The index of the lowest rank within each key."""
    if not len(key):
        return np.zeros(0, dtype=np.int64)
    order = np.lexsort((rank, key))
    return order[np.r_[True, key[order][1:] != key[order][:-1]]]


def _dense_samples(positions, normals, triangles, loop_groups, group_facets, per_pane):
    """Every corner, and points along the triangle edges longer than a pane's extent / per_pane."""
    positions = np.asarray(positions, dtype=np.float64)
    normals = np.asarray(normals, dtype=np.float64)
    loop_groups = np.asarray(loop_groups, dtype=np.int64)
    out_p, out_n, out_g = [positions], [normals], [loop_groups]
    tris = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    tris = tris[(loop_groups[tris] >= 0).all(axis=1)] if len(tris) else tris
    if len(tris):
        group = loop_groups[tris[:, 0]]
        axes = np.zeros((len(group_facets), 2, 3))
        size = np.ones((len(group_facets), 2))
        for g, facet in enumerate(group_facets):
            if facet is not None:
                axes[g] = (facet.axis_u, facet.axis_v)
                size[g] = np.maximum(2.0 * np.asarray(facet.half_size, dtype=np.float64), 1e-12)
        for a, b in ((0, 1), (1, 2), (2, 0)):
            start, end = tris[:, a], tris[:, b]
            delta = positions[end] - positions[start]
            reach = np.abs(np.einsum("tk,tak->ta", delta, axes[group])) / size[group]
            steps = np.minimum(np.ceil(reach.max(axis=1) * per_pane - 1e-6), 4 * per_pane).astype(np.int64)
            long = np.nonzero(steps > 1)[0]
            if not len(long):
                continue
            edge = np.repeat(long, steps[long] - 1)
            first = np.cumsum(steps[long] - 1) - (steps[long] - 1)
            k = np.arange(len(edge)) - np.repeat(first, steps[long] - 1) + 1
            f = (k / steps[edge])[:, None]
            out_p.append(positions[start[edge]] * (1.0 - f) + positions[end[edge]] * f)
            out_n.append(normals[start[edge]] * (1.0 - f) + normals[end[edge]] * f)
            out_g.append(group[edge])
    return np.concatenate(out_p), np.concatenate(out_n), np.concatenate(out_g)
