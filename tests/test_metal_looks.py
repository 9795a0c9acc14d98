"""Metal surroundings (cladding, mullions, a mirror) in reflections: the world in their mirror direction.

Found on an architect's street: aluminium cladding and a chrome sculpture
across the street (a Principled BSDF with Metallic 1, a Glossy BSDF) were
drawn as diffuse surfaces lit by the lamps and the sky's mean, where Cycles
shows them mirroring the sky. The panes now draw a metal as the world seen
in its mirror direction, times its colour (no second bounce: other objects
are not seen in it), blurred towards the sky's mean as its roughness grows.
"""

import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blender_support import (  # noqa: E402
    gradient_sky_image,
    mesh_object,
    mirror_comparison,
    scene_with_camera,
)
from surfaces import cylinder_panel, flat_panel  # noqa: E402

TARGET_DB = 35.0


def _hdri_world(scene):
    from curved_glass_reflections import compat

    world = bpy.data.worlds.new("HDRI")
    compat.enable_nodes(world)
    nodes, links = world.node_tree.nodes, world.node_tree.links
    environment = nodes.new("ShaderNodeTexEnvironment")
    environment.image = gradient_sky_image()
    links.new(environment.outputs["Color"], next(n for n in nodes if n.type == "BACKGROUND").inputs["Color"])
    scene.world = world


def _metal(name, kind, colour, roughness):
    from curved_glass_reflections import compat

    material = bpy.data.materials.new(name)
    compat.enable_nodes(material)  # use_nodes is deprecated from Blender 5.0
    nodes = material.node_tree.nodes
    nodes.clear()
    output = nodes.new("ShaderNodeOutputMaterial")
    if kind == "principled":
        shader = nodes.new("ShaderNodeBsdfPrincipled")
        shader.inputs["Base Color"].default_value = (*colour, 1.0)
        shader.inputs["Metallic"].default_value = 1.0
    else:
        shader = nodes.new("ShaderNodeBsdfGlossy")
        shader.inputs["Color"].default_value = (*colour, 1.0)
    shader.inputs["Roughness"].default_value = roughness
    material.node_tree.links.new(shader.outputs[0], output.inputs["Surface"])
    return material


def _convex_glass():
    positions, quads = cylinder_panel(1.2, chord=2.0, height=1.6, segments=48, axis=(0, 0, 1),
                                      centre=(0.0, 0.0, 0.3), concave=False)
    glass = mesh_object("Glass", positions @ np.diag((1.0, -1.0, 1.0)), quads[:, ::-1])
    for polygon in glass.data.polygons:
        polygon.use_smooth = True
    return glass


def _flat_glass():
    positions, quads = flat_panel(width=2.4, height=1.8, nx=1, ny=1, centre=(0.0, 0.0, 0.3), normal=(0.1, -1.0, 0.05))
    return mesh_object("Glass", positions, quads)


def _street(kind="principled", roughness=0.0, glass=_flat_glass):
    """A glass pane; behind the camera a metal panel facing it, tilted to mirror the sky; the HDRI sky."""
    scene = scene_with_camera((0.0, -3.0, 0.3))
    scene.render.resolution_x, scene.render.resolution_y = 160, 120
    _hdri_world(scene)
    glass = glass()
    panel, panel_quads = flat_panel(width=9.0, height=7.0, nx=1, ny=1, centre=(0.0, -7.0, 0.5),
                                    normal=(0.3, 1.0, 0.7))
    mesh_object("Cladding", panel, panel_quads, material=_metal("Cladding", kind, (0.9, 0.7, 0.5), roughness))
    return scene, glass


@pytest.mark.parametrize("kind", ["principled", "glossy"])
def test_a_mirror_metal_across_the_street_shows_the_sky_as_cycles_does(addon, kind):
    scene, glass = _street(kind)
    value, ours, reference, mask = mirror_comparison(scene, glass, 1, 256, correction="NONE")
    spread = float(reference[mask][:, :3].std(axis=0).mean())
    print(f"\nPSNR flat pane reflecting a {kind} metal that mirrors the sky: {value:.1f} dB (spread {spread:.3f})")
    assert spread > 0.02, "the metal must mirror a varying sky, or a flat colour would score as well"
    assert value >= TARGET_DB


def test_exact_curved_glass_reflects_a_metal_as_cycles_does(addon):
    scene, glass = _street(glass=_convex_glass)
    value, *_ = mirror_comparison(scene, glass, 8, 256, correction="PIXEL")
    print(f"\nPSNR Exact convex panel reflecting a mirror metal, 8 facets: {value:.1f} dB")
    assert value >= TARGET_DB


def test_a_rough_metal_is_nearer_cycles_than_a_diffuse_one(addon, monkeypatch):
    from curved_glass_reflections.render import surface_looks

    scene, glass = _street(roughness=0.35)
    value, *_ = mirror_comparison(scene, glass, 1, 256, correction="NONE", samples=64)
    # What the panes drew before: the same colour, diffuse.
    monkeypatch.setattr(surface_looks, "_finish", lambda node, metallic: {})
    diffuse, *_ = mirror_comparison(scene, glass, 1, 256, correction="NONE", samples=64)
    print(f"\nPSNR rough metal (0.35): {value:.1f} dB; its colour drawn diffuse {diffuse:.1f} dB")
    assert math.isfinite(value) and value > diffuse + 3.0
