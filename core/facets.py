"""Cutting glass into planar facets, and fitting each facet's plane.

Input is a triangulated surface in world space: positions (V, 3), triangles
(T, 3) of vertex indices, and for each triangle the polygon it belongs to.
Output is a facet index per polygon and a fitted Facet per facet.

STRIPS is the paper's division: equal intervals along the direction of
curvature. The direction is found from the face normals themselves (their
principal spread), so cylinders in any orientation work, not only upright ones.
Equal intervals are taken in the normal's angle, which for a circular cylinder
is the same as equal arc length.

CLUSTER grows connected regions of near-coplanar faces, for doubly curved
glass (domes, shells).

Automatic mode (count 0) picks the smallest count for which no face normal
deviates from its facet's plane normal by more than the tolerance.
"""

from collections import deque
from dataclasses import dataclass

import numpy as np

MAX_FACETS = 256
AREA_EPSILON = 1e-12


class FacetError(ValueError):
    """The surface cannot be cut into facets (no usable faces, bad count)."""


@dataclass
class SurfaceFaces:
    """Per-polygon geometry derived from a triangulated surface."""

    positions: np.ndarray  # (V, 3)
    triangles: np.ndarray  # (T, 3)
    triangle_face: np.ndarray  # (T,)
    centres: np.ndarray  # (F, 3) area-weighted
    normals: np.ndarray  # (F, 3) unit, zero for degenerate faces
    areas: np.ndarray  # (F,)

    @property
    def face_count(self):
        return len(self.areas)


@dataclass
class Facet:
    """A planar facet: a centre, a unit normal and an in-plane rectangle."""

    centre: np.ndarray
    normal: np.ndarray
    axis_u: np.ndarray  # rectangle axes: (u, v, normal) is right-handed
    axis_v: np.ndarray
    half_size: np.ndarray  # half extents along u and v
    faces: np.ndarray  # polygon indices

    def corners(self):
        hu = self.axis_u * self.half_size[0]
        hv = self.axis_v * self.half_size[1]
        c = self.centre
        return np.array((c - hu - hv, c + hu - hv, c + hu + hv, c - hu + hv))


def surface_faces(positions, triangles, triangle_face, face_count=None):
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    triangles = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    triangle_face = np.asarray(triangle_face, dtype=np.int64).reshape(-1)
    if face_count is None:
        face_count = int(triangle_face.max()) + 1 if len(triangle_face) else 0
    a, b, c = (positions[triangles[:, i]] for i in range(3))
    cross = np.cross(b - a, c - a)
    tri_area = 0.5 * np.linalg.norm(cross, axis=1)
    tri_centre = (a + b + c) / 3.0
    area = np.bincount(triangle_face, tri_area, minlength=face_count)
    summed = np.stack([np.bincount(triangle_face, cross[:, i], minlength=face_count) for i in range(3)], axis=1)
    length = np.linalg.norm(summed, axis=1)
    normals = np.divide(summed, length[:, None], out=np.zeros_like(summed), where=length[:, None] > AREA_EPSILON)
    weighted = np.stack(
        [np.bincount(triangle_face, tri_centre[:, i] * tri_area, minlength=face_count) for i in range(3)], axis=1
    )
    centres = np.divide(weighted, area[:, None], out=np.zeros_like(weighted), where=area[:, None] > AREA_EPSILON)
    bad = ~np.isfinite(normals).all(axis=1) | ~np.isfinite(area)
    normals[bad] = 0.0
    area = np.where(bad | (length <= AREA_EPSILON), 0.0, area)
    return SurfaceFaces(positions, triangles, triangle_face, centres, normals, area)


def usable_faces(surface):
    return surface.areas > AREA_EPSILON


def curvature_frame(surface):
    """Unit vectors (e1, e2, axis): mean normal, curvature direction, axis.

    The area-weighted second moment of the normals has the cylinder axis as
    its weakest direction; the strongest spread is the curvature direction.
    """
    use = usable_faces(surface)
    n = surface.normals[use]
    w = surface.areas[use]
    moment = (n * w[:, None]).T @ n
    values, vectors = np.linalg.eigh(moment)
    mean = (n * w[:, None]).sum(axis=0)
    if np.linalg.norm(mean) > 1e-9:
        e1 = mean / np.linalg.norm(mean)
    else:
        e1 = vectors[:, 2]
    axis = vectors[:, 0]
    axis = axis - (axis @ e1) * e1
    if np.linalg.norm(axis) < 1e-9:
        axis = vectors[:, 1] - (vectors[:, 1] @ e1) * e1
    axis /= np.linalg.norm(axis)
    e2 = np.cross(axis, e1)
    return e1, e2, axis


