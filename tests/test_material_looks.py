"""Textured materials as users build them: the image behind Reroutes and a tinting Mix, through its Mapping.

Found by a look at how textured materials are usually built: a brick or
wood texture is tiled with a Mapping node and often tinted by a Mix
(Multiply) before the Base Color or Emission, with Reroutes between. The
reflection followed the colour socket only to an Image Texture linked
straight to it, at the mesh's own texture coordinates: anything between
gave the socket's unlinked colour, and a Mapping was ignored.
"""

import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blender_support import (  # noqa: E402
    emission_material,
    mesh_object,
    mirror_comparison,
    psnr,
    render_linear,
    scene_with_camera,
    select_only,
)
from surfaces import cylinder_panel, flat_panel  # noqa: E402

TARGET_DB = 35.0
# A cut-out's edge is clipped at half its alpha, where Cycles blends: its texels across the edge score lower.
CUTOUT_DB = 32.0


def _pattern_image(size=64):
    """A smooth tiling pattern: every texture coordinate within a tile has its own colour."""
    t = (np.arange(size) + 0.5) / size
    uu, vv = np.meshgrid(t, t)
    pixels = np.stack([0.5 + 0.4 * np.sin(2 * np.pi * uu), 0.5 + 0.4 * np.sin(2 * np.pi * vv),
                       0.5 + 0.4 * np.cos(2 * np.pi * (uu + vv)), np.ones_like(uu)], axis=-1)
    image = bpy.data.images.new("Pattern", size, size, float_buffer=True)
    image.pixels.foreach_set(pixels.astype(np.float32).ravel())
    image.pack()
    return image


def _textured_material(shader="ShaderNodeEmission", mix="ShaderNodeMix"):
    """Colour <- Mix (Multiply by a tint, factor 0.8) <- Reroute <- Image Texture <- Mapping <- UV.

    Returns (material, nodes by role)."""
    from curved_glass_reflections import compat

    material = bpy.data.materials.new("Textured")
    compat.enable_nodes(material)  # use_nodes is deprecated from Blender 5.0, where every material has nodes
    nodes, links = material.node_tree.nodes, material.node_tree.links
    for node in list(nodes):
        if node.type != "OUTPUT_MATERIAL":
            nodes.remove(node)
    output = next(n for n in nodes if n.type == "OUTPUT_MATERIAL")
    surface = nodes.new(shader)
    links.new(surface.outputs[0], output.inputs["Surface"])
    mixer = nodes.new(mix)
    if mix == "ShaderNodeMix":
        mixer.data_type = "RGBA"
        factor, a, b = [s for s in mixer.inputs if s.enabled][:3]
        out = next(s for s in mixer.outputs if s.enabled)
    else:
        factor, a, b, out = mixer.inputs["Fac"], mixer.inputs["Color1"], mixer.inputs["Color2"], mixer.outputs[0]
    mixer.blend_type = "MULTIPLY"
    factor.default_value = 0.8
    b.default_value = (1.0, 0.6, 0.3, 1.0)
    reroute = nodes.new("NodeReroute")
    image = nodes.new("ShaderNodeTexImage")
    image.image = _pattern_image()
    mapping = nodes.new("ShaderNodeMapping")
    mapping.inputs["Scale"].default_value = (3.0, 2.0, 1.0)
    mapping.inputs["Rotation"].default_value = (0.0, 0.0, math.radians(30.0))
    mapping.inputs["Location"].default_value = (0.1, 0.25, 0.0)
    coordinates = nodes.new("ShaderNodeTexCoord")
    links.new(coordinates.outputs["UV"], mapping.inputs["Vector"])
    links.new(mapping.outputs["Vector"], image.inputs["Vector"])
    links.new(image.outputs["Color"], reroute.inputs[0])
    links.new(reroute.outputs[0], a)
    colour = surface.inputs["Color"] if shader == "ShaderNodeEmission" else surface.inputs["Base Color"]
    links.new(out, colour)
    return material, {"mix_factor": factor, "tint": b, "mapping": mapping, "surface": surface}


