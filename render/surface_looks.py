"""What a material looks like in reflections: a colour, an emission and an image, read from its nodes.

An image is followed back from the colour socket through the nodes a
textured material commonly puts between them: Reroutes, and Mix nodes that
tint it by a constant colour (Multiply) or pick it (Mix at a factor of 0
or 1); the constant tint multiplies the drawn colour. The Image Texture's
own Mapping node (Point: scale, a turn about Z, location) moves its
texture coordinates as it does in a render.
"""

import math
from dataclasses import dataclass

from .. import compat

# (scale x, scale y, location x, location y): the texture coordinates as the mesh holds them.
IDENTITY_UV = (1.0, 1.0, 0.0, 0.0)
# How many nodes back a colour is followed, so that a looped or huge tree cannot hold a redraw up.
MAX_DEPTH = 16
# Shader nodes that are all mirror-like reflection: drawn as metals (SurfaceLook.metallic 1).
METAL_NODES = {"BSDF_GLOSSY", "BSDF_ANISOTROPIC", "BSDF_METALLIC"}


@dataclass
class SurfaceLook:
    base_color: tuple = (0.8, 0.8, 0.8, 1.0)
    emission: tuple = (0.0, 0.0, 0.0, 0.0)
    image: object = None
    unlit: bool = False
    uv_transform: tuple = IDENTITY_UV  # the image's Mapping: texture coordinate = turn(uv * scale) + location
    uv_rotation: float = 0.0  # radians about Z, applied after the scale
    cutout: bool = False  # the image's alpha cuts the surface out where it is under a half (alpha clipping)
    metallic: float = 0.0  # 1: a metal, which shows the world in its mirror direction times its colour
    roughness: float = 0.5  # a metal's: the wider its lobe, the coarser the sky it shows
    unfollowed: str = ""  # the material and the node its colour comes from, where that was not followed

    def key(self):
        """Comparable values of everything the look draws with."""
        return (tuple(self.base_color), tuple(self.emission), self.image.name_full if self.image else "",
                self.unlit, tuple(self.uv_transform), self.uv_rotation, self.cutout, self.metallic, self.roughness)


@dataclass
class ImageSource:
    """An image a colour socket shows, times a constant tint, through the image's mapping."""
    image: object
    tint: tuple = (1.0, 1.0, 1.0)
    uv_transform: tuple = IDENTITY_UV
    uv_rotation: float = 0.0


def _from_output(socket):
    """The output socket that feeds socket, or None (unlinked, or its link muted or invalid)."""
    if socket is None or not socket.is_linked:
        return None
    link = socket.links[0]
    if not link.is_valid or getattr(link, "is_muted", False):
        return None
    return link.from_socket


def _passed_through(output):
    """The input a Reroute or a muted node passes to output (Blender's internal link), or None."""
    node = output.node
    if node.type == "REROUTE":
        return node.inputs[0]
    return next((link.from_socket for link in node.internal_links if link.to_socket == output), None)


def _output_through_reroutes(socket, depth=0):
    """(the output socket feeding socket past any Reroutes and muted nodes, or None; how many nodes back)."""
    output = _from_output(socket)
    while output is not None and (output.node.type == "REROUTE" or output.node.mute) and depth < MAX_DEPTH:
        passed = _passed_through(output)
        output, depth = (_from_output(passed) if passed is not None else None), depth + 1
    return output, depth


def _through_reroutes(socket, depth=0):
    output, depth = _output_through_reroutes(socket, depth)
    return (output.node if output is not None else None), depth


def _alpha_of(socket, image):
    """Whether socket takes image's own alpha (an Image Texture's Alpha output of that image)."""
    output, _depth = _output_through_reroutes(socket)
    return (output is not None and output.node.type == "TEX_IMAGE" and output.name == "Alpha"
            and image is not None and output.node.image == image)


def _is_uv(output):
    """Whether output gives the mesh's texture coordinates (a Texture Coordinate's UV, a UV Map node's)."""
    return output.node.type == "UVMAP" or (output.node.type == "TEX_COORD" and output.name == "UV")


