"""The scene as reflected rays see it: one BVH per mesh (mathutils), instances placed by their matrices.

scene/ray_targets.py reads the drawn objects into RayTargets; the curvature
correction (core/correction.py) casts its corner rays through RayScene.cast.
"""

from dataclasses import dataclass

import numpy as np
from mathutils import Vector
from mathutils.bvhtree import BVHTree

from .correction import START_OFFSET, segments_meet_box
from .projection import affine_inverse


@dataclass
class RayTarget:
    """One drawn object instance, as the ray caster sees it."""

    key: tuple  # identifies the instance across updates
    mesh_key: tuple  # identifies the mesh data (the BVH is cached by it)
    triangles: np.ndarray  # (T, 3, 3) in object space
    matrix: np.ndarray  # 4x4 object to world
    state: bytes  # changes when the instance moves, deforms or changes look
    box_min: np.ndarray = None  # world-space bounds
    box_max: np.ndarray = None
    surface: object = None  # core.cast_rays.TriangleSurface of the triangles, for shading hits

    def __post_init__(self):
        if self.box_min is None:
            self.box_min, self.box_max = world_bounds(self.triangles, self.matrix)


def world_bounds(triangles, matrix):
    """World (min, max) of (T, 3, 3) object-space triangles placed by a 4x4 matrix (zeros without any)."""
    world = triangles.reshape(-1, 3) @ matrix[:3, :3].T + matrix[:3, 3]
    return (world.min(axis=0), world.max(axis=0)) if len(world) else (np.zeros(3), np.zeros(3))


@dataclass
class RayHits:
    points: np.ndarray  # (R, 3): hit points, or far points for misses
    distance: np.ndarray  # (R,): along the ray, far for misses
    hit: np.ndarray  # (R,) bool
    target: np.ndarray  # (R,) index into the targets, -1 for misses
    triangle: np.ndarray = None  # (R,) index into the target's triangles, -1 for misses


def build_bvh(triangles):
    flat = np.asarray(triangles, dtype=np.float64).reshape(-1, 3)
    polygons = np.arange(len(flat)).reshape(-1, 3)
    return BVHTree.FromPolygons(flat.tolist(), polygons.tolist(), all_triangles=True)


def world_triangles(target):
    m = target.matrix
    return target.triangles.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3]