def strip_parameter(surface):
    """Position of each face along the direction of curvature.

    The angle of the normal around the axis where the glass is curved; on
    flat glass, the centre's position along the longer in-plane extent.
    """
    e1, e2, axis = curvature_frame(surface)
    n = surface.normals
    angle = np.arctan2(n @ e2, n @ e1)
    use = usable_faces(surface)
    if np.ptp(angle[use]) > 1e-6:
        return angle
    centres = surface.centres
    along_e2 = centres @ e2
    along_axis = centres @ axis
    if np.ptp(along_axis[use]) > np.ptp(along_e2[use]):
        return along_axis
    return along_e2


def divide_strips(surface, count):
    """Facet index per face: `count` equal intervals of the strip parameter."""
    use = usable_faces(surface)
    s = strip_parameter(surface)
    lo, hi = s[use].min(), s[use].max()
    span = hi - lo
    if span <= 0 or count <= 1:
        index = np.zeros(surface.face_count, dtype=np.int64)
    else:
        index = np.floor((s - lo) / span * count).astype(np.int64)
        index = np.clip(index, 0, count - 1)
    return _compact(index, use)


def divide_clusters(surface, tolerance_deg):
    """Facet index per face: connected regions within tolerance of their seed.

    Seeds are taken largest face first (ties by index), so the result is
    deterministic; a face joins a region when its normal lies within the
    tolerance of the seed's normal.
    """
    use = usable_faces(surface)
    neighbours = face_adjacency(surface)
    cos_tol = np.cos(np.radians(tolerance_deg))
    index = np.full(surface.face_count, -1, dtype=np.int64)
    order = np.lexsort((np.arange(surface.face_count), -surface.areas))
    next_index = 0
    for seed in order:
        if index[seed] >= 0 or not use[seed]:
            continue
        seed_normal = surface.normals[seed]
        index[seed] = next_index
        queue = deque((seed,))
        while queue:
            face = queue.popleft()
            for other in neighbours[face]:
                if index[other] < 0 and use[other] and surface.normals[other] @ seed_normal >= cos_tol:
                    index[other] = next_index
                    queue.append(other)
        next_index += 1
    return _compact(index, use)


def face_adjacency(surface):
    """List of neighbouring polygon indices for every polygon (shared edges)."""
    tris = surface.triangles
    edges = np.concatenate((tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]))
    faces = np.tile(surface.triangle_face, 3)
    edges.sort(axis=1)
    key = edges[:, 0] * (len(surface.positions) + 1) + edges[:, 1]
    order = np.argsort(key, kind="stable")
    key, faces = key[order], faces[order]
    neighbours = [[] for _ in range(surface.face_count)]
    boundaries = np.flatnonzero(np.diff(key)) + 1
    for group in np.split(faces, boundaries):
        unique = np.unique(group)
        if len(unique) > 1:
            for f in unique:
                neighbours[f].extend(int(g) for g in unique if g != f)
    return neighbours


def _compact(index, use):
    """Renumber facets 0..k-1 in order of first appearance; unusable faces get -1."""
    index = np.where(use, index, -1)
    valid = index[index >= 0]
    _, first = np.unique(valid, return_index=True)
    ordered = valid[np.sort(first)]
    mapping = np.full(index.max() + 2 if len(valid) else 1, -1, dtype=np.int64)
    mapping[ordered] = np.arange(len(ordered))
    return np.where(index >= 0, mapping[np.maximum(index, 0)], -1)


def facet_normals(surface, facet_index):
    count = int(facet_index.max()) + 1
    use = facet_index >= 0
    weighted = surface.normals[use] * surface.areas[use, None]
    summed = np.stack([np.bincount(facet_index[use], weighted[:, i], minlength=count) for i in range(3)], axis=1)
    length = np.linalg.norm(summed, axis=1)
    return summed / np.maximum(length, 1e-300)[:, None]


def max_deviation_deg(surface, facet_index):
    """The largest angle between a face normal and its facet's plane normal."""
    use = facet_index >= 0
    normals = facet_normals(surface, facet_index)
    cos = np.einsum("ij,ij->i", surface.normals[use], normals[facet_index[use]])
    return float(np.degrees(np.arccos(np.clip(cos.min(), -1.0, 1.0)))) if use.any() else 0.0


# Glass modelled as a closed thin solid (front, back and edges in one mesh, as IFC and Revit export it): strips
# of the normal's angle put edge faces in a front pane (asked for 8 panes, a newcomer got 5, scoring 21.5 dB
# where the sheet alone scored 32.0), and the automatic count found none. Clusters keep them apart.
BOTH_WAYS = ("it is a closed solid (front, back and edges), and strips would mix its sides in one pane: use "
             "Division: Clusters, or keep one sheet of it (delete the back and edge faces)")
# A strip of a closed mesh whose faces turn further than this from its plane mixes its sides.
BOTH_WAYS_DEG = 60.0