def _image_mapping(image_node):
    """(uv_transform, uv_rotation) of an Image Texture's coordinates, or None where they are not the mesh's
    texture coordinates through at most a Mapping node.

    Unlinked, an Image Texture reads the texture coordinates as they are. Of a Mapping, only what maps them
    within their plane is followed: Point, with unlinked values and no turn about X or Y (which would mix in
    the coordinates' zero depth).
    """
    vector = image_node.inputs.get("Vector")
    if vector is None or not vector.is_linked:
        return IDENTITY_UV, 0.0
    output, _depth = _output_through_reroutes(vector)
    if output is None:
        return None
    if _is_uv(output):
        return IDENTITY_UV, 0.0
    node = output.node
    if node.type != "MAPPING" or node.vector_type != "POINT":
        return None
    source, _depth = _output_through_reroutes(node.inputs.get("Vector"))
    location, rotation, scale = (node.inputs.get(name) for name in ("Location", "Rotation", "Scale"))
    if source is None or not _is_uv(source) or any(socket is None or socket.is_linked
                                                   for socket in (location, rotation, scale)):
        return None
    rx, ry, rz = rotation.default_value
    if abs(rx) > 1e-6 or abs(ry) > 1e-6:
        return None
    sx, sy, _sz = scale.default_value
    lx, ly, _lz = location.default_value
    return (float(sx), float(sy), float(lx), float(ly)), float(math.remainder(rz, 2.0 * math.pi))


def _mix_parts(node):
    """(factor socket, A socket, B socket, blend) of a Mix node mixing colours, or None."""
    if node.type == "MIX":
        if node.data_type != "RGBA":
            return None
        factor, a, b = [socket for socket in node.inputs if socket.enabled][:3]
        return factor, a, b, node.blend_type
    if node.type == "MIX_RGB":
        return node.inputs["Fac"], node.inputs["Color1"], node.inputs["Color2"], node.blend_type
    return None


def _tinted(source, rgb):
    return ImageSource(source.image, tuple(t * c for t, c in zip(source.tint, rgb)), source.uv_transform,
                       source.uv_rotation)


def image_source(socket, depth=0):
    """The ImageSource a colour socket shows, or None where it shows no single image under a constant tint."""
    output, depth = _output_through_reroutes(socket, depth)
    if output is None or depth >= MAX_DEPTH:
        return None
    node = output.node
    if node.type == "TEX_IMAGE":
        # Its Color: an image's alpha fed to a colour is a grey the panes do not draw.
        if node.image is None or getattr(node, "projection", "FLAT") != "FLAT" or output.name != "Color":
            return None
        mapping = _image_mapping(node)
        return ImageSource(node.image, (1.0, 1.0, 1.0), *mapping) if mapping is not None else None
    parts = _mix_parts(node)
    if parts is None:
        return None
    factor_socket, a, b, blend = parts
    if factor_socket.is_linked:
        return None
    f = min(max(float(factor_socket.default_value), 0.0), 1.0)
    if blend == "MIX":
        # Only the input picked is followed: a chain of mixes is walked once, not down both sides.
        picked = a if f == 0.0 else b if f == 1.0 else None
        return image_source(picked, depth + 1) if picked is not None and picked.is_linked else None
    if blend != "MULTIPLY":
        return None
    a_source = image_source(a, depth + 1) if a.is_linked else None
    b_source = image_source(b, depth + 1) if b.is_linked and a_source is None else None
    if (a_source is None) == (b_source is None):
        return None
    # Blender's Multiply: A * (1 - f + f * B), a constant tint of whichever input holds the image.
    if a_source is not None and not b.is_linked:
        return _tinted(a_source, [1.0 - f + f * c for c in b.default_value[:3]])
    if b_source is not None and not a.is_linked and f == 1.0:
        return _tinted(b_source, a.default_value[:3])
    return None


def _socket(node, *names):
    for name in names:
        socket = node.inputs.get(name)
        if socket is not None:
            return socket
    return None


def _output_surface_node(material):
    tree = material.node_tree
    if tree is None:
        return None
    outputs = [n for n in tree.nodes if n.type == "OUTPUT_MATERIAL"]
    active = [n for n in outputs if n.is_active_output] or outputs
    if not active:
        return None
    node, _depth = _through_reroutes(active[0].inputs.get("Surface"))
    return node


def _textured(source, scale, alpha, **look):
    """A SurfaceLook drawing source's image times scale (a strength, or 1) and its tint."""
    return SurfaceLook(base_color=tuple(scale * t for t in source.tint) + (alpha,), image=source.image,
                       uv_transform=source.uv_transform, uv_rotation=source.uv_rotation, **look)


def surface_look(material):
    """The base colour, emission and image texture a material shows."""
    if material is None:
        return SurfaceLook()
    node = _output_surface_node(material) if compat.uses_nodes(material) else None
    if node is None:
        return SurfaceLook(base_color=tuple(material.diffuse_color))
    return _node_look(node, material)


