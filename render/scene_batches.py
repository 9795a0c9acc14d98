"""What the FAST draw mode draws: the evaluated scene as cached GPU batches.

Batches are cached per object and rebuilt only when that object's evaluated
mesh changes (a cheap fingerprint of its vertices), so an animation that only
moves objects reuses every batch.
"""

import math
from dataclasses import dataclass, field

import mathutils
import numpy as np
from gpu_extras.batch import batch_for_shader

from .. import compat
from . import shaders
from .surface_looks import SurfaceLook, surface_look

DRAWABLE_TYPES = {"MESH", "CURVE", "SURFACE", "FONT", "META", "CURVES"}


def vertex_fingerprint(mesh):
    """A cheap digest of a mesh's size and vertex positions: it changes when the mesh deforms."""
    count = len(mesh.vertices)
    co = np.empty(count * 3, dtype=np.float32)
    mesh.vertices.foreach_get("co", co)
    weights = np.arange(1, co.size + 1, dtype=np.float64) % 97.0
    return (count, len(mesh.polygons), len(mesh.loops), float(co.astype(np.float64) @ weights))


def mesh_arrays(mesh):
    mesh.calc_loop_triangles()
    tri_count = len(mesh.loop_triangles)
    loops = np.empty(tri_count * 3, dtype=np.int32)
    mesh.loop_triangles.foreach_get("loops", loops)
    verts = np.empty(tri_count * 3, dtype=np.int32)
    mesh.loop_triangles.foreach_get("vertices", verts)
    mat = np.empty(tri_count, dtype=np.int32)
    mesh.loop_triangles.foreach_get("material_index", mat)
    co = np.empty(len(mesh.vertices) * 3, dtype=np.float32)
    mesh.vertices.foreach_get("co", co)
    normals = compat.corner_normals(mesh).reshape(-1, 3)
    uv_layer = mesh.uv_layers.active
    for layer in mesh.uv_layers:
        if layer.active_render:
            uv_layer = layer
    if uv_layer is not None and len(uv_layer.data):
        uv = np.empty(len(mesh.loops) * 2, dtype=np.float32)
        uv_layer.data.foreach_get("uv", uv)
        uv = uv.reshape(-1, 2)
    else:
        uv = np.zeros((len(mesh.loops), 2), dtype=np.float32)
    return co.reshape(-1, 3), verts, loops, mat, normals, uv


class MeshCache:
    """Something built from each object's evaluated mesh, kept while its vertices do not change."""

    def __init__(self):
        self._entries = {}

    def clear(self):
        self._entries.clear()

    def __len__(self):
        return len(self._entries)

    def keep_only(self, keys):
        for key in [k for k in self._entries if k not in keys]:
            del self._entries[key]

    def cached(self, key, fingerprint):
        """What was built for the mesh under key, if built from a mesh of that fingerprint; else None."""
        entry = self._entries.get(key)
        return entry[1] if entry is not None and entry[0] == fingerprint else None

    def get(self, evaluated_object, build):
        """(key, fingerprint, build(mesh)) for the object; fingerprint None when it has no faces."""
        key = evaluated_object.original.name_full if evaluated_object.original else evaluated_object.name_full
        mesh = evaluated_object.data if evaluated_object.type == "MESH" else None
        owned = None
        if mesh is None:
            owned = evaluated_object.to_mesh()
            mesh = owned
        try:
            if mesh is None or len(mesh.polygons) == 0:
                return key, None, None
            fingerprint = vertex_fingerprint(mesh)
            entry = self._entries.get(key)
            if entry is None or entry[0] != fingerprint:
                entry = (fingerprint, build(mesh))
                self._entries[key] = entry
            return key, fingerprint, entry[1]
        finally:
            if owned is not None:
                evaluated_object.to_mesh_clear()


class BatchCache(MeshCache):
    """GPU batches per object, split by material slot."""

    def batches(self, evaluated_object, shader):
        """(batches per material slot, fingerprint of the mesh they came from, the cache's key of it)."""
        key, fingerprint, result = self.get(evaluated_object, lambda mesh: _mesh_batches(mesh, shader))
        return (result, fingerprint, key) if fingerprint is not None else ([], None, key)


