"""Exact curvature (correction = 'PIXEL'): a per-pixel search into the pane images.

Each pane's camera also keeps its depth: for every texel, how far along the
camera's axis (from the mirrored eye) the surface it shows lies. Then, at
update time on the GPU (render/exact_pass.py), for every texel of the
glass's own image, a point S of the smooth glass with smooth normal N:

1. reflects the view ray about N: the reflected ray X(t) = S + t r;
2. finds where that ray meets the scene the pane's camera saw, as the root
   of g(t) = depth of X(t) - stored depth at X(t)'s image (a distance
   impostor, Szirmay-Kalos et al. 2005; Umenhoffer et al., GPU Gems 3
   ch. 17): NEAR_STEPS and LINEAR_STEPS samples first (the start read in
   front of the farthest surface its texel and the next four show), then SECANT_STEPS steps of regula
   falsi inside the first bracket where g changes sign with the stored
   depth continuous (else the first sign change, and the ray taken to the
   occluder's depth: see DEPTH_JUMP and MEETS_DEPTH);
3. reads the pane image's colour where the hit projects; where that lies
   beyond the pane's image (OUTSIDE_TEXELS), the flat mapping's; where the
   ray met nothing but its vanishing point shows a surface, the ray is taken
   to that surface's depth: it meets it there, or passes beside it and sees
   the world (a street's sky beside a tree); both guesses are cast.

The linear samples lie at t_k = tau s_k / (1 - s_k), s_k = k / (LINEAR_STEPS
+ 1), tau the pane's mean distance from its glass to what it shows: dense
near the glass, the last at LINEAR_STEPS tau; two near samples come before
them. Each bracket keeps where it starts and ends.
The secant steps work in t. A ray that meets nothing (the sky, or further
than the last linear sample) reads the image at its vanishing point, the
direction seen from the camera: the right answer for anything far (step 3
checks what the image shows there). Every
lookup is clamped into the pane's own tile, so a ray that leaves the tile
reads its border, never another pane's texels.

The depth used is the view depth (along the camera's axis), not the
Euclidean distance: the projection's homogeneous w of X(t) is exactly that
depth, so the search compares it with no extra square root.

Everything the search needs per pane lives in one row of a small float
texture per group (see ROW_TEXELS). This module is numpy only; `search` is
the same arithmetic as the GPU pass's shader, for the tests and the bench.
"""

import numpy as np

from . import memo, projection
from .correction import reflect_rays

LINEAR_STEPS = 8
SECANT_STEPS = 4
# Texels of one pane's row in the data texture: the projection's three rows
# (their x, y, z coefficients in RGB), then (the camera's location, tau), the
# tile's clamp rectangle in atlas coordinates (u0, v0, u1, v1), and the three
# rows' constant terms in RGB. The seventh holds the atlas's size (width,
# height, 1 / width, 1 / height), for the colour's bilinear filter.
ROW_TEXELS = 7
DATA_WIDTH = 8
# The depth stored where a pane sees nothing (the world): past every ray sample and every surface in any
# file's units (a millimetre file's distant eye sees its surfaces millions of units away: 1e6 read them as
# sky, and every texel was cast). Float32 holds it, its halves and multiples.
SKY_DEPTH = 1.0e20
# A colour lookup on a surface leaves out the taps showing the world; below this weight left, the nearest texel.
MIN_SURFACE_WEIGHT = 0.25


