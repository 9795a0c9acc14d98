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
    from curved_glass_reflections import compat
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
    compat.enable_nodes(material)  # use_nodes is deprecated from Blender 5.0, where every material has nodes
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
    from curved_glass_reflections.render import hit_colours, scene_batches, surface_looks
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
    looks = [surface_looks.SurfaceLook(base_color=(1.0, 1.0, 1.0, 1.0), image=image, unlit=True)]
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


def test_a_minified_texture_drawn_for_cycles_averages_what_cycles_pixels_do(addon, tmp_path):
    """Noise of 8-bit sRGB texels, two to a pixel each way, seen square on: a pane drawn for Cycles, texel for
    pixel, against Cycles' own render with a box pixel filter (64 samples).

    Cycles' samples fall between texels too, where its lookup between encoded values is darker than either
    texel: the taps are half a texel apart. One lookup at the pixel's centre scored 0.039 here, taps at the
    texels' centres (a texel apart) 0.058, and the GPU's filtering (mipmaps) 0.073."""
    bpy = _blender()
    from curved_glass_reflections.benchmark import cases, imaging
    from curved_glass_reflections.core import atlas, projection
    from curved_glass_reflections.render import atlas_renderer, scene_batches, shaders
    from curved_glass_reflections.render.gpu_context import ensure_gpu
    from curved_glass_reflections.scene.runtime import RUNTIME

    size, texels = 32, 64
    noise = np.random.default_rng(3).random((texels, texels, 1)).repeat(3, axis=2)
    path = tmp_path / "noise.png"
    imaging.save_png(np.concatenate([noise, np.ones((texels, texels, 1))], axis=2), str(path))
    _row, _u, image = _cycles_row(bpy, path, size)
    scene = bpy.context.scene
    camera = scene.camera
    camera.data.type, camera.data.sensor_fit = "PERSP", "HORIZONTAL"
    camera.data.angle = 2.0 * np.arctan(0.5)  # the plane, 2 m wide at 2 m, fills the frame
    scene.render.resolution_x = scene.render.resolution_y = size
    scene.cycles.pixel_filter_type, scene.cycles.filter_width = "BOX", 1.0
    cycles, _seconds = imaging.render_linear(scene, 64, seed=1)
    ensure_gpu()
    depsgraph = bpy.context.evaluated_depsgraph_get()
    cache, pool = RUNTIME.caches()
    items = scene_batches.collect_draw_items(depsgraph, cache, shaders.surface_shader(), set(), {})
    matrix = np.identity(4)
    matrix[2, 3] = 2.0  # looking down -Z at the plane
    view = atlas.TileView(atlas.Tile(0, 0, size, size),
                          projection.VirtualCamera(matrix, -0.5, 0.5, -0.5, 0.5, 0.1, 10.0,
                                                   np.array((0.0, 0.0, 1.0, 1.0)), "WINDOW"))
    lighting, background = scene_batches.scene_lighting(scene, depsgraph), scene_batches.world_color(scene)
    errors = {}
    for flag in (True, False):
        pane, _timings = atlas_renderer.render_atlas(size, size, [view], items, lighting, background, pool,
                                                     cycles_filtering=flag)
        errors[flag] = np.abs(pane[..., :3] - cycles[..., :3]).mean()
    print(f"\nnoise, 2 x 2 texels a pixel: mean |pane - Cycles| drawn for Cycles {errors[True]:.4f}, for the GPU "
          f"{errors[False]:.4f} (the texels' spread {noise.std():.3f})")
    assert errors[True] < 0.012
    assert errors[False] > 2.0 * errors[True]
