"""Shared helpers for the sample scene builders.

Only the bpy data API (plus mathutils/math) is used, so the builders behave
the same in Blender 4.2, 4.5 and 5.x and do not depend on the UI context or
on any file on disk.
"""

import math

import bpy
from mathutils import Vector


# ---------------------------------------------------------------------------
# Scene / collection helpers
# ---------------------------------------------------------------------------

def resolve_scene(scene):
    return bpy.context.scene if scene is None else scene


def setup_scene(scene, frame_end, fps=24, resolution=(320, 240)):
    """Metric units, frame range, fps and render resolution (engine untouched)."""
    scene.unit_settings.system = 'METRIC'
    scene.unit_settings.scale_length = 1.0
    scene.unit_settings.length_unit = 'METERS'
    scene.render.fps = fps
    scene.render.fps_base = 1.0
    scene.frame_start = 1
    scene.frame_end = frame_end
    scene.frame_current = 1
    scene.render.resolution_x = resolution[0]
    scene.render.resolution_y = resolution[1]
    scene.render.resolution_percentage = 100


def new_collection(scene, name):
    coll = bpy.data.collections.new(name)
    scene.collection.children.link(coll)
    return coll


# ---------------------------------------------------------------------------
# Mesh helpers
# ---------------------------------------------------------------------------

class MeshData:
    """Accumulates vertices, faces and per-corner UVs for one mesh."""

    def __init__(self):
        self.verts = []
        self.faces = []
        self.uvs = []  # one (u, v) per face corner, in face order

    def add_face(self, coords, uvs):
        """Add one polygon given as explicit corner coordinates."""
        start = len(self.verts)
        self.verts.extend(tuple(float(c) for c in co) for co in coords)
        self.faces.append(tuple(range(start, start + len(coords))))
        self.uvs.extend((float(u), float(v)) for u, v in uvs)

    def add_indexed(self, verts, faces, uvs):
        """Add shared-vertex geometry: faces index into ``verts``."""
        start = len(self.verts)
        self.verts.extend(tuple(float(c) for c in co) for co in verts)
        self.faces.extend(tuple(start + i for i in f) for f in faces)
        self.uvs.extend((float(u), float(v)) for u, v in uvs)

    def merge(self, other):
        self.add_indexed(other.verts, other.faces, other.uvs)

    @property
    def polygon_count(self):
        return len(self.faces)


def grid(origin, axis_u, axis_v, us, vs, skip=None):
    """Planar grid of quads.

    ``origin`` + ``u * axis_u`` + ``v * axis_v`` for every breakpoint u in
    ``us`` and v in ``vs``.  The face normal is ``axis_u x axis_v``.  UVs run
    0..1 over the full grid.  ``skip(i, j)`` may drop cells (e.g. a window).
    """
    origin = Vector(origin)
    axis_u = Vector(axis_u)
    axis_v = Vector(axis_v)
    md = MeshData()
    u0, u1 = us[0], us[-1]
    v0, v1 = vs[0], vs[-1]
    nu = len(us)
    verts = []
    for v in vs:
        for u in us:
            verts.append(origin + axis_u * u + axis_v * v)
    faces = []
    uvs = []
    for j in range(len(vs) - 1):
        for i in range(nu - 1):
            if skip is not None and skip(i, j):
                continue
            corners = ((i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1))
            faces.append(tuple(b * nu + a for a, b in corners))
            for a, b in corners:
                uvs.append(((us[a] - u0) / (u1 - u0), (vs[b] - v0) / (v1 - v0)))
    md.add_indexed(verts, faces, uvs)
    return md


def breakpoints(segments):
    """Concatenate ``[(start, end, cells), ...]`` into a sorted breakpoint list."""
    out = []
    for start, end, cells in segments:
        for k in range(cells + 1):
            value = start + (end - start) * k / cells
            if not out or abs(value - out[-1]) > 1e-12:
                out.append(value)
    return out


def box(center, size, rotation_z=0.0):
    """Axis-aligned (optionally rotated about Z) box with outward normals."""
    cx, cy, cz = center
    hx, hy, hz = (s * 0.5 for s in size)
    c, s = math.cos(rotation_z), math.sin(rotation_z)

    def p(x, y, z):
        return (cx + c * x - s * y, cy + s * x + c * y, cz + z)

    md = MeshData()
    # (corner list, uv extents) for each side; corners counter-clockwise seen
    # from outside.
    sides = (
        ((-hx, -hy, -hz), (-hx, hy, -hz), (hx, hy, -hz), (hx, -hy, -hz)),  # -Z
        ((-hx, -hy, hz), (hx, -hy, hz), (hx, hy, hz), (-hx, hy, hz)),      # +Z
        ((-hx, -hy, -hz), (hx, -hy, -hz), (hx, -hy, hz), (-hx, -hy, hz)),  # -Y
        ((hx, hy, -hz), (-hx, hy, -hz), (-hx, hy, hz), (hx, hy, hz)),      # +Y
        ((-hx, hy, -hz), (-hx, -hy, -hz), (-hx, -hy, hz), (-hx, hy, hz)),  # -X
        ((hx, -hy, -hz), (hx, hy, -hz), (hx, hy, hz), (hx, -hy, hz)),      # +X
    )
    quad_uv = ((0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0))
    for corners in sides:
        md.add_face([p(*co) for co in corners], quad_uv)
    return md