# A sign change of g between two samples is taken first where the stored depth is continuous
# there: where it falls by more than this factor towards the camera, the ray may have passed
# behind a silhouette (what lies there the pane's camera never saw), so the search goes on.
# With no continuous one, the first sign change is refined; one that came out of the sky reads
# the ray's vanishing point instead.
DEPTH_JUMP = 1.5
# Refined, such a sign change takes the ray to the occluder's depth: it meets the occluder where
# the depth stored there is within this factor of it; else it passed in front of the occluder
# (seen only by the pane's camera) and the background beside the silhouette is shown.
MEETS_DEPTH = 1.1
# The near samples (units of tau) before the linear ones (from tau / LINEAR_STEPS): a ray that meets a surface at
# once (the floor at the foot of curved glass) is bracketed there. Beyond the foot the pane shows the sky (its clip
# cuts the floor off), where all the linear samples may fall: a line of the world's colour showed along the foot.
NEAR_STEPS = (0.01, 0.04)
# A lookup the tile clamp moved further than this many texels lies outside the pane's image:
# the flat mapping is shown there.
OUTSIDE_TEXELS = 4.0
# The far end of the bracket before anything is found: any finite point past every sample.
FAR_T = 1.0e9


def pane_window(facet, tile, gutter):
    """Half extents, along the facet's axes, of the window its unwidened pane camera draws into the tile.

    core.projection.raster_extent's square-pixel fit (the gutter included),
    in the facet's plane: a window camera's image plane is that plane, so
    these extents depend on neither the eye nor the frame.
    """
    return projection.raster_extent(float(facet.half_size[0]), float(facet.half_size[1]),
                                    (tile.width, tile.height, gutter))


def rectangle_coordinates(facet, tile, points, gutter):
    """Tile coordinates (N, 2) of points on (or near) a facet: orthographically onto its pane's window.

    The glass's own image maps each pane this way, so the coordinates depend
    on neither the eye nor the frame (a bake's one UV map serves every
    frame), and on planar glass each texel of the glass's image is a texel
    of the pane's image (the window is the pane camera's, mirrored at most):
    the search's lookups land on texel centres, with nothing resampled.
    """
    local = np.asarray(points, dtype=np.float64) - np.asarray(facet.centre, dtype=np.float64)
    half = pane_window(facet, tile, gutter)
    out = np.empty((len(local), 2))
    for axis, direction in enumerate((facet.axis_u, facet.axis_v)):
        out[:, axis] = 0.5 + (local @ np.asarray(direction, dtype=np.float64)) / (2.0 * max(half[axis], 1e-12))
    return out


def rectangle_points(facet, tile, tile_uv, gutter):
    """The points of a facet's plane at tile coordinates (N, 2): rectangle_coordinates' inverse."""
    uv = np.asarray(tile_uv, dtype=np.float64)
    half = pane_window(facet, tile, gutter)
    point = np.repeat(np.asarray(facet.centre, dtype=np.float64)[None], len(uv), axis=0)
    for axis, direction in enumerate((facet.axis_u, facet.axis_v)):
        point += ((2.0 * uv[:, axis] - 1.0) * half[axis])[:, None] * np.asarray(direction, dtype=np.float64)[None]
    return point


def linear_steps():
    """The distance of each linear sample in units of tau: s / (1 - s) for s = k / (LINEAR_STEPS + 1)."""
    s = np.arange(1, LINEAR_STEPS + 1) / (LINEAR_STEPS + 1.0)
    return s / (1.0 - s)


def sample_steps():
    """Every sample before the refinement, in units of tau: the near ones, then the linear ones."""
    return np.concatenate((NEAR_STEPS, linear_steps()))


def pane_projection(camera, tile, atlas_width, atlas_height):
    """The 3x4 matrix M with M @ (P, 1) = (u w, v w, w): atlas coordinates (u, v) of world P, w its view depth."""
    rotation = np.asarray(camera.rotation, dtype=np.float64)
    centre = np.asarray(camera.location, dtype=np.float64)
    row_w = np.append(-rotation[:, 2], rotation[:, 2] @ centre)
    row_x = np.append(rotation[:, 0], -(rotation[:, 0] @ centre))
    row_y = np.append(rotation[:, 1], -(rotation[:, 1] @ centre))
    span_x = camera.right - camera.left
    span_y = camera.top - camera.bottom
    row_u = (tile.x / atlas_width) * row_w + (tile.width / (atlas_width * span_x)) * (row_x - camera.left * row_w)
    row_v = (tile.y / atlas_height) * row_w + (tile.height / (atlas_height * span_y)) * (row_y - camera.bottom * row_w)
    return np.stack((row_u, row_v, row_w))


