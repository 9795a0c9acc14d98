"""The glass material: a tinted transparent base plus the reflection atlas.

Reflection = atlas colour * F * reflectivity, where F is Schlick's Fresnel
term F0 + (1 - F0)(1 - cos theta)^5 with F0 = ((ior - 1) / (ior + 1))^2.
Transmission = tint * (1 - F). The atlas is shown through an Emission shader,
so the reflection looks the same in Cycles, EEVEE and Workbench's textured
mode, and the scene behind the glass stays visible through the Transparent
BSDF in all of them.
"""

import bpy

from .. import compat
from .glass_objects import BAKE_KEY
from .mesh_io import UV_MAP

IMAGE_NODE = "CGR Reflection"
FRESNEL_NODE = "CGR Fresnel"
F0_NODE = "CGR F0"
ONE_MINUS_F0_NODE = "CGR 1-F0"
REFLECTIVITY_NODE = "CGR Reflectivity"
TINT_NODE = "CGR Tint"


def display_color(settings):
    """The colour the glass's material shows where it is drawn plainly (as other glass in a reflection): its tint."""
    return (*settings.tint, 0.3)


def schlick_f0(ior):
    return ((ior - 1.0) / (ior + 1.0)) ** 2


def _math(nodes, links, operation, a=None, b=None, name=None, location=(0, 0)):
    node = nodes.new("ShaderNodeMath")
    node.operation = operation
    node.location = location
    if name:
        node.name = node.label = name
    for index, value in ((0, a), (1, b)):
        if value is None:
            continue
        if isinstance(value, (int, float)):
            node.inputs[index].default_value = value
        else:
            links.new(value, node.inputs[index])
    return node


def build_material(name, image, settings):
    material = bpy.data.materials.new(name)
    compat.enable_nodes(material)
    tree = material.node_tree
    nodes, links = tree.nodes, tree.links
    nodes.clear()
    out = nodes.new("ShaderNodeOutputMaterial")
    out.location = (900, 0)

    uv = nodes.new("ShaderNodeUVMap")
    uv.uv_map = UV_MAP
    uv.location = (-700, 200)
    tex = nodes.new("ShaderNodeTexImage")
    tex.name = tex.label = IMAGE_NODE
    tex.image = image
    tex.interpolation = "Linear"
    tex.extension = "EXTEND"
    tex.location = (-450, 250)
    links.new(uv.outputs["UV"], tex.inputs["Vector"])

    geometry = nodes.new("ShaderNodeNewGeometry")
    geometry.location = (-900, -200)
    cos = nodes.new("ShaderNodeVectorMath")
    cos.operation = "DOT_PRODUCT"
    cos.location = (-700, -200)
    links.new(geometry.outputs["Normal"], cos.inputs[0])
    links.new(geometry.outputs["Incoming"], cos.inputs[1])
    cos_abs = _math(nodes, links, "ABSOLUTE", cos.outputs["Value"], location=(-520, -200))
    one_minus = _math(nodes, links, "SUBTRACT", 1.0, cos_abs.outputs[0], location=(-360, -200))
    power = _math(nodes, links, "POWER", one_minus.outputs[0], 5.0, location=(-200, -200))
    scaled = _math(nodes, links, "MULTIPLY", power.outputs[0], 1.0, name=ONE_MINUS_F0_NODE, location=(-40, -200))
    fresnel = _math(nodes, links, "ADD", scaled.outputs[0], 0.0, name=F0_NODE, location=(120, -200))
    weight = _math(nodes, links, "MULTIPLY", fresnel.outputs[0], 1.0, name=REFLECTIVITY_NODE, location=(300, -100))
    fresnel.label = FRESNEL_NODE

    emission = nodes.new("ShaderNodeEmission")
    emission.location = (500, 150)
    links.new(tex.outputs["Color"], emission.inputs["Color"])
    links.new(weight.outputs[0], emission.inputs["Strength"])

    transmit = _math(nodes, links, "SUBTRACT", 1.0, fresnel.outputs[0], location=(300, -300))
    tint = nodes.new("ShaderNodeVectorMath")
    tint.operation = "SCALE"
    tint.name = tint.label = TINT_NODE
    tint.location = (480, -300)
    links.new(transmit.outputs[0], tint.inputs["Scale"])
    transparent = nodes.new("ShaderNodeBsdfTransparent")
    transparent.location = (650, -250)
    links.new(tint.outputs["Vector"], transparent.inputs["Color"])

    add = nodes.new("ShaderNodeAddShader")
    add.location = (750, 0)
    links.new(emission.outputs["Emission"], add.inputs[0])
    links.new(transparent.outputs["BSDF"], add.inputs[1])
    links.new(add.outputs["Shader"], out.inputs["Surface"])

    compat.set_blended_transparency(material)
    apply_settings(material, settings)
    return material


def apply_settings(material, settings):
    """Push the glass settings (IOR, reflectivity, tint, Fresnel) into the nodes."""
    nodes = material.node_tree.nodes
    f0 = schlick_f0(settings.ior) if settings.use_fresnel else 1.0
    wanted = (
        (ONE_MINUS_F0_NODE, 1, 1.0 - f0 if settings.use_fresnel else 0.0),
        (F0_NODE, 1, f0),
        (REFLECTIVITY_NODE, 1, settings.reflectivity),
    )
    # Written only when they differ: every write re-evaluates the material.
    for name, socket, value in wanted:
        node = nodes.get(name)
        if node is not None and abs(node.inputs[socket].default_value - value) > 1e-7:
            node.inputs[socket].default_value = value
    tint = nodes.get(TINT_NODE)
    if tint is not None and tuple(tint.inputs["Vector"].default_value) != tuple(settings.tint):
        tint.inputs["Vector"].default_value = tuple(settings.tint)
    # Compared within a float32 step: the colour is stored in float32, and 0.3 is not one.
    wanted_color = display_color(settings)
    if any(abs(have - want) > 1e-6 for have, want in zip(material.diffuse_color, wanted_color)):
        material.diffuse_color = wanted_color


def shown_bake(material):
    """The baked image sequence the glass material shows instead of the live image, or None."""
    node = material.node_tree.nodes.get(IMAGE_NODE) if material is not None and material.node_tree else None
    return node.image if node is not None and node.image is not None and node.image.get(BAKE_KEY) else None


def set_image(material, image, interpolation="Linear", replace_bake=False):
    """The material shows the set's live image, sampled as the planning chose.

    A baked sequence is left as it is, unless replace_bake (Facetize: the new panes' coordinates are not the
    baked frames').
    """
    node = material.node_tree.nodes.get(IMAGE_NODE)
    if node is None or (shown_bake(material) is not None and not replace_bake):
        return
    if node.image != image:
        node.image = image
    if node.interpolation != interpolation:
        node.interpolation = interpolation


def play_sequence(node, last_frame):
    """An image node shows its image sequence frame by frame, frames 1 to last_frame (bakes)."""
    user = node.image_user
    user.frame_start = 1
    user.frame_offset = 0
    user.frame_duration = last_frame
    user.use_auto_refresh = True
    user.use_cyclic = False
