"""The world's light on what the glass reflects: by the side each surface faces, its sun as a distant light.

Found on a newcomer's sunlit street (helper 27): the drawn surroundings were
lit by the sky's mean over the whole sphere, as if half of it were the dark
ground below the horizon, and a Sky Texture's sun spread into that mean. Then,
lit by nine spherical-harmonic coefficients of the sky (core/sky.py), a wall
with its back to a low sun got twice Cycles' light: a sun rings in them. It is
now drawn as a distant light, as a sun lamp is, and the rest as nine numbers.
"""

import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blender_support import mesh_object, mirror_comparison, scene_with_camera  # noqa: E402
from surfaces import flat_panel  # noqa: E402

TARGET_DB = 30.0


def _board_under_the_sky(sun_rotation):
    """A white diffuse board behind the camera, facing the glass, under a Sky Texture's low sun."""
    from curved_glass_reflections import compat

    scene = scene_with_camera((0.0, -3.0, 0.3))
    scene.render.resolution_x, scene.render.resolution_y = 160, 120
    world = bpy.data.worlds.new("Sky")
    compat.enable_nodes(world)
    nodes = world.node_tree.nodes
    background = next(n for n in nodes if n.type == "BACKGROUND")
    background.inputs["Strength"].default_value = 0.05
    sky = nodes.new("ShaderNodeTexSky")
    sky.sun_elevation, sky.sun_rotation = math.radians(15.0), sun_rotation
    world.node_tree.links.new(sky.outputs["Color"], background.inputs["Color"])
    scene.world = world
    material = bpy.data.materials.new("Board")
    compat.enable_nodes(material)
    shader = next(n for n in material.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
    shader.inputs["Base Color"].default_value = (0.8, 0.8, 0.8, 1.0)
    shader.inputs["Roughness"].default_value = 1.0
    (shader.inputs.get("Specular IOR Level") or shader.inputs["Specular"]).default_value = 0.0
    board, board_quads = flat_panel(width=12.0, height=9.0, nx=1, ny=1, centre=(0.0, -8.0, 0.5),
                                    normal=(0.0, 1.0, 0.15))
    mesh_object("Board", board, board_quads, material=material)
    positions, quads = flat_panel(width=2.4, height=1.8, nx=1, ny=1, centre=(0.0, 0.0, 0.3), normal=(0.0, -1.0, 0.0))
    scene.cycles.diffuse_bounces = 0  # the light the sky gives, not what the board gets back from the ground
    return scene, mesh_object("Glass", positions, quads)


@pytest.mark.parametrize("sun_rotation, side", [(0.0, "facing"), (math.pi, "its back to")],
                         ids=["facing the sun", "back to the sun"])
def test_a_board_is_lit_by_the_sky_as_cycles_lights_it(addon, sun_rotation, side):
    scene, glass = _board_under_the_sky(sun_rotation)
    value, ours, reference, mask = mirror_comparison(scene, glass, 1, 128, correction="NONE", samples=64)
    ratio = ours[mask][:, :3].mean(axis=0) / reference[mask][:, :3].mean(axis=0)
    print(f"\nPSNR a board {side} a low sun: {value:.1f} dB; ours / Cycles {np.round(ratio, 3)}")
    # Within 15 % of Cycles' light (before: 0.80 facing the sun, its light a third short in the bake's few
    # samples; 1.99 with its back to it, the sun ringing in nine numbers, and 27.6 once the sun was a lamp
    # lighting both sides).
    assert np.all(np.abs(ratio - 1.0) < 0.15), ratio
    if side != "facing":  # in the sun the board is 30 times brighter than the sky: a PSNR weighs it so
        assert value >= TARGET_DB