def _mixed_look(node, material, depth):
    """A Mix Shader's look: a cut-out where it mixes Transparent in by an image's own alpha (as a cut-out
    plane of a tree or a person is built), else the shader its factor leans to."""
    factor, first, second = node.inputs[0], node.inputs[1], node.inputs[2]
    shaders = [_through_reroutes(socket)[0] for socket in (first, second)]
    if depth >= MAX_DEPTH or any(shader is None for shader in shaders):
        return SurfaceLook(base_color=tuple(material.diffuse_color))
    transparent = [shader.type == "BSDF_TRANSPARENT" for shader in shaders]
    if transparent[0] != transparent[1]:
        # Translucency is not drawn: the surface shows its other shader, cut out where the factor takes
        # the image's alpha towards it.
        opaque = 1 if transparent[0] else 0
        look = _node_look(shaders[opaque], material, depth + 1)
        look.cutout = look.cutout or (opaque == 1 and _alpha_of(factor, look.image))
        return look
    pick = 1 if not factor.is_linked and factor.default_value >= 0.5 else 0
    return _node_look(shaders[pick], material, depth + 1)


def _unfollowed(material, *sockets):
    """"'material' (node)" of the first linked socket, whose colour the look shows as the socket's own."""
    for socket in sockets:
        node, _depth = _through_reroutes(socket)
        if node is not None:
            return f"'{material.name}' ({node.bl_label})"
    return ""


def _finish(node, metallic):
    """A shader node's metallic and roughness (their own values where linked: a map is not followed)."""
    roughness = _socket(node, "Roughness")
    value = float(roughness.default_value) if roughness is not None else 0.5
    metallic = float(metallic) if math.isfinite(metallic) else 0.0
    return {"metallic": min(max(metallic, 0.0), 1.0),
            "roughness": min(max(value, 0.0), 1.0) if math.isfinite(value) else 0.5}


def _node_look(node, material, depth=0):
    """The look of the shader node a material's output shows."""
    if node.type == "MIX_SHADER":
        return _mixed_look(node, material, depth)
    if node.type == "EMISSION":
        color = _socket(node, "Color")
        strength = _socket(node, "Strength")
        s = strength.default_value if strength is not None else 1.0
        source = image_source(color)
        # A linked texture replaces the socket's own colour.
        if source is not None:
            return _textured(source, s, 1.0, unlit=True)
        return SurfaceLook(base_color=tuple(c * s for c in color.default_value[:3]) + (1.0,), unlit=True,
                           unfollowed=_unfollowed(material, color))
    if node.type == "BSDF_PRINCIPLED":
        base = _socket(node, "Base Color")
        alpha_socket = _socket(node, "Alpha")
        emission = _socket(node, "Emission Color", "Emission")
        strength = _socket(node, "Emission Strength")
        s = strength.default_value if strength is not None else 1.0
        alpha = alpha_socket.default_value if alpha_socket is not None else 1.0
        emit = tuple(c * s for c in emission.default_value[:3]) + (0.0,) if emission is not None else (0, 0, 0, 0)
        source = image_source(base)
        finish = _finish(node, _socket(node, "Metallic").default_value)
        emission_source = image_source(emission) if s > 0 else None
        if source is None and emission_source is not None and max(base.default_value[:3]) == 0:
            # Emission-only Principled: its texture drives the emission.
            return _textured(emission_source, s, alpha, unlit=True,
                             cutout=_alpha_of(alpha_socket, emission_source.image))
        if source is not None:
            return _textured(source, 1.0, alpha, emission=emit, cutout=_alpha_of(alpha_socket, source.image),
                             **finish)
        return SurfaceLook(base_color=tuple(base.default_value[:3]) + (alpha,), emission=emit,
                           unfollowed=_unfollowed(material, base, emission if s > 0 else None), **finish)
    color = _socket(node, "Color", "Base Color")
    finish = _finish(node, 1.0) if node.type in METAL_NODES else {}
    # A group's "Color" may be any kind of socket: only a colour's value is a colour.
    if color is not None and color.type == "RGBA":
        source = image_source(color)
        if source is not None:
            return _textured(source, 1.0, 1.0, **finish)
        return SurfaceLook(base_color=tuple(color.default_value[:3]) + (1.0,),
                           unfollowed=_unfollowed(material, color), **finish)
    return SurfaceLook(base_color=tuple(material.diffuse_color))


def unfollowed_note(looks, shown=3):
    """What to tell of the looks (SurfaceLooks) drawn in their socket's own colour, or ""."""
    names = sorted({look.unfollowed for look in looks if look.unfollowed})
    if not names:
        return ""
    listed = ", ".join(names[:shown]) + (f" and {len(names) - shown} more" if len(names) > shown else "")
    return (f"Reflections show {len(names)} material{'s' if len(names) != 1 else ''} in a flat colour, as their "
            f"colour comes from nodes they cannot draw: {listed}; bake such colours to an image texture to "
            "reflect them")
