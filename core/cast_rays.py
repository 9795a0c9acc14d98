"""Exact's cast rays: the reflected rays of the glass's texels, and what their hits' shading needs.

Exact casts the rays whose hits no pane's image shows (core.exact.search's
unseen), in the directions core.correction.reflect_rays gives. Their hits are then drawn by render/hit_colours.py with the pane
images' own fragment shader, so they take the colour the panes would have
shown there; what that shader needs per hit (the world normal, the texture
coordinate and the material slot, interpolated across the hit triangle) is
worked out here.
"""

from dataclasses import dataclass

import numpy as np

from . import projection
from .correction import changed_targets, segment_bounds, segments_meet_box


@dataclass
class TriangleSurface:
    """What shading needs of a mesh's triangles, in the order of its ray targets' triangles."""

    material: np.ndarray  # (T,) material slot
    normals: np.ndarray  # (T, 3, 3) corner normals, object space
    uv: np.ndarray  # (T, 3, 2) corner texture coordinates


def barycentric(triangles, points):
    """(N, 3) weights of points in their triangles (N, 3, 3), for points on (or near) each triangle's plane."""
    a, b, c = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    e0, e1, ep = b - a, c - a, points - a
    d00, d01, d11 = (np.einsum("ij,ij->i", x, y) for x, y in ((e0, e0), (e0, e1), (e1, e1)))
    d20, d21 = np.einsum("ij,ij->i", ep, e0), np.einsum("ij,ij->i", ep, e1)
    denominator = d00 * d11 - d01 * d01
    safe = np.where(np.abs(denominator) > 1e-30, denominator, 1.0)
    v = np.where(np.abs(denominator) > 1e-30, (d11 * d20 - d01 * d21) / safe, 0.0)
    w = np.where(np.abs(denominator) > 1e-30, (d00 * d21 - d01 * d20) / safe, 0.0)
    return np.column_stack((1.0 - v - w, v, w))


def hit_attributes(surface, triangles, matrix, triangle, points):
    """(world normals (N, 3), texture coordinates (N, 2), material slots (N,)) of hits on one target, or None.

    triangle: (N,) indices into its triangles; points: (N, 3) world hits; matrix: its 4x4 object to world
    (None when it has no inverse: a flattened object has no surface to shade).
    """
    inverse = projection.affine_inverse(matrix)
    if inverse is None:
        return None
    local = points @ inverse[:3, :3].T + inverse[:3, 3]
    weights = barycentric(triangles[triangle], local)
    normals = np.einsum("ij,ijk->ik", weights, surface.normals[triangle]) @ inverse[:3, :3]  # inverse transpose
    uv = np.einsum("ij,ijk->ik", weights, surface.uv[triangle])
    return normals, uv, surface.material[triangle]


@dataclass
class TexelCasts:
    """The cast rays of a glass image's unseen texels and what they showed, kept for the next update."""

    texels: np.ndarray  # (M,) flat texel indices (row * width + column), ascending
    origins: np.ndarray  # (M, 3)
    directions: np.ndarray  # (M, 3)
    hits: object  # core.ray_scene.RayHits
    colours: np.ndarray  # (M, 3); NaN where the hit has no surface to shade (the search's guess shows)
    ray_key: object  # the rays are the same while it holds (the eye, the glass)
    shade_key: object  # the colours are the same at the same hits while it holds (looks, lights)
    states: dict  # ray target key -> (state, box_min, box_max) when cast, in the targets' order
    bounds: object = None  # correction.segment_bounds of the rays up to their hits, once kept_casts needs them


def target_states(targets):
    """{key: (state, box_min, box_max)} of core.ray_scene.RayTargets, as TexelCasts keeps them."""
    return {t.key: (t.state, t.box_min, t.box_max) for t in targets}


def positions_in(ascending, values):
    """(index in ascending of each of values, found): where found is False the index is any in range (0 if empty)."""
    if not len(ascending):
        return np.zeros(len(values), dtype=np.int64), np.zeros(len(values), dtype=bool)
    at = np.minimum(np.searchsorted(ascending, values), len(ascending) - 1)
    return at, ascending[at] == values