def _mesh_batches(mesh, shader):
    co, verts, loops, mat, normals, uv = mesh_arrays(mesh)
    result = []
    for slot in np.unique(mat):
        pick = np.repeat(mat == slot, 3)
        batch = batch_for_shader(
            shader,
            "TRIS",
            {"pos": co[verts[pick]], "nor": normals[loops[pick]], "uv": uv[loops[pick]]},
        )
        result.append((int(slot), batch))
    return result


@dataclass
class DrawItem:
    batches: list  # (slot, batch)
    matrix: object  # mathutils.Matrix
    looks: list  # SurfaceLook per material slot
    alpha: float  # < 1 for other glass, drawn without recursion
    owner: str  # original object name, for exclusion and dirty tracking
    bounds: np.ndarray  # (8, 3) world-space bounding box corners
    fingerprint: tuple  # of the evaluated mesh, for dirty tracking
    mesh_name: str = ""  # the MeshCache key of its mesh (the original's full name)


@dataclass
class Lighting:
    ambient: tuple
    positions: list
    colors: list  # w: a spot's edge softness
    spots: list = field(default_factory=list)  # per light: shaders.NOT_A_SPOT, or a spot's way and cos half angle
    left_out: int = 0  # lights past shaders.MAX_LIGHTS, the weakest, not drawn


# An area light of power P emits from one side as a Lambertian surface does: P cos / pi along each way, four
# times a point light's P / (4 pi) along its axis (the best fit to Cycles of 3, 4 and 5: 29.4 dB, 256 samples).
AREA_FACTOR = 4.0


def _spot(light, matrix):
    """(light_spot, softness) of a spot light as Cycles shapes its cone: smoothstep((cos - cos half) * softness)."""
    way = (matrix.to_3x3() @ mathutils.Vector((0, 0, -1))).normalized()
    if light.type == "AREA":
        return (*way, shaders.AREA_W), 0.0
    if light.type != "SPOT":
        return shaders.NOT_A_SPOT, 0.0
    cos_half = math.cos(0.5 * light.spot_size)
    blend = max(float(light.spot_blend), 0.0)
    softness = 1.0 / max((1.0 - cos_half) * blend, 1e-6)
    return (*way, cos_half), softness


def _is_portal(light):
    cycles = getattr(light, "cycles", None)
    return bool(getattr(cycles, "is_portal", False) or getattr(light, "is_portal", False))


def scene_lighting(scene, depsgraph, visibility=None, ambient=None, world_sun=None):
    """The lights reflections show (reflected), up to shaders.MAX_LIGHTS of the strongest (suns first), converted
    to what a diffuse surface receives.

    Point, spot and area power P [W] gives a radiance of albedo * P / (4 pi^2 r^2)
    per unit cosine (a spot within its cone, as Cycles softens its edge; an area light AREA_FACTOR times it
    times the cosine from its axis, on its front only); a sun of strength S [W/m^2] gives
    albedo * S / pi; a uniform world colour C gives albedo * C (ambient: the world's colour, where the caller
    knows better, as a sky's mean). visibility: a render's (None: the viewport's). world_sun: the world's
    own sun (core.sky.split_sun's (direction, irradiance E): albedo * E / pi), drawn as a sun lamp is.
    """
    if ambient is None:
        ambient = world_color(scene)
    found = []
    for inst in depsgraph.object_instances:
        obj = inst.object
        if obj.type != "LIGHT" or not reflected(inst, visibility):
            continue
        light = obj.data
        if light.type == "AREA" and _is_portal(light):
            continue  # a portal guides Cycles' sampling of the world and emits nothing
        m = inst.matrix_world
        spot, softness = _spot(light, m)
        if light.type == "SUN":
            direction = (m.to_3x3() @ mathutils.Vector((0, 0, 1))).normalized()
            position, scale = (*direction, 0.0), light.energy / math.pi
        else:
            position, scale = (*m.translation, 1.0), light.energy / (4.0 * math.pi * math.pi)
            if light.type == "AREA":
                scale *= AREA_FACTOR
        color = tuple(c * scale for c in light.color)
        found.append((light.type == "SUN", max(color), position, color + (softness,), spot, obj.name))
    if world_sun is not None:
        direction, irradiance = world_sun
        found.append((True, float(max(irradiance)) / math.pi, (*map(float, direction), 0.0),
                      tuple(float(c) / math.pi for c in irradiance) + (0.0,), shaders.NOT_A_SPOT, ""))
    # Suns, then the most powerful: an interior's many lamps beyond the shader's count are its weakest. The
    # name settles ties, so that the lights kept do not change with the depsgraph's order.
    found.sort(key=lambda f: (not f[0], -f[1], f[5]))
    kept = found[:shaders.MAX_LIGHTS]
    return Lighting(ambient, [f[2] for f in kept], [f[3] for f in kept], [f[4] for f in kept],
                    len(found) - len(kept))