def clamp_rect(tile, atlas_width, atlas_height):
    """The tile in atlas coordinates, half a texel in: lookups clamped to it read only the tile's own texels."""
    return np.array(((tile.x + 0.5) / atlas_width, (tile.y + 0.5) / atlas_height,
                     (tile.x + tile.width - 0.5) / atlas_width, (tile.y + tile.height - 0.5) / atlas_height))


def mean_distance(depth_tile, near):
    """tau: the mean distance from the pane's plane to what its tile shows (the world left out)."""
    seen = depth_tile[depth_tile < SKY_DEPTH * 0.5]
    if not len(seen):
        return max(near, 1e-3)
    return max(float(np.mean(seen)) - near, 1e-3 * max(near, 1.0))


def pane_row(camera, tile, atlas_width, atlas_height, tau):
    """One facet's row of the data image: (ROW_TEXELS, 4) float32."""
    row = np.zeros((ROW_TEXELS, 4))
    m = pane_projection(camera, tile, atlas_width, atlas_height)
    row[0:3, :3] = m[:, :3]
    row[5, :3] = m[:, 3]
    row[3, :3] = camera.location
    row[3, 3] = tau
    row[4] = clamp_rect(tile, atlas_width, atlas_height)
    row[6] = (atlas_width, atlas_height, 1.0 / atlas_width, 1.0 / atlas_height)
    return row.astype(np.float32)


def data_pixels(rows):
    """The data image's pixels (len(rows), DATA_WIDTH, 4) from one (ROW_TEXELS, 4) row per facet (None: unused)."""
    out = np.zeros((max(len(rows), 1), DATA_WIDTH, 4), dtype=np.float32)
    for index, row in enumerate(rows):
        if row is not None:
            out[index, :ROW_TEXELS] = row
    return out