def texel_lookup(before, texels):
    """(index in before.texels, found) of each texel (ascending flat indices)."""
    if np.array_equal(before.texels, texels):  # the same texels unseen (no search result changed): no lookup
        return np.arange(len(texels)), np.ones(len(texels), dtype=bool)
    return positions_in(before.texels, texels)


def texel_list(unseen, before, ray_key, rewritten=None):
    """(ascending flat indices of the unseen texels, each one's index in before.texels or -1).

    unseen: (H, W) bool. rewritten: the ascending flat indices of the only
    texels whose search result changed since before was cast (None: any may
    have): while the rays are before's, the list differs from before's only
    there, so only they are looked at, not the whole image.
    """
    same_rays = before is not None and before.ray_key == ray_key and len(before.texels) > 0
    if not same_rays:
        flat = np.flatnonzero(unseen)
        return flat, np.full(len(flat), -1, dtype=np.int64)
    old = before.texels
    if rewritten is None:
        flat = np.flatnonzero(unseen)
        at, found = texel_lookup(before, flat)
        return flat, np.where(found, at, -1)
    rewritten = np.asarray(rewritten, dtype=np.int64)
    now_unseen = unseen.ravel()[rewritten]
    position, listed = positions_in(old, rewritten)
    gone, added = position[listed & ~now_unseen], rewritten[~listed & now_unseen]
    if not len(gone) and not len(added):
        return old, np.arange(len(old))
    staying = np.ones(len(old), dtype=bool)
    staying[gone] = False
    kept_at = np.flatnonzero(staying)
    # Both ascending: each added texel goes in before the first kept one past it.
    slots = np.searchsorted(old[kept_at], added)
    return np.insert(old[kept_at], slots, added), np.insert(kept_at, slots, -1)


def kept_casts(before, texels, ray_key, states, at=None):
    """For each texel (ascending flat indices), the index of its cast in before that still holds, or -1.

    A cast holds while the rays are the same (ray_key), its hit's target did
    not change, and no ray target that changed since (moved, deformed, came
    or went) has bounds, before or now, across the ray's segment up to its
    hit: the rule of core.correction.ReflectionRays. states: target_states
    of the targets now. at: each texel's index in before.texels or -1
    (texel_list's), where the caller has it.
    """
    texels = np.asarray(texels, dtype=np.int64)
    if before is None or before.ray_key != ray_key or not len(before.texels):
        return np.full(len(texels), -1, dtype=np.int64)
    if at is None:
        at, found = texel_lookup(before, texels)
        at = np.where(found, at, -1)
    stale = np.zeros(len(before.texels) + 1, dtype=bool)  # the last entry: a texel new to the list
    stale[-1] = True
    changed, box_mins, box_maxs = changed_targets(states, before.states)
    if box_mins:
        if before.bounds is None:
            before.bounds = segment_bounds(before.origins, before.directions, before.hits.distance)
        # All the boxes in one pass over the rays: a pass per box cost the street façade 1.2 ms a frame
        # (3 objects moving, 11,000 rays).
        stale[:-1] = segments_meet_box(before.origins, before.directions, before.hits.distance, box_mins, box_maxs,
                                       before.bounds)
    if changed:
        # A hit on a changed target is stale whatever the bounds test says: the hit lies on its box's boundary
        # when the target is flat. The last entry stands for the misses (target -1).
        hit_changed = np.array([key in changed for key in before.states] + [False])
        stale[:-1] |= hit_changed[before.hits.target]
    return np.where(stale[at], -1, at)


def targets_now(before, states):
    """(targets before + 1,) index, among the targets now, of each target before's hits name; the last is -1.

    Indexed by a hit's target (-1, a miss, reads the last): targets come and go, so indices move.
    """
    now = {key: index for index, key in enumerate(states)}
    return np.array([now.get(key, -1) for key in before.states] + [-1], dtype=np.int64)
