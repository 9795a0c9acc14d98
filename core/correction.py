"""Curvature correction: texture coordinates from the true, smooth reflection.

A flat facet's camera shows the scene as a flat mirror in the facet's plane
would. Real curved glass reflects each point about its own smooth normal, so
inside a facet the flat mapping has the wrong stretch, and at facet borders
it has seams. The correction keeps the facet renders and changes only where
they are looked up: for every corner of the glass mesh,

1. the ray from the eye is reflected about the corner's normal (smooth
   where the mesh is smooth-shaded, the face's where it is flat-shaded, so
   truly planar glass is left as it was);
2. the reflected ray is cast into the scene; a ray that meets nothing is
   given a far point along it;
3. that point is projected into the corner's facet camera, whose frustum
   was widened enough (up to a margin) to hold it. Where it still falls
   outside the image, or behind the facet plane, the flat coordinate stays.

Everything here is numpy; the scene comes in as a core.ray_scene.RayScene.
"""

from dataclasses import dataclass, field, replace

import numpy as np

# Glass with more corners than this is left flat: a ray each per update would
# take seconds (about 25 us a ray on these machines).
MAX_CORNERS = 200_000

# Rays start this far (relative to the scene's size) off the glass, so that
# geometry touching the glass is still found but the start is not.
START_OFFSET = 1e-6


@dataclass
class CorrectionStats:
    corners: int = 0
    rays: int = 0  # distinct rays cast this update
    recast: int = 0  # of which re-cast because something they could meet changed
    missed: int = 0  # rays that met nothing: a far point was used
    outside: int = 0  # corners that kept their flat coordinate
    widened: int = 0  # facet cameras whose frustum grew
    skipped: list = field(default_factory=list)  # glass left flat: too many corners
    extra: dict = field(default_factory=dict)

    def summary(self):
        if not self.corners and self.rays:  # Exact's casts: texels, not corners
            return f"{self.rays} texels ray cast ({self.recast} cast this update), {self.missed} to the sky"
        text = (f"{self.rays} rays ({self.recast} re-cast), {self.missed} to the sky, "
                f"{self.outside} of {self.corners} corners kept flat, {self.widened} frusta widened")
        if self.skipped:
            text += f"; left flat, over {MAX_CORNERS} corners: {', '.join(self.skipped)}"
        return text


def reflect_rays(eye, points, normals):
    """Unit directions of the eye's rays reflected at points about normals.

    A zero normal leaves the ray unreflected; valid is False there.
    """
    # Worked on as three long rows (x, y, z), not as N short ones: numpy's every operation over an axis of 3
    # (a norm, a dot product, a broadcast) costs several times more.
    p = np.ascontiguousarray(np.asarray(points, dtype=np.float64).T)
    n = np.ascontiguousarray(np.asarray(normals, dtype=np.float64).T)
    incoming = p - np.asarray(eye, dtype=np.float64).reshape(3, 1)
    incoming /= np.maximum(np.sqrt((incoming * incoming).sum(axis=0)), 1e-300)
    length = np.sqrt((n * n).sum(axis=0))
    # A sum is finite only where all three are (an infinity or NaN carries into it).
    valid = (length > 1e-12) & np.isfinite(p.sum(axis=0)) & np.isfinite(n.sum(axis=0))
    unit = n / np.maximum(length, 1e-300)
    unit[:, ~(length > 1e-12)] = 0.0
    out = incoming - 2.0 * (incoming * unit).sum(axis=0) * unit
    return np.ascontiguousarray(out.T), valid


def segment_bounds(origins, directions, lengths):
    """(low, high): the (N, 3) corners of a box round each ray's segment up to its length, grown a little.

    A box a segment meets overlaps its bounds, so segments_meet_box tests only those rays. The growth
    covers the slab test's own slack; an infinite length reaches infinity only along the axes the ray moves on.
    """
    reach = np.asarray(lengths, dtype=np.float64) * (1.0 + 1e-8) + 1e-8
    with np.errstate(invalid="ignore", over="ignore"):
        ends = origins + directions * reach[:, None]
    low, high = np.fmin(origins, ends), np.fmax(origins, ends)
    return low - 1e-6 * (1.0 + np.abs(low)), high + 1e-6 * (1.0 + np.abs(high))


