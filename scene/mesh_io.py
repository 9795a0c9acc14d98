"""Reading the glass mesh into numpy, and writing facet indices and UVs back."""

import numpy as np

from .. import compat
from ..core.facets import surface_faces
from ..core.matrices import to_array
from .runtime import RUNTIME

FACET_ATTRIBUTE = "facet_index"
UV_MAP = "ReflectionUV"
CACHED_LOOPS = 65536  # glass up to this many face corners keeps its last read (GlassMesh)


class MeshInputs:
    """What a GlassMesh is computed from, read as stored (float32, int32: foreach_get's fastest case).

    key says whether anything changed since the last read (None: not
    cached). Reading these is all an update costs for glass that did not
    change, so each property is read once and nothing more is read.
    """

    __slots__ = ("name", "uses_evaluated", "source", "world", "counts", "co", "loop_vertex", "normals", "key")


def read_inputs(obj, depsgraph, with_normals=False):
    """The MeshInputs of a glass object: the evaluated mesh where its topology matches the original."""
    original = obj.original if obj.original else obj
    evaluated = original.evaluated_get(depsgraph) if depsgraph else original
    base = original.data
    base_vertices, base_loops, base_polygons = base.vertices, base.loops, base.polygons
    counts = (len(base_vertices), len(base_loops), len(base_polygons))
    found = MeshInputs()
    found.name = original.name
    found.uses_evaluated = False
    if evaluated.type == "MESH":
        mesh = evaluated.data
        vertices, loops, polygons = mesh.vertices, mesh.loops, mesh.polygons
        found.uses_evaluated = (len(vertices), len(loops), len(polygons)) == counts
    if found.uses_evaluated:
        found.source, world = mesh, evaluated.matrix_world
    else:
        found.source, world = base, original.matrix_world
        vertices, loops, polygons = base_vertices, base_loops, base_polygons
    found.world, found.counts = world, counts
    co = found.co = np.empty(counts[0] * 3, dtype=np.float32)
    vertices.foreach_get("co", co)
    loop_vertex = found.loop_vertex = np.empty(counts[1], dtype=np.int32)
    loops.foreach_get("vertex_index", loop_vertex)
    # Corner normals follow more than the corners (shading flags, sharp edges, custom
    # normals, Smooth by Angle): glass that needs them has them read, and in its key.
    found.normals = compat.corner_normals(found.source) if with_normals else None
    # While the key is the same as last time (most glass between most frames),
    # the last result is reused. Very large glass is always read: the cache would hold it twice.
    found.key = None
    if counts[1] <= CACHED_LOOPS:
        # The corners per face too: the corners alone do not say where one face ends.
        loop_total = np.empty(counts[2], dtype=np.int32)
        polygons.foreach_get("loop_total", loop_total)
        # A frozen copy of the matrix, not its hash: float hashes collide (-1.0 and -2.0 alike).
        # Compared, it counts entries within a float32 step as equal, far below what a pane shows.
        found.key = (found.uses_evaluated, counts, world.copy().freeze(), co.tobytes(), loop_vertex.tobytes(),
                     loop_total.tobytes(), None if found.normals is None else found.normals.tobytes())
    return found


