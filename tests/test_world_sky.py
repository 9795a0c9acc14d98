"""The world's sky in reflections: an Environment Texture (an HDRI) behind the Background, against Cycles' mirror.

Found by a look at an architect's usual scene: a world lit by an HDRI was
reflected as the Background socket's unlinked grey, so a glass façade
showed a flat grey sky (5.4 dB against Cycles' mirror, flat pane and
Exact). The panes now draw the texture, through its Mapping node's
rotation, times the Background's strength.
"""

import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blender_support import (  # noqa: E402
    emission_material,
    gradient_sky_image,
    mesh_object,
    mirror_comparison,
    psnr,
    render_linear,
    scene_with_camera,
    select_only,
)
from surfaces import cylinder_panel, flat_panel  # noqa: E402

TARGET_DB = 35.0


def _sky_world(scene, rotation_z=math.radians(40.0), strength=1.5):
    from curved_glass_reflections import compat

    world = bpy.data.worlds.new("HDRI")
    compat.enable_nodes(world)  # use_nodes is deprecated from Blender 5.0, where every world has nodes
    nodes, links = world.node_tree.nodes, world.node_tree.links
    background = next(n for n in nodes if n.type == "BACKGROUND")
    background.inputs["Strength"].default_value = strength
    environment = nodes.new("ShaderNodeTexEnvironment")
    environment.image = gradient_sky_image()
    mapping = nodes.new("ShaderNodeMapping")
    mapping.inputs["Rotation"].default_value = (0.0, 0.0, rotation_z)
    coordinates = nodes.new("ShaderNodeTexCoord")
    links.new(coordinates.outputs["Generated"], mapping.inputs["Vector"])
    links.new(mapping.outputs["Vector"], environment.inputs["Vector"])
    links.new(environment.outputs["Color"], background.inputs["Color"])
    scene.world = world
    return world, mapping


def _compare(scene, glass, facets, correction="NONE"):
    return mirror_comparison(scene, glass, facets, 256, correction=correction)


def _scene():
    scene = scene_with_camera((0.0, -3.0, 0.3))
    scene.render.resolution_x, scene.render.resolution_y = 160, 120
    return scene


def _flat_glass():
    positions, quads = flat_panel(width=2.4, height=1.8, nx=1, ny=1, centre=(0.0, 0.0, 0.3), normal=(0.2, -1.0, 0.3))
    return mesh_object("Glass", positions, quads)


def test_a_flat_pane_reflects_the_hdri_sky_as_cycles_does(addon):
    from curved_glass_reflections.scene.update import update_all

    scene = _scene()
    _world, mapping = _sky_world(scene)
    glass = _flat_glass()
    value, _ours, reference, mask = _compare(scene, glass, 1)
    print(f"\nPSNR flat pane under an HDRI sky: {value:.1f} dB over {mask.sum()} px")
    assert value >= TARGET_DB
    # The sky turns with its Mapping node: the reflection turns with it, and the old one is far off.
    mapping.inputs["Rotation"].default_value[2] += math.radians(90.0)
    update_all(scene, bpy.context.evaluated_depsgraph_get(), for_render=True)
    turned = render_linear(scene)
    assert psnr(turned, reference, mask) < value - 10, "the reflection did not follow the sky's rotation"


def test_exact_curved_glass_reflects_the_hdri_sky_as_cycles_does(addon):
    scene = _scene()
    _sky_world(scene)
    positions, quads = cylinder_panel(1.2, chord=2.0, height=1.6, segments=48, axis=(0, 0, 1),
                                      centre=(0.0, 0.0, 0.3), concave=False)
    glass = mesh_object("Glass", positions @ np.diag((1.0, -1.0, 1.0)), quads[:, ::-1])
    for polygon in glass.data.polygons:
        polygon.use_smooth = True
    # Posts beside the viewer: rays passing beside them see the sky, through the search's guesses and casts.
    for x in (-1.4, 1.1):
        post, post_quads = flat_panel(width=0.25, height=3.0, nx=1, ny=1, centre=(x, -2.0, 0.3), normal=(0, 1, 0))
        mesh_object(f"Post {x}", post, post_quads, material=emission_material("Post", (0.9, 0.2, 0.1)))
    value, *_ = _compare(scene, glass, 8, correction="PIXEL")
    print(f"\nPSNR Exact convex panel under an HDRI sky, 8 facets: {value:.1f} dB")
    assert value >= TARGET_DB


def test_an_hdri_is_drawn_from_its_image_and_a_sky_texture_is_baked(addon):
    from curved_glass_reflections.scene.runtime import RUNTIME
    from curved_glass_reflections.scene.update import update_all

    scene = _scene()
    world, _mapping = _sky_world(scene)
    glass = _flat_glass()
    select_only(glass)
    assert bpy.ops.curved_glass.facetize(facets=1, resolution=64) == {"FINISHED"}
    assert "world" not in RUNTIME.stats_for(glass.name).note
    nodes, links = world.node_tree.nodes, world.node_tree.links
    background = next(n for n in nodes if n.type == "BACKGROUND")
    links.new(nodes.new("ShaderNodeTexSky").outputs["Color"], background.inputs["Color"])
    update_all(scene, bpy.context.evaluated_depsgraph_get())
    note = RUNTIME.stats_for(glass.name).note
    assert "The world's Sky Texture is reflected from a 1024 x 512 bake by Cycles" in note, note
