"""The scene's lights in reflections as an interior has them: many lamps, and spots.

Found by a look at architectural interiors: the panes drew the first four
lights the depsgraph listed and no more, so a room of eight lamps was
reflected lit by any four (11.0 dB against Cycles' mirror; 30.7 with four
lamps in all), a spot lit all around it as a point does (10.2 dB), and an
area light as a point, on both sides (12.1 dB, tilted). Up to
shaders.MAX_LIGHTS of the strongest are drawn now, spots within their cone as
Cycles softens its edge, area lights on their front as Lambertian
emitters, and the glass's note says when some are left out.
"""

import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blender_support import mesh_object, mirror_comparison, scene_with_camera, select_only  # noqa: E402
from surfaces import flat_panel  # noqa: E402

TARGET_DB = 28.0  # the panes light surfaces without shadows or bounced light, as Cycles' diffuse walls have
AREA_TARGET_DB = 24.0  # and Cycles' render of small area lights stays noisy at 128 samples (29.4 dB at 256)


def _matte(name, rgb):
    from curved_glass_reflections import compat

    material = bpy.data.materials.new(name)
    compat.enable_nodes(material)  # use_nodes is deprecated from Blender 5.0, where every material has nodes
    principled = next(n for n in material.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
    principled.inputs["Base Color"].default_value = (*rgb, 1.0)
    principled.inputs["Roughness"].default_value = 1.0
    if "Specular IOR Level" in principled.inputs:
        principled.inputs["Specular IOR Level"].default_value = 0.0
    return material


def _room(count, kind, seed=2):
    """A matte wall behind the camera lit by count lamps of kind, in colours of their own; (scene, glass)."""
    scene = scene_with_camera((0.0, -3.0, 0.3))
    scene.render.resolution_x, scene.render.resolution_y = 160, 120
    scene.world = bpy.data.worlds.new("Dim")
    scene.world.color = (0.02, 0.02, 0.02)
    wall, quads = flat_panel(width=40.0, height=24.0, nx=16, ny=12, centre=(0.0, -8.0, 2.0), normal=(0, 1, 0))
    mesh_object("Wall", wall, quads, material=_matte("Wall", (0.8, 0.8, 0.8)))
    rng = np.random.default_rng(seed)
    for i in range(count):
        lamp = bpy.data.objects.new(f"Lamp {i}", bpy.data.lights.new(f"Lamp {i}", kind))
        lamp.data.energy, lamp.data.color = 300.0, tuple(rng.uniform(0.2, 1.0, 3))
        lamp.data.shadow_soft_size = 0.0
        lamp.location = (-6.0 + 12.0 * rng.random(), -6.5, -2.0 + 8.0 * rng.random())
        if kind == "SPOT":
            lamp.data.spot_size, lamp.data.spot_blend = math.radians(40.0), 0.3
            lamp.rotation_euler = (math.radians(-90.0), 0.0, 0.0)  # at the wall
        scene.collection.objects.link(lamp)
    positions, quads = flat_panel(width=2.4, height=1.8, nx=1, ny=1, centre=(0.0, 0.0, 0.3), normal=(0.2, -1.0, 0.3))
    return scene, mesh_object("Glass", positions, quads)


@pytest.mark.parametrize("count,kind", [(8, "POINT"), (4, "SPOT"), (4, "AREA")])
def test_a_room_of_lamps_is_reflected_as_cycles_lights_it(addon, count, kind):
    scene, glass = _room(count, kind)
    samples = 16
    if kind == "AREA":
        # Tilted, so that the wall sees them from aside; Cycles needs more samples for small area lights.
        for lamp in (o for o in scene.objects if o.type == "LIGHT"):
            lamp.data.size = 0.3
            lamp.rotation_euler = (math.radians(-30.0), 0.0, 0.0)
        samples = 128
    value, *_ = mirror_comparison(scene, glass, 1, 256, samples=samples)
    print(f"\nPSNR a wall lit by {count} {kind.lower()} lights: {value:.1f} dB")
    assert value >= (AREA_TARGET_DB if kind == "AREA" else TARGET_DB)


def test_lights_past_the_shaders_count_are_the_weakest_and_said(addon):
    from curved_glass_reflections.render import scene_batches, shaders
    from curved_glass_reflections.scene.runtime import RUNTIME

    extra = 3
    scene, glass = _room(shaders.MAX_LIGHTS + extra, "POINT")
    weak = [bpy.data.objects[f"Lamp {i}"] for i in range(extra)]
    for lamp in weak:
        lamp.data.energy = 1.0
    portal = bpy.data.objects.new("Portal", bpy.data.lights.new("Portal", "AREA"))
    portal.data.cycles.is_portal, portal.data.energy = True, 1e6  # guides Cycles' sampling, emits nothing
    scene.collection.objects.link(portal)
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    sun.data.energy = 0.5
    scene.collection.objects.link(sun)
    lighting = scene_batches.scene_lighting(scene, bpy.context.evaluated_depsgraph_get())
    assert len(lighting.positions) == shaders.MAX_LIGHTS and lighting.left_out == extra + 1
    assert lighting.positions[0][3] == 0.0, "a sun first, however weak"
    kept = {tuple(np.round(p[:3], 4)) for p in lighting.positions}
    assert max(max(c[:3]) for c in lighting.colors) < 1e3, "the portal is no light"
    assert not any(tuple(np.round(tuple(lamp.location), 4)) in kept for lamp in weak)
    select_only(glass)
    assert bpy.ops.curved_glass.facetize(facets=1, resolution=64) == {"FINISHED"}
    note = RUNTIME.stats_for(glass.name).note
    assert f"the {shaders.MAX_LIGHTS} strongest of the scene's {shaders.MAX_LIGHTS + extra + 1} lights" in note, note
