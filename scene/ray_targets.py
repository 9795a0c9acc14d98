"""The scene as the curvature correction's ray caster sees it.

Built from the evaluated depsgraph with the same exclusions as the FAST draw
(the glass set itself, the add-on's cameras), without the GPU, so it also
serves the engine fallback. Other glass is left out: it is drawn see-through,
so a reflected ray is taken to pass it.
"""

import numpy as np

from ..core.cast_rays import TriangleSurface
from ..core.ray_scene import RayTarget
from ..render.scene_batches import DRAWABLE_TYPES, MeshCache, mesh_arrays


class TriangleCache(MeshCache):
    """Object-space triangles per evaluated mesh, kept while its vertices do not change.

    with_surface: each mesh's core.cast_rays.TriangleSurface is kept too (Exact shades its cast rays' hits).
    """

    def __init__(self, with_surface=False):
        super().__init__()
        self.with_surface = with_surface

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


def collect_ray_targets(depsgraph, cache, skip_names, see_through):
    """RayTargets for every drawable instance, except skipped and see-through objects."""
    targets, seen, counts = [], set(), {}
    for inst in depsgraph.object_instances:
        obj = inst.object
        if obj.type not in DRAWABLE_TYPES:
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
        state = matrix.tobytes() + repr(mesh_key[1]).encode()
        targets.append(RayTarget((name, occurrence), mesh_key, triangles, matrix, state, surface=surface))
    cache.keep_only(seen)
    return targets