def _uv_wall(material, width=24.0, height=16.0, centre=(2.0, -6.0, 4.0)):
    """A wall behind the camera facing it, its texture coordinates 0..1 across it."""
    positions, quads = flat_panel(width=width, height=height, nx=1, ny=1, centre=centre, normal=(0, 1, 0))
    wall = mesh_object("Wall", positions, quads, material=material)
    mesh = wall.data
    layer = mesh.uv_layers.new(name="UVMap")
    corners = np.array([tuple(mesh.vertices[loop.vertex_index].co) for loop in mesh.loops])
    uv = np.column_stack(((corners[:, 0] - corners[:, 0].min()) / np.ptp(corners[:, 0]),
                          (corners[:, 2] - corners[:, 2].min()) / np.ptp(corners[:, 2])))
    layer.data.foreach_set("uv", uv.astype(np.float32).ravel())
    return wall


def test_the_look_follows_reroutes_a_tinting_mix_and_the_mapping():
    from curved_glass_reflections.render.surface_looks import IDENTITY_UV, surface_look

    for shader in ("ShaderNodeEmission", "ShaderNodeBsdfPrincipled"):
        material, nodes = _textured_material(shader)
        look = surface_look(material)
        assert look.image is not None and look.image.name.startswith("Pattern"), shader
        # Multiply at factor 0.8: A * (0.2 + 0.8 * B).
        np.testing.assert_allclose(look.base_color[:3], [0.2 + 0.8 * c for c in (1.0, 0.6, 0.3)], atol=1e-6)
        np.testing.assert_allclose(look.uv_transform, (3.0, 2.0, 0.1, 0.25), atol=1e-6)
        assert look.uv_rotation == pytest.approx(math.radians(30.0), abs=1e-6)
        assert look.unlit == (shader == "ShaderNodeEmission")
        # What the reflection cannot show as one image times a constant, at its coordinates, is not guessed
        # at: it is drawn in the socket's colour, and said.
        nodes["mapping"].inputs["Rotation"].default_value = (0.3, 0.0, 0.0)
        look = surface_look(material)
        assert look.image is None and look.uv_transform == IDENTITY_UV and "'Textured" in look.unfollowed
        nodes["mapping"].inputs["Rotation"].default_value = (0.0, 0.0, 0.0)
        links = material.node_tree.links
        links.new(material.node_tree.nodes.new("ShaderNodeValue").outputs[0], nodes["mix_factor"])
        assert surface_look(material).image is None
    # An image's alpha fed to a colour is not its colour.
    material, nodes = _textured_material()
    tree = material.node_tree
    image, reroute = (next(n for n in tree.nodes if n.type == kind) for kind in ("TEX_IMAGE", "REROUTE"))
    tree.links.new(image.outputs["Alpha"], reroute.inputs[0])
    assert surface_look(material).image is None


def test_the_look_follows_what_blender_evaluates_and_no_more():
    from curved_glass_reflections.render.surface_looks import surface_look

    material, nodes = _textured_material()
    tree = material.node_tree
    mixer = next(n for n in tree.nodes if n.type == "MIX")
    assert surface_look(material).image is not None
    # A muted Mix passes its first colour through, untinted.
    mixer.mute = True
    look = surface_look(material)
    assert look.image is not None and np.allclose(look.base_color[:3], 1.0)
    mixer.mute = False
    # Mix (not Multiply) picks an input at a factor of 0 or 1, and blends two between.
    mixer.blend_type = "MIX"
    nodes["mix_factor"].default_value = 0.0
    assert surface_look(material).image is not None
    nodes["mix_factor"].default_value = 1.0
    assert surface_look(material).image is None  # B, the tint, is no image
    nodes["mix_factor"].default_value = 0.5
    assert surface_look(material).image is None
    # Multiply of a constant by the image at a factor under 1 is no tint of the image.
    mixer.blend_type = "MULTIPLY"
    a, b = [socket for socket in mixer.inputs if socket.enabled][1:3]
    tree.links.new(a.links[0].from_socket, b)
    tree.links.remove(a.links[0])
    assert surface_look(material).image is None
    nodes["mix_factor"].default_value = 1.0
    assert surface_look(material).image is not None
    # Coordinates other than the mesh's own: Generated into the Mapping, or straight into the image.
    coordinates = next(n for n in tree.nodes if n.type == "TEX_COORD")
    tree.links.new(coordinates.outputs["Generated"], nodes["mapping"].inputs["Vector"])
    look = surface_look(material)
    assert look.image is None and "(Mix)" in look.unfollowed
    image = next(n for n in tree.nodes if n.type == "TEX_IMAGE")
    tree.links.new(coordinates.outputs["Generated"], image.inputs["Vector"])
    assert surface_look(material).image is None
    tree.links.new(coordinates.outputs["UV"], image.inputs["Vector"])
    assert surface_look(material).image is not None


