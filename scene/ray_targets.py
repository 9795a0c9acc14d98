"""The scene as the curvature correction's ray caster sees it.

Built from the evaluated depsgraph with the same exclusions as the FAST draw
(the glass set itself, the add-on's cameras), without the GPU, so it also
serves the engine fallback. Other glass is left out: it is drawn see-through,
so a reflected ray is taken to pass it.
"""

import numpy as np

from ..core.correction import RayTarget
from ..render.scene_batches import DRAWABLE_TYPES, vertex_fingerprint


class TriangleCache:
    """Object-space triangles per evaluated mesh, kept while its vertices do not change."""

    def __init__(self):
        self._entries = {}

    def clear(self):
        self._entries.clear()

    def __len__(self):
        return len(self._entries)

    def triangles(self, evaluated_object):
        name = evaluated_object.original.name_full if evaluated_object.original else evaluated_object.name_full
        owned = None
        mesh = evaluated_object.data if evaluated_object.type == "MESH" else None
        if mesh is None:
            owned = mesh = evaluated_object.to_mesh()
        try:
            if mesh is None or len(mesh.polygons) == 0:
                return None, None
            fingerprint = vertex_fingerprint(mesh)
            entry = self._entries.get(name)
            if entry is None or entry[0] != fingerprint:
                mesh.calc_loop_triangles()
                vertices = np.empty(len(mesh.loop_triangles) * 3, dtype=np.int64)
                mesh.loop_triangles.foreach_get("vertices", vertices)
                co = np.empty(len(mesh.vertices) * 3, dtype=np.float64)
                mesh.vertices.foreach_get("co", co)
                entry = (fingerprint, co.reshape(-1, 3)[vertices].reshape(-1, 3, 3))
                self._entries[name] = entry
            return (name, entry[0]), entry[1]
        finally:
            if owned is not None:
                evaluated_object.to_mesh_clear()

    def keep_only(self, names):
        for name in [n for n in self._entries if n not in names]:
            del self._entries[name]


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
        mesh_key, triangles = cache.triangles(obj)
        if triangles is None:
            continue
        seen.add(mesh_key[0])
        matrix = np.array(inst.matrix_world, dtype=np.float64)
        occurrence = counts.get(name, 0)
        counts[name] = occurrence + 1
        state = matrix.tobytes() + repr(mesh_key[1]).encode()
        targets.append(RayTarget((name, occurrence), mesh_key, triangles, matrix, state))
    cache.keep_only(seen)
    return targets