def is_closed(surface):
    """Whether every edge of the surface's triangles is shared by exactly two of them (a solid's shell)."""
    tris = surface.triangles
    edges = np.sort(np.concatenate((tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]])), axis=1)
    _unique, counts = np.unique(edges, axis=0, return_counts=True)
    return bool(len(counts)) and bool((counts == 2).all())


def divide(surface, count=0, method="STRIPS", tolerance_deg=1.0, max_facets=MAX_FACETS):
    """Facet index per polygon. count 0 means automatic within the tolerance."""
    if not usable_faces(surface).any():
        raise FacetError("the mesh has no faces with area")
    if count < 0 or count > max_facets:
        raise FacetError(f"facet count must be 0 (automatic) or 1 to {max_facets}, not {count}")
    if method == "STRIPS":
        if count:
            index = divide_strips(surface, count)
            if max_deviation_deg(surface, index) > BOTH_WAYS_DEG and is_closed(surface):
                raise FacetError(BOTH_WAYS)
            return index
        for trial in range(1, max_facets + 1):
            index = divide_strips(surface, trial)
            if max_deviation_deg(surface, index) <= tolerance_deg:
                return index
        if is_closed(surface):
            raise FacetError(BOTH_WAYS)
        raise FacetError(f"more than {max_facets} facets would be needed for a tolerance of {tolerance_deg}°")
    if method == "CLUSTER":
        if not count:
            index = divide_clusters(surface, tolerance_deg)
            if index.max() + 1 > max_facets:
                raise FacetError(
                    f"{index.max() + 1} facets would be needed for a tolerance of {tolerance_deg}°; "
                    f"the maximum is {max_facets}"
                )
            return index
        return _clusters_for_count(surface, count)
    raise FacetError(f"unknown division method {method!r}")


def _clusters_for_count(surface, count):
    """The tightest region growing that yields at most `count` facets."""
    lo, hi = 0.0, 180.0
    best = divide_clusters(surface, hi)
    for _ in range(24):
        mid = 0.5 * (lo + hi)
        index = divide_clusters(surface, mid)
        if index.max() + 1 <= count:
            hi, best = mid, index
        else:
            lo = mid
    return best


def fit_facets(surface, facet_index):
    """A fitted Facet for every facet index, from the faces assigned to it."""
    count = int(facet_index.max()) + 1
    # Glass collapsed to no area (scaled to zero) fits facets of NaN, quietly:
    # no camera is made from them (projection.DegenerateView).
    with np.errstate(invalid="ignore", divide="ignore"):
        return _fit_facets(surface, facet_index, count)


def _fit_facets(surface, facet_index, count):
    normals = facet_normals(surface, facet_index)
    facets = []
    tri_facet = facet_index[surface.triangle_face]
    for f in range(count):
        faces = np.flatnonzero(facet_index == f)
        n = normals[f]
        weights = surface.areas[faces]
        centroid = (surface.centres[faces] * weights[:, None]).sum(axis=0) / weights.sum()
        verts = surface.positions[np.unique(surface.triangles[tri_facet == f])]
        u, v = _rectangle_axes(verts - centroid, n)
        local_u = (verts - centroid) @ u
        local_v = (verts - centroid) @ v
        mid_u = 0.5 * (local_u.max() + local_u.min())
        mid_v = 0.5 * (local_v.max() + local_v.min())
        half = np.array((0.5 * np.ptp(local_u), 0.5 * np.ptp(local_v)))
        half = np.maximum(half, 1e-6 * max(half.max(), 1e-6))
        facets.append(Facet(centroid + mid_u * u + mid_v * v, n, u, v, half, faces))
    return facets


def _rectangle_axes(offsets, normal):
    """In-plane axes (u, v) for a facet's bounding rectangle.

    The principal axes of the facet's vertices give a tight rectangle for
    slanted strips; when they are ambiguous (a square) the projection of world
    up (world +Y for horizontal facets) is used. v points upwards by preference.
    """
    up = np.array((0.0, 0.0, 1.0)) if abs(normal[2]) < 0.999 else np.array((0.0, 1.0, 0.0))
    flat = offsets - np.outer(offsets @ normal, normal)
    v = up - (up @ normal) * normal
    v /= np.linalg.norm(v)
    u = np.cross(v, normal)
    if len(flat) >= 3:
        coords = np.stack((flat @ u, flat @ v), axis=1)
        values, vectors = np.linalg.eigh(coords.T @ coords)
        if values[1] > 1.05 * values[0] + 1e-12:
            major = vectors[0, 1] * u + vectors[1, 1] * v
            minor = np.cross(normal, major)
            # Keep v as the more vertical of the two, and pointing up.
            v = major if abs(major @ up) >= abs(minor @ up) else minor
            if v @ up < 0 or (abs(v @ up) < 1e-9 and v @ np.array((1.0, 1.0, 1.0)) < 0):
                v = -v
            u = np.cross(v, normal)
    return u / np.linalg.norm(u), v / np.linalg.norm(v)