def world_background_node(world):
    """The Background node the world's output shows, or None."""
    if not compat.uses_nodes(world):
        return None
    for node in world.node_tree.nodes:
        if node.type == "OUTPUT_WORLD" and node.inputs["Surface"].is_linked:
            src = node.inputs["Surface"].links[0].from_node
            if src.type == "BACKGROUND":
                return src
    return None


def world_color(scene):
    lighting_world = scene.world
    if lighting_world is None:
        return (0.0, 0.0, 0.0)
    node = world_background_node(lighting_world)
    if node is not None:
        color = node.inputs["Color"].default_value
        strength = node.inputs["Strength"].default_value
        return tuple(c * strength for c in color[:3])
    return tuple(lighting_world.color)


def _world_bounds(obj, matrix):
    corners = np.array([tuple(c) for c in obj.bound_box], dtype=np.float64)
    m = np.array(matrix, dtype=np.float64)
    return corners @ m[:3, :3].T + m[:3, 3]


def reflected(inst, visibility=None):
    """Whether a depsgraph instance shows in reflections, as the viewport shows it or as a render does.

    visibility: the render's scene.visibility.RenderVisibility (None: the viewport's, which the depsgraph
    already holds but for an emitter or instancer whose own geometry it hides). A render leaves out the
    instances of an instancer it does not render, and whatever glossy rays do not see.
    """
    name = inst.object.name
    if not inst.is_instance:
        if visibility is None:
            return inst.show_self
        return (name not in visibility.hidden and name not in visibility.own_hidden
                and name not in visibility.glossy_hidden)
    if visibility is None:
        return True
    parent = inst.parent
    if parent is None:
        return name not in visibility.glossy_hidden
    # A collection instance renders its collection as the collection is rendered: not its members disabled
    # in renders. An instancer hidden from renders or from glossy rays hides its instances from them too.
    return (name not in visibility.glossy_hidden and parent.name not in visibility.hidden
            and parent.name not in visibility.glossy_hidden
            and name not in visibility.instanced_hidden.get(parent.name, ()))


def collect_draw_items(depsgraph, cache, shader, skip_names, glass_alpha, glass_looks=None, visibility=None):
    """Every drawable instance of the evaluated scene that reflections show (reflected), except skipped objects.

    glass_alpha maps other glass objects to the opacity they are drawn with,
    glass_looks (when given) to the SurfaceLook they are drawn with instead of their materials'.
    """
    glass_looks = glass_looks or {}
    # Each material's look, read once per call: reading one walks its nodes (about 25 us), and the objects
    # of a scene (a row of chairs, a thousand instances) share a few materials.
    looks_of = {}

    def look_of(material):
        key = material.name_full if material is not None else None
        look = looks_of.get(key)
        if look is None:
            look = looks_of[key] = surface_look(material)
        return look

    items = []
    for inst in depsgraph.object_instances:
        obj = inst.object
        # The name first (an evaluated object has its original's): a wall's thousand panels are skipped at once.
        name = obj.name
        if name in skip_names or obj.type not in DRAWABLE_TYPES or not reflected(inst, visibility):
            continue
        batches, fingerprint, mesh_name = cache.batches(obj, shader)
        if not batches:
            continue
        looks = ([glass_looks[name]] if name in glass_looks
                 else [look_of(slot.material) for slot in obj.material_slots] or [SurfaceLook()])
        matrix = inst.matrix_world.copy()
        items.append(DrawItem(batches, matrix, looks, glass_alpha.get(name, 1.0), name,
                              _world_bounds(obj, matrix), fingerprint, mesh_name))
    return items