def uv_sphere(radius, segments=16, rings=12):
    """UV sphere centred at the origin: segments * rings polygons."""
    md = MeshData()
    verts = [(0.0, 0.0, -radius)]
    for r in range(1, rings):
        phi = -math.pi / 2 + math.pi * r / rings
        for s in range(segments):
            theta = 2 * math.pi * s / segments
            verts.append((radius * math.cos(phi) * math.cos(theta),
                          radius * math.cos(phi) * math.sin(theta),
                          radius * math.sin(phi)))
    verts.append((0.0, 0.0, radius))
    top = len(verts) - 1

    def ring_vertex(r, s):  # r in 1..rings-1
        return 1 + (r - 1) * segments + (s % segments)

    faces, uvs = [], []
    for s in range(segments):
        u0, u1 = s / segments, (s + 1) / segments
        faces.append((0, ring_vertex(1, s + 1), ring_vertex(1, s)))
        uvs += [((u0 + u1) / 2, 0.0), (u1, 1 / rings), (u0, 1 / rings)]
    for r in range(1, rings - 1):
        v0, v1 = r / rings, (r + 1) / rings
        for s in range(segments):
            u0, u1 = s / segments, (s + 1) / segments
            faces.append((ring_vertex(r, s), ring_vertex(r, s + 1),
                          ring_vertex(r + 1, s + 1), ring_vertex(r + 1, s)))
            uvs += [(u0, v0), (u1, v0), (u1, v1), (u0, v1)]
    for s in range(segments):
        u0, u1 = s / segments, (s + 1) / segments
        v = (rings - 1) / rings
        faces.append((ring_vertex(rings - 1, s), ring_vertex(rings - 1, s + 1), top))
        uvs += [(u0, v), (u1, v), ((u0 + u1) / 2, 1.0)]
    md.add_indexed(verts, faces, uvs)
    return md


def cone(base_center, radius_bottom, radius_top, height, segments=12):
    """Closed cone / cylinder along +Z (radius_top=0 gives a pointed cone)."""
    bx, by, bz = base_center
    md = MeshData()
    ring = [(math.cos(2 * math.pi * k / segments), math.sin(2 * math.pi * k / segments))
            for k in range(segments)]
    bottom = [(bx + radius_bottom * c, by + radius_bottom * s, bz) for c, s in ring]
    for k in range(segments):
        k1 = (k + 1) % segments
        u0, u1 = k / segments, (k + 1) / segments
        if radius_top > 0.0:
            t0 = (bx + radius_top * ring[k][0], by + radius_top * ring[k][1], bz + height)
            t1 = (bx + radius_top * ring[k1][0], by + radius_top * ring[k1][1], bz + height)
            md.add_face([bottom[k], bottom[k1], t1, t0],
                        [(u0, 0), (u1, 0), (u1, 1), (u0, 1)])
        else:
            md.add_face([bottom[k], bottom[k1], (bx, by, bz + height)],
                        [(u0, 0), (u1, 0), ((u0 + u1) / 2, 1)])
    cap_uv = [(0.5 + 0.5 * c, 0.5 + 0.5 * s) for c, s in ring]
    md.add_face(list(reversed(bottom)), list(reversed(cap_uv)))
    if radius_top > 0.0:
        md.add_face([(bx + radius_top * c, by + radius_top * s, bz + height) for c, s in ring],
                    cap_uv)
    return md


def mesh_object(name, md, collection, material=None, location=(0.0, 0.0, 0.0),
                smooth=False):
    """Create a mesh object (with a "UVMap" layer) from a MeshData."""
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(md.verts, [], md.faces)
    uv_layer = mesh.uv_layers.new(name="UVMap")
    flat = [c for uv in md.uvs for c in uv]
    if len(flat) != 2 * len(mesh.loops):
        raise RuntimeError(f"UV count mismatch for {name!r}")
    uv_layer.data.foreach_set("uv", flat)
    mesh.polygons.foreach_set("use_smooth", [smooth] * len(mesh.polygons))
    if material is not None:
        mesh.materials.append(material)
    mesh.update()
    obj = bpy.data.objects.new(name, mesh)
    obj.location = location
    collection.objects.link(obj)
    return obj


# ---------------------------------------------------------------------------
# Materials / world
# ---------------------------------------------------------------------------

def _node_tree(idblock):
    if idblock.node_tree is None:
        idblock.use_nodes = True
    tree = idblock.node_tree
    tree.nodes.clear()
    return tree


def grid_image(name, kind='UV_GRID', size=256):
    if kind not in {'UV_GRID', 'COLOR_GRID'}:
        raise ValueError(f"unsupported generated image type {kind!r}")
    img = bpy.data.images.new(name, size, size)
    img.generated_type = kind
    return img