def changed_targets(now, then):
    """(keys, box_mins, box_maxs): the ray targets whose state differs between two {key: (state, box_min, box_max)}
    (moved, deformed, come or gone), and their boxes before and now, for segments_meet_box."""
    keys = {key for key in set(now) | set(then)
            if key not in now or key not in then or now[key][0] != then[key][0]}
    entries = [entry for key in keys for entry in (now.get(key), then.get(key)) if entry is not None]
    return keys, [entry[1] for entry in entries], [entry[2] for entry in entries]


def segments_meet_box(origins, directions, lengths, box_min, box_max, bounds=None):
    """Which rays meet an axis-aligned box within their length (slab test, conservative).

    box_min, box_max: (3,), or (B, 3) for which rays meet any of B boxes (one pass over the rays for all).
    bounds: segment_bounds of the rays, kept by a caller that tests them against many boxes: only the rays
    whose bounds overlap a box are slab-tested against it.
    """
    box_min, box_max = np.asarray(box_min, dtype=np.float64), np.asarray(box_max, dtype=np.float64)
    several = box_min.ndim == 2
    if bounds is None:
        if several:  # rays along the first axis, boxes along the second
            return _slab_test(origins[:, None], directions[:, None], np.asarray(lengths)[:, None], box_min[None],
                              box_max[None]).any(axis=1)
        return _slab_test(origins, directions, lengths, box_min, box_max)
    low, high = bounds
    reach_min, reach_max = (box_min.min(axis=0), box_max.max(axis=0)) if several else (box_min, box_max)
    near = np.ones(len(low), dtype=bool)
    for axis in range(3):  # column by column: a reduce over an axis of 3 costs several times more
        near &= (low[:, axis] <= reach_max[axis]) & (high[:, axis] >= reach_min[axis])
    out = np.zeros(len(low), dtype=bool)
    picked = np.flatnonzero(near)
    if not len(picked):
        return out
    # take, not fancy indexing: numpy's fancy indexing of rows costs about four times more.
    origins, directions, low, high = (np.take(a, picked, axis=0) for a in (origins, directions, low, high))
    lengths = np.asarray(lengths)[picked]
    if not several:
        out[picked] = _slab_test(origins, directions, lengths, box_min, box_max)
        return out
    # Each box's slab test over the rays whose bounds overlap it alone: the test costs per ray and box.
    overlap = np.ones((len(picked), len(box_min)), dtype=bool)
    for axis in range(3):
        overlap &= (low[:, None, axis] <= box_max[None, :, axis]) & (high[:, None, axis] >= box_min[None, :, axis])
    ray, box = np.nonzero(overlap)
    meets = _slab_test(np.take(origins, ray, axis=0), np.take(directions, ray, axis=0), lengths[ray],
                       np.take(box_min, box, axis=0), np.take(box_max, box, axis=0))
    out[picked[ray[meets]]] = True
    return out


