"""Reading the glass mesh into numpy, and writing facet indices and UVs back."""

import numpy as np

from ..core.facets import surface_faces

FACET_ATTRIBUTE = "facet_index"
UV_MAP = "ReflectionUV"


class GlassMesh:
    """World-space geometry of a glass object, ready for core/.

    Uses the evaluated mesh (modifiers, shape keys) when its topology matches
    the original, because UVs and attributes are written on the original mesh
    and must line up loop for loop. Otherwise the original mesh is used with
    the object's world matrix, and `uses_evaluated` is False.
    """

    def __init__(self, obj, depsgraph):
        original = obj.original if obj.original else obj
        evaluated = original.evaluated_get(depsgraph) if depsgraph else original
        mesh = evaluated.data if evaluated.type == "MESH" else None
        base = original.data
        self.uses_evaluated = (
            mesh is not None
            and len(mesh.vertices) == len(base.vertices)
            and len(mesh.polygons) == len(base.polygons)
            and len(mesh.loops) == len(base.loops)
        )
        source = mesh if self.uses_evaluated else base
        matrix = np.array(evaluated.matrix_world if self.uses_evaluated else original.matrix_world, dtype=np.float64)
        source.calc_loop_triangles()
        co = np.empty(len(source.vertices) * 3, dtype=np.float64)
        source.vertices.foreach_get("co", co)
        co = co.reshape(-1, 3) @ matrix[:3, :3].T + matrix[:3, 3]
        tri_count = len(source.loop_triangles)
        tris = np.empty(tri_count * 3, dtype=np.int64)
        source.loop_triangles.foreach_get("vertices", tris)
        tri_face = np.empty(tri_count, dtype=np.int64)
        source.loop_triangles.foreach_get("polygon_index", tri_face)
        loop_vertex = np.empty(len(source.loops), dtype=np.int64)
        source.loops.foreach_get("vertex_index", loop_vertex)
        loop_start = np.empty(len(source.polygons), dtype=np.int64)
        source.polygons.foreach_get("loop_start", loop_start)
        loop_total = np.empty(len(source.polygons), dtype=np.int64)
        source.polygons.foreach_get("loop_total", loop_total)
        # A negative determinant (mirror scale) flips winding: keep normals outward.
        if np.linalg.det(matrix[:3, :3]) < 0:
            tris = tris.reshape(-1, 3)[:, ::-1].ravel()
        self.matrix_world = matrix
        self.surface = surface_faces(co, tris.reshape(-1, 3), tri_face, len(base.polygons))
        self.loop_positions = co[loop_vertex]
        self.loop_face = np.repeat(np.arange(len(loop_start)), loop_total)
        finite = np.isfinite(co).all()
        self.is_finite = bool(finite)


def read_facet_index(mesh):
    attr = mesh.attributes.get(FACET_ATTRIBUTE)
    if attr is None or attr.domain != "FACE" or attr.data_type != "INT":
        return None
    values = np.empty(len(mesh.polygons), dtype=np.int64)
    data = np.empty(len(mesh.polygons), dtype=np.int32)
    attr.data.foreach_get("value", data)
    values[:] = data
    # Edits that remove faces can leave a facet with none (or no faces at all):
    # then the attribute no longer describes the facets, as when it is missing.
    if len(values) == 0 or values.min() < 0 or len(np.unique(values)) != values.max() + 1:
        return None
    return values


def write_facet_index(mesh, facet_index):
    attr = mesh.attributes.get(FACET_ATTRIBUTE)
    if attr is None:
        attr = mesh.attributes.new(FACET_ATTRIBUTE, "INT", "FACE")
    attr.data.foreach_set("value", np.asarray(facet_index, dtype=np.int32))


def ensure_uv_map(mesh):
    """The ReflectionUV map; returns (layer, created)."""
    layer = mesh.uv_layers.get(UV_MAP)
    if layer is not None:
        return layer, False
    return mesh.uv_layers.new(name=UV_MAP, do_init=False), True


def write_uvs(mesh, loop_uv):
    layer = mesh.uv_layers.get(UV_MAP)
    if layer is None:
        return False
    layer.data.foreach_set("uv", np.asarray(loop_uv, dtype=np.float32).ravel())
    mesh.update()
    return True


def mesh_fingerprint(mesh):
    """Everything clear() must restore, as comparable Python values."""
    def grab(collection, attr, width, dtype=np.float64):
        out = np.empty(len(collection) * width, dtype=dtype)
        collection.foreach_get(attr, out)
        return out.tobytes()

    attributes = sorted((a.name, a.domain, a.data_type) for a in mesh.attributes)
    return {
        "vertices": grab(mesh.vertices, "co", 3, np.float32),
        "loops": grab(mesh.loops, "vertex_index", 1, np.int32),
        "polygons": grab(mesh.polygons, "loop_start", 1, np.int32),
        "materials": [m.name if m else None for m in mesh.materials],
        "attributes": attributes,
        "uv_maps": [
            (uv.name, uv.active, uv.active_render, grab(uv.data, "uv", 2, np.float32)) for uv in mesh.uv_layers
        ],
    }
