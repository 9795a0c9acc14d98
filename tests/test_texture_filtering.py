"""Textures drawn into the reflections as the engine that renders them filters them.

Cycles keeps an 8-bit sRGB image encoded and decodes each lookup after
interpolating (between texels it is darker than a linear blend); the GPU,
as EEVEE and the viewport, decodes the texels first. Reflections drawn for a
Cycles render (SetSettings.cycles_filtering) read such images as Cycles does.
"""

import numpy as np
import pytest


def _blender():
    return pytest.importorskip("bpy")


def _cycles_row(bpy, path, width):
    """Cycles' emission of the image at path across a plane seen square on, in a fresh file: (width,) red, the
    plane's u at pixel centres, and the image."""
    from curved_glass_reflections.benchmark import cases, imaging

    cases.fresh_file()
    image = bpy.data.images.load(str(path))
    scene = bpy.context.scene
    mesh = bpy.data.meshes.new("Plane")
    mesh.from_pydata([(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)], [], [(0, 1, 2, 3)])
    uv = mesh.uv_layers.new(name="UVMap")
    uv.data.foreach_set("uv", [0, 0, 1, 0, 1, 1, 0, 1])
    plane = bpy.data.objects.new("Plane", mesh)
    scene.collection.objects.link(plane)
    material = bpy.data.materials.new("Texture")
    material.use_nodes = True
    nodes = material.node_tree.nodes
    nodes.clear()
    texture = nodes.new("ShaderNodeTexImage")
    texture.image, texture.interpolation, texture.extension = image, "Linear", "EXTEND"
    emission, output = nodes.new("ShaderNodeEmission"), nodes.new("ShaderNodeOutputMaterial")
    material.node_tree.links.new(texture.outputs["Color"], emission.inputs["Color"])
    material.node_tree.links.new(emission.outputs["Emission"], output.inputs["Surface"])
    mesh.materials.append(material)
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    camera.data.type, camera.data.ortho_scale = "ORTHO", 2.0
    camera.location = (0.0, 0.0, 2.0)
    scene.collection.objects.link(camera)
    scene.camera = camera
    scene.render.resolution_x, scene.render.resolution_y = width, 4
    pixels, _seconds = imaging.render_linear(scene, 16, seed=1)
    return pixels[2, :, 0], (np.arange(width) + 0.5) / width, image


def test_a_cycles_render_reads_8_bit_srgb_textures_as_cycles_does(addon, tmp_path):
    """A black texel beside a white one: the hit colours drawn for Cycles match Cycles' own render between them
    (sRGB 0.5 half-way, 0.21 linear), those drawn for the GPU blend linearly (0.5), as EEVEE does."""
    bpy = _blender()
    from curved_glass_reflections.render import hit_colours, scene_batches
    from curved_glass_reflections.render.gpu_context import ensure_gpu
    from curved_glass_reflections.scene.runtime import RUNTIME

    from curved_glass_reflections.benchmark import imaging

    path = tmp_path / "black_white.png"
    imaging.save_png(np.array([[[0.0, 0.0, 0.0, 1.0], [1.0, 1.0, 1.0, 1.0]]]), str(path))  # 8-bit, sRGB
    cycles, u, image = _cycles_row(bpy, path, 64)
    assert not image.is_float and image.colorspace_settings.name.lower().startswith("srgb")
    ensure_gpu()
    between = (u > 0.3) & (u < 0.7)  # between the texels' centres (0.25, 0.75)
    points = np.zeros((int(between.sum()), 3), dtype=np.float32)
    normals = np.tile(np.float32((0.0, 0.0, 1.0)), (len(points), 1))
    uv = np.column_stack((u[between], np.full(len(points), 0.5))).astype(np.float32)
    looks = [scene_batches.SurfaceLook(base_color=(1.0, 1.0, 1.0, 1.0), image=image, unlit=True)]
    lighting = scene_batches.Lighting((0.0, 0.0, 0.0), [], [])
    _cache, pool = RUNTIME.caches()
    drawn = {flag: hit_colours.hit_colours(points, normals, uv, np.zeros(len(points), dtype=np.int64), looks,
                                           lighting, pool, cycles_filtering=flag)[:, 0]
             for flag in (True, False)}
    half_way = np.argmin(np.abs(u[between] - 0.5))
    print(f"\nhalf-way between a black and a white texel: Cycles {cycles[between][half_way]:.3f}, drawn for Cycles "
          f"{drawn[True][half_way]:.3f}, for the GPU {drawn[False][half_way]:.3f}")
    assert np.abs(drawn[True] - cycles[between]).max() < 0.02
    assert abs(drawn[False][half_way] - 0.5) < 0.03
    assert np.abs(drawn[False] - cycles[between]).max() > 0.2


def test_a_cycles_render_of_exact_glass_scores_higher_with_cycles_filtering(addon):
    """R = 200 cm, where the concave glass shows the room's 8-bit grid textures large: the same Exact render,
    drawn for Cycles, against drawn as for EEVEE, both rendered by Cycles against its mirror."""
    bpy = _blender()
    from curved_glass_reflections.benchmark import cases, curvature_scenes, imaging
    from curved_glass_reflections.scene.runtime import RUNTIME
    from curved_glass_reflections.scene.update import update_glass

    scene, glass = curvature_scenes.room_case(200.0, 64, 4, (320, 240))
    reference, _ = cases.with_material(glass, imaging.mirror_material(),
                                       lambda: imaging.render_linear(scene, 16, seed=7))
    mask = imaging.glass_mask(scene, glass)
    cases.facetize(glass, 16, 256)
    glass.curved_glass.correction = "PIXEL"
    scores = {}
    for engine in ("BLENDER_WORKBENCH", "CYCLES"):
        scene.render.engine = engine  # the engine the update draws for
        update_glass(glass, scene, bpy.context.evaluated_depsgraph_get(), for_render=True)
        assert RUNTIME.stats_for(glass.name).rendered == RUNTIME.stats_for(glass.name).groups, "redrawn for it"
        ours, _ = imaging.render_linear(scene, 16, seed=7)
        scores[engine] = imaging.psnr(ours, reference, mask)
    print(f"\nExact, R = 200 cm, 16 panes, Cycles render: drawn for Cycles {scores['CYCLES']:.2f} dB, for the GPU "
          f"{scores['BLENDER_WORKBENCH']:.2f} dB")
    assert scores["CYCLES"] >= scores["BLENDER_WORKBENCH"] + 2.0