def test_a_cut_out_is_read_from_the_principled_base_colour_too():
    from curved_glass_reflections import compat
    from curved_glass_reflections.render.surface_looks import surface_look

    material = bpy.data.materials.new("Leaves")
    compat.enable_nodes(material)
    principled = next(n for n in material.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
    texture = material.node_tree.nodes.new("ShaderNodeTexImage")
    texture.image = _pattern_image()
    material.node_tree.links.new(texture.outputs["Color"], principled.inputs["Base Color"])
    assert not surface_look(material).cutout
    material.node_tree.links.new(texture.outputs["Alpha"], principled.inputs["Alpha"])
    look = surface_look(material)
    assert look.cutout and look.image == texture.image and not look.unlit


def test_exact_reads_a_cut_outs_alpha_again_once_its_pixels_change(addon):
    from curved_glass_reflections.scene.image_alpha import image_alpha

    scene_with_camera()
    material = _cutout_material(mix_shader=False)
    _uv_wall(material, width=2.0, height=2.0, centre=(0.0, 2.0, 0.0))
    image = next(n for n in material.node_tree.nodes if n.type == "TEX_IMAGE").image
    assert image_alpha(image).max() == 1.0
    width, height = image.size
    image.pack()  # as saved: not dirty
    assert not image.is_dirty and image_alpha(image).max() == 1.0
    image.pixels.foreach_set(np.zeros(width * height * 4, dtype=np.float32))
    assert image_alpha(image).max() == 0.0, "the alpha read before the pixels changed was kept"
    # Edited again, still dirty: seen at the next Update (or render), which reads images afresh.
    image.pixels.foreach_set(np.ones(width * height * 4, dtype=np.float32))
    from curved_glass_reflections.scene.update import iter_update_all

    list(iter_update_all(bpy.context.scene, bpy.context.evaluated_depsgraph_get(), fresh_images=True))
    assert image_alpha(image).max() == 1.0


def test_a_legacy_mix_rgb_node_tints_the_image_too():
    from curved_glass_reflections.render.surface_looks import surface_look

    try:
        material, _nodes = _textured_material(mix="ShaderNodeMixRGB")
    except RuntimeError:
        pytest.skip("this Blender makes no MixRGB nodes")
    look = surface_look(material)
    assert look.image is not None
    np.testing.assert_allclose(look.base_color[:3], [0.2 + 0.8 * c for c in (1.0, 0.6, 0.3)], atol=1e-6)


def test_a_flat_pane_reflects_a_mapped_and_tinted_texture_as_cycles_does(addon):
    from curved_glass_reflections.scene.update import update_all

    scene = scene_with_camera((0.0, -3.0, 0.3))
    scene.render.resolution_x, scene.render.resolution_y = 160, 120
    material, nodes = _textured_material()
    _uv_wall(material)
    positions, quads = flat_panel(width=2.4, height=1.8, nx=1, ny=1, centre=(0.0, 0.0, 0.3), normal=(0.2, -1.0, 0.3))
    glass = mesh_object("Glass", positions, quads)
    value, _ours, reference, mask = mirror_comparison(scene, glass, 1, 256)
    print(f"\nPSNR flat pane, a mapped and tinted texture: {value:.1f} dB over {mask.sum()} px")
    assert value >= TARGET_DB
    # The reflection follows the tint and the mapping as they change: the old reference is far off the new one.
    nodes["tint"].default_value = (0.3, 0.9, 0.6, 1.0)
    nodes["mapping"].inputs["Rotation"].default_value[2] += math.radians(50.0)
    nodes["mapping"].inputs["Scale"].default_value[0] = 1.5
    update_all(scene, bpy.context.evaluated_depsgraph_get(), for_render=True)
    changed = render_linear(scene)
    assert psnr(changed, reference, mask) < value - 10, "the reflection did not follow the material"


def test_exact_curved_glass_reflects_a_mapped_and_tinted_texture_as_cycles_does(addon):
    scene = scene_with_camera((0.0, -3.0, 0.3))
    scene.render.resolution_x, scene.render.resolution_y = 160, 120
    material, _nodes = _textured_material()
    _uv_wall(material, width=40.0, height=24.0, centre=(0.0, -6.0, 2.0))
    positions, quads = cylinder_panel(1.2, chord=2.0, height=1.6, segments=48, axis=(0, 0, 1),
                                      centre=(0.0, 0.0, 0.3), concave=False)
    glass = mesh_object("Glass", positions @ np.diag((1.0, -1.0, 1.0)), quads[:, ::-1])
    for polygon in glass.data.polygons:
        polygon.use_smooth = True
    value, *_ = mirror_comparison(scene, glass, 8, 256, correction="PIXEL")
    print(f"\nPSNR Exact convex panel, a mapped and tinted texture, 8 facets: {value:.1f} dB")
    assert value >= TARGET_DB


def _cutout_material(mix_shader):
    """A cut-out (a tree or a person on a plane): an image's colour, its alpha cutting it out, black where cut.

    mix_shader: Transparent and Emission mixed by the alpha (Blender's older Images as Planes); else a
    Principled BSDF emitting the colour with the alpha in its Alpha (its newer one)."""
    from curved_glass_reflections import compat

    size = 64
    t = (np.arange(size) + 0.5) / size
    uu, vv = np.meshgrid(t, t)
    inside = ((uu - 0.5) ** 2 + (vv - 0.5) ** 2 < 0.16).astype(np.float32)
    pixels = np.stack([0.9 * inside, 0.6 * vv * inside, 0.2 * inside, inside], axis=-1)
    image = bpy.data.images.new("Cutout", size, size, alpha=True, float_buffer=True)
    image.pixels.foreach_set(pixels.astype(np.float32).ravel())
    image.pack()
    material = bpy.data.materials.new("Cutout")
    compat.enable_nodes(material)
    nodes, links = material.node_tree.nodes, material.node_tree.links
    texture = nodes.new("ShaderNodeTexImage")
    texture.image = image
    principled = next(n for n in nodes if n.type == "BSDF_PRINCIPLED")
    if not mix_shader:
        principled.inputs["Base Color"].default_value = (0.0, 0.0, 0.0, 1.0)
        principled.inputs["Emission Strength"].default_value = 1.0
        links.new(texture.outputs["Color"], principled.inputs["Emission Color"])
        links.new(texture.outputs["Alpha"], principled.inputs["Alpha"])
        return material
    nodes.remove(principled)
    output = next(n for n in nodes if n.type == "OUTPUT_MATERIAL")
    emission, transparent = nodes.new("ShaderNodeEmission"), nodes.new("ShaderNodeBsdfTransparent")
    mix = nodes.new("ShaderNodeMixShader")
    links.new(texture.outputs["Color"], emission.inputs["Color"])
    links.new(texture.outputs["Alpha"], mix.inputs["Fac"])
    links.new(transparent.outputs[0], mix.inputs[1])
    links.new(emission.outputs[0], mix.inputs[2])
    links.new(mix.outputs[0], output.inputs["Surface"])
    return material


@pytest.mark.parametrize("mix_shader", [False, True], ids=["principled alpha", "mix shader"])
@pytest.mark.parametrize("correction", ["NONE", "PIXEL"])
def test_a_cut_out_plane_is_reflected_cut_out_as_cycles_does(addon, mix_shader, correction):
    """Found by a look at architectural scenes' cut-out trees and people: the plane was reflected whole,
    its cut-away part black (10.6 dB against Cycles' mirror, flat pane, Principled; 3.4 with a Mix Shader,
    which was not followed at all: the material's viewport colour, unlit). Exact's cast rays pass through
    the cut-away part too (22.3 dB when they stopped at it)."""
    scene = scene_with_camera((0.0, -3.0, 0.3))
    scene.render.resolution_x, scene.render.resolution_y = 160, 120
    backdrop, backdrop_quads = flat_panel(width=40.0, height=24.0, nx=1, ny=1, centre=(0.0, -9.0, 2.0),
                                          normal=(0, 1, 0))
    mesh_object("Backdrop", backdrop, backdrop_quads, material=emission_material("Backdrop", (0.1, 0.4, 0.8)))
    _uv_wall(_cutout_material(mix_shader), width=10.0, height=8.0, centre=(2.5, -6.0, 4.0))
    # A second in front, over part of it: Exact's cast rays pass through both.
    _uv_wall(_cutout_material(mix_shader), width=6.0, height=5.0, centre=(0.5, -5.0, 2.5))
    if correction == "NONE":
        positions, quads = flat_panel(width=2.4, height=1.8, nx=1, ny=1, centre=(0.0, 0.0, 0.3),
                                      normal=(0.2, -1.0, 0.3))
    else:
        positions, quads = cylinder_panel(1.2, chord=2.0, height=1.6, segments=48, axis=(0, 0, 1),
                                          centre=(0.0, 0.0, 0.3), concave=False)
        positions, quads = positions @ np.diag((1.0, -1.0, 1.0)), quads[:, ::-1]
    glass = mesh_object("Glass", positions, quads)
    for polygon in glass.data.polygons:
        polygon.use_smooth = True
    value, *_ = mirror_comparison(scene, glass, 1 if correction == "NONE" else 8, 256, correction=correction)
    print(f"\nPSNR a cut-out plane, {'mix shader' if mix_shader else 'Principled alpha'}, {correction}: {value:.1f} dB")
    assert value >= CUTOUT_DB


def test_colours_from_nodes_the_reflections_cannot_draw_are_said(addon):
    """A procedural texture (a Brick Texture on a wall) cannot be drawn by the panes: the wall is reflected in
    its socket's colour, and the glass's note says which materials are, where nothing said so before."""
    from curved_glass_reflections import compat
    from curved_glass_reflections.scene.runtime import RUNTIME

    scene_with_camera((0.0, -3.0, 0.3))
    textured, _nodes = _textured_material()
    _uv_wall(textured)
    bricks = bpy.data.materials.new("Bricks")
    compat.enable_nodes(bricks)
    principled = next(n for n in bricks.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
    brick_texture = bricks.node_tree.nodes.new("ShaderNodeTexBrick")
    bricks.node_tree.links.new(brick_texture.outputs["Color"], principled.inputs["Base Color"])
    _uv_wall(bricks, width=4.0, height=3.0, centre=(0.0, -5.0, 1.0))
    positions, quads = flat_panel(width=2.4, height=1.8, nx=1, ny=1, centre=(0.0, 0.0, 0.3), normal=(0.2, -1.0, 0.3))
    glass = mesh_object("Glass", positions, quads)
    select_only(glass)
    assert bpy.ops.curved_glass.facetize(facets=1, resolution=64) == {"FINISHED"}
    note = RUNTIME.stats_for(glass.name).note
    assert "1 material in a flat colour" in note and "'Bricks' (Brick Texture)" in note, note
    assert "Textured" not in note