def surface_material(name, color, emission_only=False, image=None, roughness=0.6):
    """Principled BSDF (or pure Emission with ``emission_only``) material.

    With ``image`` the colour comes from an Image Texture node fed by the
    "UVMap" UV map; otherwise ``color`` (RGB) is used directly.
    """
    mat = bpy.data.materials.new(name)
    rgba = (color[0], color[1], color[2], 1.0)
    mat.diffuse_color = rgba
    tree = _node_tree(mat)
    nodes, links = tree.nodes, tree.links
    out = nodes.new("ShaderNodeOutputMaterial")
    out.location = (400, 0)
    if emission_only:
        shader = nodes.new("ShaderNodeEmission")
        shader.inputs["Color"].default_value = rgba
        shader.inputs["Strength"].default_value = 1.0
        color_input = shader.inputs["Color"]
        links.new(shader.outputs["Emission"], out.inputs["Surface"])
    else:
        shader = nodes.new("ShaderNodeBsdfPrincipled")
        shader.inputs["Base Color"].default_value = rgba
        shader.inputs["Roughness"].default_value = roughness
        color_input = shader.inputs["Base Color"]
        links.new(shader.outputs["BSDF"], out.inputs["Surface"])
    if image is not None:
        tex = nodes.new("ShaderNodeTexImage")
        tex.image = image
        tex.location = (-300, 0)
        uv = nodes.new("ShaderNodeUVMap")
        uv.uv_map = "UVMap"
        uv.location = (-550, 0)
        links.new(uv.outputs["UV"], tex.inputs["Vector"])
        links.new(tex.outputs["Color"], color_input)
    return mat


def glass_base_material(name):
    """Plain, smooth Principled BSDF used as the base of the glass objects."""
    mat = bpy.data.materials.new(name)
    mat.diffuse_color = (0.8, 0.9, 1.0, 0.3)
    mat.roughness = 0.0
    tree = _node_tree(mat)
    out = tree.nodes.new("ShaderNodeOutputMaterial")
    out.location = (400, 0)
    bsdf = tree.nodes.new("ShaderNodeBsdfPrincipled")
    bsdf.inputs["Base Color"].default_value = (0.8, 0.9, 1.0, 1.0)
    bsdf.inputs["Roughness"].default_value = 0.0
    bsdf.inputs["Metallic"].default_value = 0.0
    tree.links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
    return mat


def make_world(scene, name, color, strength=1.0):
    world = bpy.data.worlds.new(name)
    world.color = color
    tree = _node_tree(world)
    out = tree.nodes.new("ShaderNodeOutputWorld")
    bg = tree.nodes.new("ShaderNodeBackground")
    bg.inputs["Color"].default_value = (color[0], color[1], color[2], 1.0)
    bg.inputs["Strength"].default_value = strength
    tree.links.new(bg.outputs["Background"], out.inputs["Surface"])
    scene.world = world
    return world


# ---------------------------------------------------------------------------
# Camera / light / animation
# ---------------------------------------------------------------------------

def camera_object(name, collection, location, target=None, rotation=None, lens=35.0):
    cam_data = bpy.data.cameras.new(name)
    cam_data.lens = lens
    cam_data.sensor_fit = 'AUTO'
    obj = bpy.data.objects.new(name, cam_data)
    obj.location = location
    if rotation is not None:
        obj.rotation_euler = rotation
    elif target is not None:
        direction = Vector(target) - Vector(location)
        obj.rotation_euler = direction.to_track_quat('-Z', 'Y').to_euler()
    collection.objects.link(obj)
    return obj


def light_object(name, collection, kind, location, energy, color=(1.0, 1.0, 1.0),
                 rotation=(0.0, 0.0, 0.0)):
    data = bpy.data.lights.new(name, kind)
    data.energy = energy
    data.color = color
    obj = bpy.data.objects.new(name, data)
    obj.location = location
    obj.rotation_euler = rotation
    collection.objects.link(obj)
    return obj


def _action_fcurves(action):
    """All F-curves of an action, for both legacy and layered actions."""
    layers = getattr(action, "layers", None)
    if layers is not None and len(layers):
        curves = []
        for layer in layers:
            for strip in layer.strips:
                for bag in strip.channelbags:
                    curves.extend(bag.fcurves)
        return curves
    return list(action.fcurves)


def key_locations(obj, frames_and_locations, interpolation='LINEAR'):
    """Insert location keys and give every key the requested interpolation."""
    for frame, loc in frames_and_locations:
        obj.location = loc
        obj.keyframe_insert(data_path="location", frame=frame)
    action = obj.animation_data.action
    for fc in _action_fcurves(action):
        if fc.data_path != "location":
            continue
        for kp in fc.keyframe_points:
            kp.interpolation = interpolation
        fc.extrapolation = 'CONSTANT'
        fc.update()
    # Leave the object at its first key.
    obj.location = frames_and_locations[0][1]