class RayScene:
    """The scene's triangles for ray casts.

    What stood still since the last update is cast against one world-space
    BVH, rebuilt only when that set changes; what moved (the falling apple)
    is cast against its own object-space BVH, cached per mesh, with the rays
    moved into object space. So an animation rebuilds nothing per frame.
    cache persists between updates (a plain dict). world_space: what moved
    is cast in world space too (its tree built for each cast), so a ray
    meets what it would meet were nothing moving, to the last bit: Exact's
    kept casts must match fresh ones.
    """

    def __init__(self, targets, cache=None, world_space=False):
        self.targets = list(targets)
        self.world_space = world_space
        self.cache = {} if cache is None else cache
        before = self.cache.get("states", {})
        now = {t.key: t.state for t in self.targets}
        self.moving = [i for i, t in enumerate(self.targets) if t.key in before and before[t.key] != t.state]
        moving = set(self.moving)
        still = [i for i in range(len(self.targets)) if i not in moving and len(self.targets[i].triangles)]
        signature = tuple((self.targets[i].key, self.targets[i].state) for i in still)
        entry = self.cache.get("still")
        if entry is None or entry[0] != signature:
            if still:
                triangles = np.concatenate([world_triangles(self.targets[i]).reshape(-1, 3, 3) for i in still])
                sizes = [len(self.targets[i].triangles) for i in still]
                owner = np.repeat(np.array(still), sizes)
                local = np.arange(len(owner)) - np.repeat(np.cumsum([0] + sizes[:-1]), sizes)
                entry = (signature, build_bvh(triangles), owner, local)
            else:
                entry = (signature, None, None, None)
            self.cache["still"] = entry
            self.rebuilt = True
        else:
            self.rebuilt = False
        self.still_tree, self.still_owner, self.still_local = entry[1], entry[2], entry[3]
        self.cache["states"] = now
        # Object-space trees of meshes that went or deformed are stale.
        used = {self.targets[i].mesh_key for i in self.moving}
        for key in [k for k in self.cache if isinstance(k, tuple) and k not in used]:
            del self.cache[key]

    def _object_tree(self, target):
        tree = self.cache.get(target.mesh_key)
        if tree is None:
            tree = build_bvh(target.triangles)
            self.cache[target.mesh_key] = tree
        return tree

    def cast(self, origins, directions, far):
        """Nearest hit of each ray within far; misses get the point at far."""
        origins = np.asarray(origins, dtype=np.float64)
        directions = np.asarray(directions, dtype=np.float64)
        count = len(origins)
        best = np.full(count, float(far))
        which = np.full(count, -1, dtype=np.int64)
        triangle = np.full(count, -1, dtype=np.int64)
        # Each ray's own offset (not the batch's): a ray cast again alone must meet what it met among others.
        scale = np.maximum(np.abs(origins).max(axis=1), 1.0) if count else np.ones(0)
        start = origins + directions * (START_OFFSET * scale)[:, None]
        length = np.linalg.norm(directions, axis=1)
        if self.still_tree is not None:
            index, distance = _cast_world(self.still_tree, start, directions, best, length, scale)
            met = index >= 0
            which[met] = self.still_owner[index[met]]
            triangle[met] = self.still_local[index[met]]
        for target_index in self.moving:
            target = self.targets[target_index]
            if not len(target.triangles):
                continue
            candidates = np.nonzero(segments_meet_box(start, directions, best, target.box_min, target.box_max))[0]
            if not len(candidates):
                continue
            inverse = None if self.world_space else affine_inverse(target.matrix)
            if inverse is None:
                # In world space (asked for, or a flattened object with no object space): its world triangles,
                # cast as the still ones are, so a ray meets it exactly where it would among them.
                tree = build_bvh(world_triangles(target).reshape(-1, 3, 3))
                picked = best[candidates]
                index, _distance = _cast_world(tree, start[candidates], directions[candidates], picked,
                                               length[candidates], scale[candidates])
                met = index >= 0
                best[candidates] = picked
                which[candidates[met]] = target_index
                triangle[candidates[met]] = index[met]
                continue
            tree, matrix = self._object_tree(target), target.matrix
            local_origin = start[candidates] @ inverse[:3, :3].T + inverse[:3, 3]
            local_direction = directions[candidates] @ inverse[:3, :3].T
            for ray, o, d in zip(candidates, local_origin, local_direction):
                location, _normal, index, _distance = tree.ray_cast(Vector(o), Vector(d))
                if location is None:
                    continue
                world = matrix[:3, :3] @ np.array(location) + matrix[:3, 3]
                distance = float((world - origins[ray]) @ directions[ray])
                if 0.0 < distance < best[ray]:
                    best[ray] = distance
                    which[ray] = target_index
                    triangle[ray] = index
        points = origins + directions * best[:, None]
        return RayHits(points, best, which >= 0, which, triangle)


def _cast_world(tree, start, directions, best, length, scale):
    """Cast rays (from start, offset along them) against a world-space tree, nearer than best (updated in place).

    Returns (triangle index in the tree or -1, distance) per ray, -1 where nothing nearer was met.
    One call per ray through map, plain lists in and out: a Python loop body (or a numpy value) per ray
    costs more than the cast itself.
    """
    count = len(start)
    found = list(map(tree.ray_cast, start.tolist(), directions.tolist(), best.tolist()))
    index = np.fromiter((-1 if f[0] is None else f[2] for f in found), dtype=np.int64, count=count)
    along = np.fromiter((0.0 if f[0] is None else f[3] for f in found), dtype=np.float64, count=count)
    # (hit - origin) . direction: the cast ran from start, offset along the ray.
    distance = along * length + START_OFFSET * scale * length * length
    met = (index >= 0) & (distance > 0.0) & (distance < best)
    best[met] = distance[met]
    return np.where(met, index, -1), distance