def box_exit(points, directions, box_min, box_max, far):
    """How far each ray runs before it leaves the box (far for rays that never meet it, at least a tiny step)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        inverse = 1.0 / directions
        t1 = (box_min - points) * inverse
        t2 = (box_max - points) * inverse
    near = np.nan_to_num(np.fmax.reduce(np.fmin(t1, t2), axis=1), nan=-np.inf)
    exit_ = np.nan_to_num(np.fmin.reduce(np.fmax(t1, t2), axis=1), nan=np.inf)
    meets = exit_ >= np.maximum(near, 0.0)
    return np.where(meets, np.clip(exit_, 1e-6, far), far)


def far_points(eye, positions, normals, far, bounds=None):
    """Where each corner's reflected ray leaves the scene: the points a pane's frustum widens towards.

    The image of a reflected ray runs from its start towards its vanishing
    point, and whatever it meets lies inside the scene's bounds (min, max),
    so a frustum holding the ray up to where it leaves them holds its hit.
    Without bounds, the ray is taken to `far`. Returns (points, valid) as
    the Follow Curve ray casts do.
    """
    positions = np.asarray(positions, dtype=np.float64)
    directions, valid = reflect_rays(eye, positions, normals)
    if bounds is None:
        reach = np.full(len(positions), float(far))
    else:
        reach = box_exit(positions, directions, np.asarray(bounds[0]), np.asarray(bounds[1]), float(far))
    return positions + directions * reach[:, None], valid


# What the pipeline calls: far_points, remembered.
cached_far_points = memo.Memo(lambda eye, positions, normals, far, low, high: far_points(
    eye, positions, normals, far, None if low is None else (low, high)), size=64)


def reflect(incoming_to_eye, normal):
    """The reflected direction of the view ray whose reversed direction is incoming_to_eye (the nodes' Incoming)."""
    i = -np.asarray(incoming_to_eye, dtype=np.float64)
    n = np.asarray(normal, dtype=np.float64)
    return i - 2.0 * np.sum(i * n, axis=-1, keepdims=True) * n


def next_sample(lo, tau):
    """The linear sample after the one at lo (0: the first): t = tau c with c = s / (1 - s) a step of s further.

    The search keeps only where its bracket starts; the other end follows from it.
    """
    f32 = np.float32
    c = lo / np.maximum(tau, f32(1e-30))
    s = c / (f32(1.0) + c) + f32(1.0 / (LINEAR_STEPS + 1.0))
    return tau * s / (f32(1.0) - s)


def search(row, sample_depth, points, directions):
    """The atlas coordinates the Exact search reads for rays (points, directions): the GPU pass's arithmetic.

    row: one pane's (ROW_TEXELS, 4); sample_depth(uv (N, 2)) -> stored view
    depth (N,), as the shader's lookup (the nearest texel). Returns (uv (N, 2),
    hit, outside, world, unseen (N,)): outside where the lookup lies beyond
    the pane's image, where the flat mapping is shown instead; world where the
    ray met nothing and its vanishing point shows a surface the ray, taken to
    that surface's depth, lies beside (the pane's camera, standing elsewhere,
    sees it across the ray's direction): the world's colour is shown there.
    Where the ray meets it at that depth, uv is that meeting's. unseen: what
    the ray meets is in no texel of this pane's image (it passed in front of
    an occluder, or left the image), or only guessed from its vanishing point
    (the world, or the surface met there); scene/exact_image.py casts those
    rays.
    In float32, as the GPU computes.
    """
    f32 = np.float32
    m = np.column_stack((row[0:3, :3], row[5, :3])).astype(f32)
    tau = f32(row[3, 3])
    rect = row[4].astype(f32)
    s_points = np.asarray(points, dtype=f32)
    h_start = s_points @ m[:, :3].T + m[:, 3]
    h_dir = np.asarray(directions, dtype=f32) @ m[:, :3].T

    def uv_of(h):
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = h[:, :2] / h[:, 2:3]
        uv = np.nan_to_num(uv, nan=0.0, posinf=0.0, neginf=0.0)
        return np.minimum(np.maximum(uv, rect[:2]), rect[2:])

    def evaluate(t):
        """(g, stored depth, uv) at t: g > 0 where the ray lies behind what the pane's camera saw there."""
        h = h_start + t[:, None] * h_dir
        uv = uv_of(h)
        stored = np.asarray(sample_depth(uv), dtype=f32)
        return (h[:, 2] - stored).astype(f32), stored, uv

    count = len(s_points)
    far = np.full(count, FAR_T, dtype=f32)
    prev_t = np.zeros(count, dtype=f32)
    g, prev_d, uv_start = evaluate(prev_t)
    # The start is in front where it is in front of the farthest surface its texel and the next four show: a
    # texel's depth is its centre's, and where a surface meets the glass (the floor at its foot, at a grazing
    # angle) the start's own texel can read a little nearer than the start.
    farthest = prev_d
    for step in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        beside = np.minimum(np.maximum(uv_start + np.asarray(step, f32) * row[6, 2:4].astype(f32), rect[:2]), rect[2:])
        farthest = np.maximum(farthest, np.asarray(sample_depth(beside), dtype=f32))
    prev_behind = (h_start[:, 2] - farthest > 0.0).astype(f32)
    # Where each bracket starts and ends: the first sign change where the stored depth is continuous
    # (smooth_lo), and the first of any kind (first_lo); FAR_T until one is found.
    smooth_lo, first_lo, smooth_hi, first_hi = far.copy(), far.copy(), far.copy(), far.copy()
    for c_k in sample_steps():
        t = np.full(count, tau * f32(c_k), dtype=f32)
        g, d_t, _ = evaluate(t)
        behind = (g > 0.0).astype(f32)
        crossing = (behind > prev_behind).astype(f32)
        continuous = (prev_d < d_t * f32(DEPTH_JUMP)).astype(f32)
        for starts, ends, change in ((smooth_lo, smooth_hi, crossing * continuous), (first_lo, first_hi, crossing)):
            new = (change > 0.5) & (starts >= f32(FAR_T * 0.5))
            starts[new], ends[new] = prev_t[new], t[new]
        prev_t, prev_behind, prev_d = t, behind, d_t
    use_smooth = (smooth_lo < f32(FAR_T * 0.5)).astype(f32)
    lo = first_lo * (f32(1.0) - use_smooth) + smooth_lo * use_smooth
    found = (lo < f32(FAR_T * 0.5)).astype(f32)
    hi = np.where(found > 0.5, np.where(use_smooth > 0.5, smooth_hi, first_hi), next_sample(lo, tau)).astype(f32)
    g_lo, d_lo, uv_hit = evaluate(lo)
    g_hi, _d_hi, _uv = evaluate(hi)
    t_hit = lo
    for _ in range(SECANT_STEPS):
        denominator = g_lo - g_hi
        fraction = np.clip(g_lo / np.where(np.abs(denominator) > 1e-12, denominator, f32(-1e-12)), 0.0, 1.0)
        t = t_hit = lo + (hi - lo) * fraction
        g, d_t, uv_hit = evaluate(t)
        above = (g > 0.0).astype(f32)
        below = f32(1.0) - above
        hi, g_hi = t * above + hi * below, g * above + g_hi * below
        lo, g_lo, d_lo = t * below + lo * above, g * below + g_lo * above, d_t * below + d_lo * above
    uv_far = uv_of(h_dir)
    # A final bracket whose near side saw the world: the ray passed behind a silhouette into the sky.
    hit = (found > 0.5) & (d_lo < f32(SKY_DEPTH * 0.5))
    uv = np.where(hit[:, None], uv_hit, uv_far)
    h_end = np.where(hit[:, None], h_start + t_hit[:, None] * h_dir, h_dir)
    # Only a sign change behind a silhouette: the ray taken to the occluder's depth meets it there,
    # or passes in front of it and shows the background beside the silhouette (the bracket's near end).
    silhouette = hit & (use_smooth < f32(0.5))
    d_occ = (h_start[:, 2] + hi * h_dir[:, 2] - g_hi).astype(f32)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_occ = np.where(h_dir[:, 2] > 1e-12, (d_occ - h_start[:, 2]) / h_dir[:, 2], f32(-1.0)).astype(f32)
    h_occ = h_start + np.maximum(t_occ, f32(0.0))[:, None] * h_dir
    d_at = np.asarray(sample_depth(uv_of(h_occ)), dtype=f32)
    meets_occluder = (t_occ > 0.0) & (d_at < d_occ * f32(MEETS_DEPTH)) & (d_occ < d_at * f32(MEETS_DEPTH))
    h_shown = np.where(meets_occluder[:, None], h_occ, h_start + lo[:, None] * h_dir)
    h_end = np.where(silhouette[:, None], h_shown, h_end)
    uv = np.where(silhouette[:, None], uv_of(h_shown), uv)
    # A ray that met nothing, whose vanishing point shows a surface, taken to that surface's depth:
    # it meets the surface there (shown there) or lies beside it (the world's colour).
    d_far = np.asarray(sample_depth(uv), dtype=f32)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_far = np.where(h_dir[:, 2] > 1e-12, (d_far - h_start[:, 2]) / h_dir[:, 2], f32(-1.0)).astype(f32)
    looked = ~hit & (d_far < f32(SKY_DEPTH * 0.5)) & (t_far > 0.0)
    h_meet = h_start + np.where(looked, t_far, f32(0.0))[:, None] * h_dir
    uv_meet = uv_of(h_meet)
    d_meet = np.asarray(sample_depth(uv_meet), dtype=f32)
    meets = looked & (d_meet < d_far * f32(DEPTH_JUMP)) & (d_far < d_meet * f32(DEPTH_JUMP))
    world = looked & ~meets
    uv = np.where(meets[:, None], uv_meet, uv)
    h_end = np.where(meets[:, None], h_meet, h_end)
    with np.errstate(divide="ignore", invalid="ignore"):
        unclamped = np.nan_to_num(h_end[:, :2] / h_end[:, 2:3], nan=0.0, posinf=0.0, neginf=0.0)
    outside = np.linalg.norm(unclamped - uv, axis=1) > OUTSIDE_TEXELS * row[6, 2]
    return uv, hit, outside, world & ~outside, (silhouette & ~meets_occluder) | outside | looked


def nearest(image, uv):
    """Nearest-texel lookup of a (H, W) image at atlas coordinates (N, 2), edges extended."""
    height, width = image.shape
    x = np.clip(np.floor(uv[:, 0] * width).astype(int), 0, width - 1)
    y = np.clip(np.floor(uv[:, 1] * height).astype(int), 0, height - 1)
    return image[y, x]


def catmull_rom(image, uv, rect, depth=None):
    """The GPU pass's colour lookup: Catmull-Rom over 4 x 4 texels of a (H, W) image at atlas coordinates (N, 2).

    rect: the pane's clamp rectangle (clamp_rect); the taps stay inside its texels. Negative results
    (the filter's ringing) are clamped to 0. depth: the pane image's (H, W); a lookup on a surface leaves out the
    taps showing the world, the rest scaled back up (MIN_SURFACE_WEIGHT): the ray met the surface, not the sky.
    """
    height, width = image.shape
    first = np.floor(np.asarray(rect[:2]) * (width, height)).astype(int)
    last = np.floor(np.asarray(rect[2:]) * (width, height)).astype(int)
    x = np.asarray(uv, dtype=np.float64) * (width, height) - 0.5
    a = np.floor(x).astype(int)
    f = x - a
    weights = (f * (-0.5 + f * (1.0 - 0.5 * f)), 1.0 + f * f * (-2.5 + 1.5 * f),
               f * (0.5 + f * (2.0 - 1.5 * f)), f * f * (-0.5 + 0.5 * f))
    on_surface = nearest(depth, uv) < SKY_DEPTH * 0.5 if depth is not None else np.zeros(len(x), dtype=bool)
    total, weight = np.zeros(len(x)), np.zeros(len(x))
    for j in range(4):
        for i in range(4):
            px = np.clip(a[:, 0] + i - 1, first[0], last[0])
            py = np.clip(a[:, 1] + j - 1, first[1], last[1])
            k = weights[i][:, 0] * weights[j][:, 1]
            if depth is not None:
                k = np.where(on_surface & (depth[py, px] >= SKY_DEPTH * 0.5), 0.0, k)
            total, weight = total + image[py, px] * k, weight + k
    enough = weight > MIN_SURFACE_WEIGHT
    return np.where(enough, np.maximum(total / np.where(enough, weight, 1.0), 0.0), nearest(image, uv))


def bilinear(image, uv):
    """Bilinear lookup of a (H, W) image at atlas coordinates (N, 2), texel centres at (i + 0.5) / size, edges extended."""
    height, width = image.shape
    x = np.clip(uv[:, 0] * width - 0.5, 0.0, width - 1.0)
    y = np.clip(uv[:, 1] * height - 0.5, 0.0, height - 1.0)
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    x1, y1 = np.minimum(x0 + 1, width - 1), np.minimum(y0 + 1, height - 1)
    fx, fy = x - x0, y - y0
    return ((image[y0, x0] * (1 - fx) + image[y0, x1] * fx) * (1 - fy)
            + (image[y1, x0] * (1 - fx) + image[y1, x1] * fx) * fy)
