"""The reflection on faceted glass, against Cycles' perfect mirror on the same faces.

Every material is emission-only, so lighting cannot differ; the glass is
already planar facets, so the method should be exact up to texture sampling.
The add-on's reflection is shown through a pure emission (Fresnel off, no
transmission) and compared over the pixels the glass covers.
"""

import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blender_support import (  # noqa: E402
    emission_material,
    fresh_file,
    mesh_object,
    mirror_comparison,
    psnr,
)

TARGET_DB = 35.0


def room(addon, radius_cm, segments):
    from curved_glass_reflections import sample_scenes

    fresh_file()
    built = sample_scenes.build("paper_room", radius_cm=radius_cm, emission_only=True, glass_segments=segments)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = 256, 192
    return scene, built


def compare(scene, glass, facets, resolution=512, projection="WINDOW"):
    result = mirror_comparison(scene, glass, facets, resolution, projection=projection)
    assert len(glass.curved_glass.facet_data) == facets
    return result


def test_paper_room_r80_matches_cycles_mirror(addon):
    scene, built = room(addon, 80.0, 16)
    value, ours, reference, mask = compare(scene, built["glass"], 16)
    print(f"\nPSNR paper room R=80, 16 planar facets: {value:.1f} dB over {mask.sum()} px")
    assert value >= TARGET_DB
    # The comparison can fail: a reflection of the wrong frame scores far lower.
    shifted = np.roll(ours, 6, axis=1)
    assert psnr(shifted, reference, mask) < value - 6


def test_horizontally_curved_panel_matches(addon):
    scene, built = room(addon, float("inf"), 4)
    built["glass"].hide_render = True
    # A panel curved about a horizontal axis, convex towards the camera.
    segments, radius, half_angle, width = 12, 0.7, math.radians(35), 0.9
    positions, faces = [], []
    for i in range(segments + 1):
        theta = -half_angle + 2 * half_angle * i / segments
        y = 1.3 - radius * (1 - math.cos(theta))
        z = 1.5 + radius * math.sin(theta)
        positions += [(-width / 2, y, z), (width / 2, y, z)]
    for i in range(segments):
        a = 2 * i
        faces.append((a, a + 1, a + 3, a + 2))
    glass = mesh_object("Bent Glass", positions, faces, material=emission_material("base"))
    value, *_ = compare(scene, glass, segments)
    print(f"\nPSNR horizontally curved panel, {segments} facets: {value:.1f} dB")
    assert value >= TARGET_DB


@pytest.mark.parametrize("projection", ["WINDOW", "PAPER"])
def test_horizontal_panel_hides_what_lies_behind(addon, projection):
    scene, built = room(addon, float("inf"), 4)
    built["glass"].hide_render = True
    cam = scene.camera
    cam.rotation_euler = (math.radians(50), 0.0, 0.0)  # looking down at a glass table
    # A flat table top, subdivided because PAPER's coordinates are exact only at vertices.
    n = 16
    top = [(-0.5 + i / n, 0.7 + 0.8 * j / n, 0.8) for j in range(n + 1) for i in range(n + 1)]
    quads = [(j * (n + 1) + i, j * (n + 1) + i + 1, (j + 1) * (n + 1) + i + 1, (j + 1) * (n + 1) + i)
             for j in range(n) for i in range(n)]
    glass = mesh_object("Table Glass", top, quads, material=emission_material("base"))
    # A bright box under the glass: behind it, so never in its reflection.
    box = [(x, y, z) for z in (0.3, 0.6) for y in (0.9, 1.3) for x in (-0.2, 0.2)]
    box_faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    mesh_object("Behind", box, box_faces, material=emission_material("bright", (0, 1, 0), strength=20.0))
    value, ours, reference, mask = compare(scene, glass, 1, projection=projection)
    print(f"\nPSNR horizontal panel over a hidden box, {projection}: {value:.1f} dB")
    assert value >= TARGET_DB
    # The room's own emission is at most 1; the box's is 20.
    assert ours[..., 1][mask].max() < 2.0, "the box behind the glass leaked into its reflection"