class GlassMesh:
    """World-space geometry of a glass object, ready for core/.

    Uses the evaluated mesh (modifiers, shape keys) when its topology matches
    the original, because UVs and attributes are written on the original mesh
    and must line up loop for loop. Otherwise the original mesh is used with
    the object's world matrix, and `uses_evaluated` is False.
    inputs: its MeshInputs (read_inputs), where the caller has read them.
    """

    def __init__(self, obj, depsgraph, with_normals=False, inputs=None):
        found = read_inputs(obj, depsgraph, with_normals) if inputs is None else inputs
        self.uses_evaluated = found.uses_evaluated
        self.key = found.key
        if self.key is not None:
            cached = RUNTIME.meshes.get(found.name)
            if cached is not None and cached[0] == self.key:
                self.__dict__.update(cached[1])
                return
        source = found.source
        matrix = to_array(found.world)
        loop_vertex = found.loop_vertex.astype(np.int64)
        source.calc_loop_triangles()
        co = found.co.astype(np.float64).reshape(-1, 3) @ matrix[:3, :3].T + matrix[:3, 3]
        tri_count = len(source.loop_triangles)
        tris = np.empty(tri_count * 3, dtype=np.int64)
        source.loop_triangles.foreach_get("vertices", tris)
        tri_face = np.empty(tri_count, dtype=np.int64)
        source.loop_triangles.foreach_get("polygon_index", tri_face)
        # The triangles by corner: the Exact pass draws the glass at its texture coordinates.
        self.loop_tris = np.empty(tri_count * 3, dtype=np.int32)
        source.loop_triangles.foreach_get("loops", self.loop_tris)
        loop_start = np.empty(len(source.polygons), dtype=np.int64)
        source.polygons.foreach_get("loop_start", loop_start)
        loop_total = np.empty(len(source.polygons), dtype=np.int64)
        source.polygons.foreach_get("loop_total", loop_total)
        # A negative determinant (mirror scale) flips winding: keep normals outward.
        if np.linalg.det(matrix[:3, :3]) < 0:
            tris = tris.reshape(-1, 3)[:, ::-1].ravel()
        self.matrix_world = matrix
        self.surface = surface_faces(co, tris.reshape(-1, 3), tri_face, found.counts[2])
        self.loop_positions = co[loop_vertex]
        self.loop_face = np.repeat(np.arange(len(loop_start)), loop_total)
        # Corner normals, as shading sees them: smooth where the mesh is smooth,
        # the face's own where it is flat. World space, through the normal matrix.
        self.loop_normals = None
        if found.normals is not None:
            normals = found.normals.reshape(-1, 3).astype(np.float64)
            try:
                normal_matrix = np.linalg.inv(matrix[:3, :3]).T
            except np.linalg.LinAlgError:
                normal_matrix = np.zeros((3, 3))  # a flattened object: no usable normals
            world = normals @ normal_matrix.T
            length = np.linalg.norm(world, axis=1, keepdims=True)
            self.loop_normals = np.divide(world, length, out=np.zeros_like(world), where=length > 1e-12)
        finite = np.isfinite(co).all()
        self.is_finite = bool(finite)
        if self.key is not None:
            RUNTIME.meshes[found.name] = (self.key, dict(self.__dict__))


def read_facet_index(mesh):
    """(the attribute's bytes, the checked facet index of each face, facet count).

    The index is None where it no longer describes the facets; the bytes are
    None without the attribute.
    """
    attr = mesh.attributes.get(FACET_ATTRIBUTE)
    if attr is None or attr.domain != "FACE" or attr.data_type != "INT":
        return None, None, 0
    count = len(mesh.polygons)
    data = np.empty(count, dtype=np.int32)
    attr.data.foreach_get("value", data)
    raw = data.tobytes()
    # Checked once per content: walls of many panels read this for every panel, every update.
    cached = RUNTIME.facet_indices.get(mesh.name)
    if cached is not None and cached[0] == raw:
        return cached
    result = (raw, *_checked_facet_index(data, count))
    RUNTIME.facet_indices[mesh.name] = result
    return result


def _checked_facet_index(data, count):
    """(facet index as int64, facet count), or (None, 0)."""
    # -1 marks faces in no facet (zero-area faces, see core.facets.divide).
    # Edits that remove faces can leave a facet with none (or no faces at all):
    # then the attribute no longer describes the facets, as when it is missing.
    # (A facet has a face, so no index reaches the face count.)
    if count == 0:
        return None, 0
    lowest, highest = int(data.min()), int(data.max())
    if lowest < -1 or highest < 0 or highest >= count:
        return None, 0
    assigned = data[data >= 0] if lowest < 0 else data
    if not np.bincount(assigned).all():
        return None, 0
    return data.astype(np.int64), highest + 1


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
