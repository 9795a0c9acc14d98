"""The scene as the curvature correction's ray caster sees it.

Built from the evaluated depsgraph with the same exclusions as the FAST draw
(the glass set itself, the add-on's cameras), without the GPU, so it also
serves the engine fallback. Other glass is left out: it is drawn see-through,
so a reflected ray is taken to pass it.
"""

import numpy as np

from ..core.cast_rays import TriangleSurface
from ..core.ray_scene import RayTarget, world_bounds
from ..render.scene_batches import DRAWABLE_TYPES, MeshCache, mesh_arrays, reflected


class TriangleCache(MeshCache):
    """Object-space triangles per evaluated mesh, kept while its vertices do not change.

    with_surface: each mesh's core.cast_rays.TriangleSurface is kept too (Exact shades its cast rays' hits).
    """

    def __init__(self, with_surface=False):
        super().__init__()
        self.with_surface = with_surface
        self.boxes = {}  # ((mesh key, fingerprint), matrix bytes) -> world bounds, of the last collection's targets

    def triangles(self, evaluated_object):
        """((name, fingerprint), (T, 3, 3) triangles, surface or None), or (None, None, None) without faces."""
        name, fingerprint, built = self.get(evaluated_object,
                                            _mesh_surface if self.with_surface else _mesh_triangles)
        return ((name, fingerprint), *built) if fingerprint is not None else (None, None, None)


def _mesh_triangles(mesh):
    mesh.calc_loop_triangles()
    vertices = np.empty(len(mesh.loop_triangles) * 3, dtype=np.int64)
    mesh.loop_triangles.foreach_get("vertices", vertices)
    co = np.empty(len(mesh.vertices) * 3, dtype=np.float64)
    mesh.vertices.foreach_get("co", co)
    return co.reshape(-1, 3)[vertices].reshape(-1, 3, 3), None


def _mesh_surface(mesh):
    co, vertices, loops, material, normals, uv = mesh_arrays(mesh)
    triangles = co.astype(np.float64)[vertices].reshape(-1, 3, 3)
    return triangles, TriangleSurface(material.astype(np.int64), normals[loops].reshape(-1, 3, 3).astype(np.float64),
                                      uv[loops].reshape(-1, 3, 2).astype(np.float64))


def _target(cache, boxes, key, mesh_key, triangles, matrix, surface):
    """The RayTarget of one instance; its world bounds kept from the last collection while it stands still."""
    placed = matrix.tobytes()
    box = cache.boxes.get((mesh_key, placed))
    if box is None:
        box = world_bounds(triangles, matrix)
    boxes[(mesh_key, placed)] = box
    return RayTarget(key, mesh_key, triangles, matrix, placed + repr(mesh_key[1]).encode(), *box, surface=surface)


def collect_ray_targets(depsgraph, cache, skip_names, see_through, visibility=None):
    """RayTargets for every drawable instance reflections show (reflected), except skipped and see-through objects."""
    targets, seen, counts, boxes = [], set(), {}, {}
    for inst in depsgraph.object_instances:
        obj = inst.object
        if obj.type not in DRAWABLE_TYPES or not reflected(inst, visibility):
            continue
        original = obj.original if obj.original else obj
        name = original.name
        if name in skip_names or name in see_through:
            continue
        mesh_key, triangles, surface = cache.triangles(obj)
        if triangles is None:
            continue
        seen.add(mesh_key[0])
        matrix = np.array(inst.matrix_world, dtype=np.float64)
        occurrence = counts.get(name, 0)
        counts[name] = occurrence + 1
        targets.append(_target(cache, boxes, (name, occurrence), mesh_key, triangles, matrix, surface))
    cache.keep_only(seen)
    cache.boxes = boxes
    return targets


def targets_from_items(items, cache, see_through):
    """collect_ray_targets' RayTargets from the draw's own walk (DrawItems), or None if the cache lacks a mesh.

    Each instance the draw found, in its order, with its matrix and mesh as drawn: the same targets the
    depsgraph walk gives, without a second walk while no mesh changed (a changed mesh is built by that
    walk, so None sends the caller to it).
    """
    targets, seen, counts, boxes = [], set(), {}, {}
    for item in items:
        if item.owner in see_through:
            continue
        built = cache.cached(item.mesh_name, item.fingerprint)
        if built is None:
            return None
        seen.add(item.mesh_name)
        occurrence = counts.get(item.owner, 0)
        counts[item.owner] = occurrence + 1
        targets.append(_target(cache, boxes, (item.owner, occurrence), (item.mesh_name, item.fingerprint), built[0],
                               np.array(item.matrix, dtype=np.float64), built[1]))
    cache.keep_only(seen)
    cache.boxes = boxes
    return targets