def _slab_test(origins, directions, lengths, box_min, box_max):
    """segments_meet_box's slab test, element by element: rays (..., 3) and lengths (...) against boxes (..., 3)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        inverse = 1.0 / directions
        t1 = (box_min - origins) * inverse
        t2 = (box_max - origins) * inverse
    # fmin/fmax skip the NaN of a ray lying in a slab's boundary plane; column by column, as a
    # reduce over an axis of 3 costs several times more.
    low, high = np.fmin(t1, t2), np.fmax(t1, t2)
    near = np.fmax(np.fmax(low[..., 0], low[..., 1]), low[..., 2])
    far = np.fmin(np.fmin(high[..., 0], high[..., 1]), high[..., 2])
    near[np.isnan(near)] = -np.inf
    far[np.isnan(far)] = np.inf
    # A little slack: a hit on the box's face (a flat object's) lies at the segment's very end.
    return (far >= np.maximum(near, 0.0)) & (near <= lengths + 1e-9 * (1.0 + np.abs(lengths)))


class ReflectionRays:
    """Reflected rays of one glass object, re-cast only where the scene changed.

    A ray's hit can change only if something it could meet changed: an
    instance that moved, deformed or appeared or went, whose bounds (before or
    after) cross the ray's segment up to its last hit. Every other ray keeps
    its hit. Anything else (the eye, the glass, the far distance) re-casts all.
    """

    def __init__(self):
        self.key = None
        self.origins = self.directions = self.valid = None
        self.hits = None
        self.corner_ray = None  # corner -> ray: corners sharing a position and a normal share a ray
        self.states = {}  # target key -> (state, box_min, box_max)
        self.bounds = None  # segment_bounds of the rays up to their hits

    def update(self, eye, positions, normals, ray_scene, far, stats):
        """Hit points (or far points) and validity per corner."""
        positions = np.asarray(positions, dtype=np.float64)
        normals = np.asarray(normals, dtype=np.float64)
        key = (np.asarray(eye, dtype=np.float64).tobytes(), positions.tobytes(), normals.tobytes(), float(far))
        states = {t.key: (t.state, t.box_min, t.box_max) for t in ray_scene.targets}
        if key != self.key or self.hits is None:
            self.key = key
            rays, inverse = np.unique(np.concatenate((positions, normals), axis=1), axis=0, return_inverse=True)
            self.corner_ray = inverse.reshape(-1)
            self.origins = rays[:, :3]
            self.directions, self.valid = reflect_rays(eye, self.origins, rays[:, 3:])
            self.hits = ray_scene.cast(self.origins, self.directions, far)
            self.bounds = None
            stats.recast += len(self.origins)
        else:
            _changed, box_mins, box_maxs = changed_targets(states, self.states)
            redo = np.zeros(len(self.origins), dtype=bool)
            if box_mins:
                if self.bounds is None:
                    self.bounds = segment_bounds(self.origins, self.directions, self.hits.distance)
                redo = segments_meet_box(self.origins, self.directions, self.hits.distance, box_mins, box_maxs,
                                         self.bounds)
            picked = np.nonzero(redo)[0]
            if len(picked):
                again = ray_scene.cast(self.origins[picked], self.directions[picked], far)
                self.hits.points[picked] = again.points
                self.hits.distance[picked] = again.distance
                self.hits.hit[picked] = again.hit
                self.hits.target[picked] = again.target
                if self.bounds is not None:
                    low, high = segment_bounds(self.origins[picked], self.directions[picked], again.distance)
                    self.bounds[0][picked], self.bounds[1][picked] = low, high
            stats.recast += len(picked)
        self.states = states
        stats.rays += len(self.origins)
        stats.missed += int((~self.hits.hit & self.valid).sum())
        stats.corners += len(self.corner_ray)
        return np.take(self.hits.points, self.corner_ray, axis=0), self.valid[self.corner_ray]


def plane_coordinates(virtual_eye, facet, points):
    """Where the lines from the virtual eye to points cross the facet plane, in (u, v).

    ok is False for points on the virtual eye's side of the plane (behind the glass).
    """
    rays = np.asarray(points, dtype=np.float64) - virtual_eye
    along = rays @ facet.normal
    to_plane = float((facet.centre - virtual_eye) @ facet.normal)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = to_plane / along
    ok = np.isfinite(t) & (t > 0.0) & (t <= 1.0 + 1e-9)
    crossing = virtual_eye + rays * np.where(ok, t, 0.0)[:, None]
    offset = crossing - facet.centre
    return np.stack((offset @ facet.axis_u, offset @ facet.axis_v), axis=1), ok


def widened_facet(facet, virtual_eye, points, margin, shown=None):
    """The facet's rectangle grown, about its centre, to show the points (at most by margin).

    margin is a fraction of the half size on each axis. shown: the half
    extents the pane's own camera already shows (its square texels can reach
    past the facet along one axis); points inside them need no growth.
    Returns (facet, grew).
    """
    if margin <= 0.0 or not len(points):
        return facet, False
    uv, ok = plane_coordinates(virtual_eye, facet, points)
    if not ok.any():
        return facet, False
    reach = np.abs(uv[ok]).max(axis=0)
    held = facet.half_size if shown is None else np.maximum(facet.half_size, np.asarray(shown, dtype=np.float64))
    limit = facet.half_size * (1.0 + margin)
    half = np.maximum(facet.half_size, np.minimum(reach, limit))
    # Growth below 1e-5 is the noise of float32 mesh coordinates: keep the facet.
    if np.all(half <= held * (1.0 + 1e-5)):
        return facet, False
    return replace(facet, half_size=half), True


def corrected_coordinates(camera, points, flat, valid):
    """Image coordinates of points in camera, or the flat ones where they cannot be shown.

    A point can be shown when it lies on the visible side of the camera's clip
    plane and inside its image. Returns (coordinates, kept_flat mask).
    """
    points = np.asarray(points, dtype=np.float64)
    plane = camera.clip_plane
    in_front = points @ plane[:3] + plane[3] > 0.0
    uv = camera.project(points)
    inside = np.isfinite(uv).all(axis=1) & (uv >= 0.0).all(axis=1) & (uv <= 1.0).all(axis=1)
    use = np.asarray(valid, dtype=bool) & in_front & inside
    return np.where(use[:, None], uv, flat), ~use
