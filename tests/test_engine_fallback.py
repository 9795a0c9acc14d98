"""Without a GPU: reflections rendered camera by camera with the scene's render engine.

A real machine without OpenGL cannot be had under the bpy module (bpy
crashes in its own EGL set-up when no EGL vendor exists), so the fallback
is forced with CGR_FORCE_ENGINE_FALLBACK=1, or ensure_gpu is made to raise
GPUUnavailable as it does where the GPU cannot be brought up.
"""

import time

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blender_support import fresh_file, image_pixels, psnr, select_only  # noqa: E402

# Minimum PSNR of the engine's atlas against the GPU's (8 cameras, 32 px
# tiles, Cycles CPU 16 spp), for two set-ups, measured on bpy 4.5:
# "exact": no image textures and a 0.01 px pixel filter, so Cycles samples
# pixel centres as the GPU does: 60.0 dB (58 dB with 4 cameras at 48 px, 66 dB
# at 128 px): the frusta match to the pixel. "default": the room's grid
# textures and Cycles' 1.5 px filter: 27.9 dB (27.7 at 48 px, 28.3 at 64 spp),
# the difference being texture filtering and anti-aliasing (31.7 dB without
# textures). A 3 px shift of the same atlas scores 12-13 dB.
MIN_PSNR_DB = {"exact": 50.0, "default": 25.0}


def room(segments=16, facets=8, resolution=32):
    from curved_glass_reflections import sample_scenes

    fresh_file()
    built = sample_scenes.build("paper_room", radius_cm=80.0, emission_only=True, glass_segments=segments)
    scene = bpy.context.scene
    select_only(built["glass"])
    assert bpy.ops.curved_glass.facetize(facets=facets, resolution=resolution) == {"FINISHED"}
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 16
    scene.cycles.use_denoising = False
    scene.cycles.use_adaptive_sampling = False
    scene.frame_set(9)  # the apple is in the glass
    return scene, built["glass"]


def scene_state(scene):
    """Everything the fallback may touch, and what exists."""
    r = scene.render
    im = r.image_settings
    return {
        "camera": scene.camera.name if scene.camera else None,
        "render": (r.engine, r.resolution_x, r.resolution_y, r.resolution_percentage, r.pixel_aspect_x,
                   r.pixel_aspect_y, r.filepath, r.use_border, r.use_stamp, r.use_compositing, r.use_sequencer,
                   r.use_multiview, r.film_transparent),
        "format": (im.file_format, im.color_depth, im.color_mode, im.exr_codec, im.color_management),
        "exposure": scene.cycles.film_exposure,
        "samples": scene.cycles.samples,
        "hide_render": {o.name: o.hide_render for o in bpy.data.objects},
        "data": {kind: sorted(i.name for i in getattr(bpy.data, kind))
                 for kind in ("objects", "cameras", "images", "meshes", "materials", "collections")},
        "frame": scene.frame_current,
    }


def built_apple(scene):
    return next(o.name for o in scene.objects if o.type == "MESH" and "Apple" in o.name)


def gpu_atlas(glass, scene):
    from curved_glass_reflections.scene import draw as scene_draw

    frame = scene_draw.render_glass(glass, scene, bpy.context.evaluated_depsgraph_get(), dirty=False)
    return frame.pixels.copy(), frame


def tile_mask(frame, shape):
    mask = np.zeros(shape[:2], dtype=bool)
    for _group, _camera, t in frame.cameras:
        mask[t.y:t.y + t.height, t.x:t.x + t.width] = True
    return mask


def strip_textures():
    for mat in bpy.data.materials:
        if mat.node_tree is not None:
            for node in [n for n in mat.node_tree.nodes if n.type == "TEX_IMAGE"]:
                mat.node_tree.nodes.remove(node)


@pytest.mark.parametrize("setup", ["exact", "default"])
def test_forced_fallback_matches_the_gpu_atlas_and_restores_the_scene(addon, monkeypatch, capfd, setup):
    from curved_glass_reflections.scene.runtime import RUNTIME

    scene, glass = room()
    if setup == "exact":
        strip_textures()
        scene.cycles.filter_width = 0.01
    # User settings the fallback must change while it renders, and give back.
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 333, 222, 50
    scene.render.filepath = "//user/out_"
    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_depth = "16"
    scene.render.film_transparent = True
    scene.cycles.film_exposure = 1.7
    reference, frame = gpu_atlas(glass, scene)
    before = scene_state(scene)
    capfd.readouterr()

    monkeypatch.setenv("CGR_FORCE_ENGINE_FALLBACK", "1")
    start = time.perf_counter()
    assert bpy.ops.curved_glass.update() == {"FINISHED"}
    elapsed = time.perf_counter() - start
    captured = capfd.readouterr()
    out = captured.out + captured.err
    monkeypatch.delenv("CGR_FORCE_ENGINE_FALLBACK")

    assert scene_state(scene) == before, "the fallback left the scene changed"
    assert "Render Result" not in bpy.data.images
    cameras = len(frame.cameras)
    assert f"reflections rendered with Cycles, {cameras} cameras, slow" in out, out
    assert "slow" in RUNTIME.stats_for(glass.name).note
    ours = image_pixels(glass.curved_glass.image)
    assert ours.shape == reference.shape and np.isfinite(ours).all()
    assert (ours[..., 3] == 1.0).all()
    mask = tile_mask(frame, ours.shape)
    value = psnr(ours, reference, mask)
    shifted = psnr(np.roll(ours, 3, axis=1), reference, mask)
    print(f"\nengine fallback ({setup}: Cycles 16 spp) vs GPU atlas: {value:.1f} dB over {mask.sum()} px "
          f"({cameras} cameras, {elapsed:.2f} s; shifted by 3 px: {shifted:.1f} dB)")
    assert value >= MIN_PSNR_DB[setup]
    assert shifted < value - 4, "the comparison must be able to fail"

    # Back on the GPU: every group is drawn again, and the atlas is the GPU's.
    assert bpy.ops.curved_glass.update() == {"FINISHED"}
    assert np.array_equal(image_pixels(glass.curved_glass.image), reference)
    assert RUNTIME.stats_for(glass.name).note == ""


def test_without_gpu_cycles_renders_on_frame_changes_only(addon, monkeypatch):
    from curved_glass_reflections.render.gpu_context import GPUUnavailable
    from curved_glass_reflections.scene import live, renderers
    from curved_glass_reflections.scene import update as scene_update
    from curved_glass_reflections.scene.render_state import STATE
    from curved_glass_reflections.scene.runtime import RUNTIME

    scene, glass = room()
    scene.render.engine = "BLENDER_WORKBENCH"  # needs OpenGL: Cycles stands in

    def no_gpu():
        raise GPUUnavailable("no OpenGL here (test)")

    monkeypatch.setattr(renderers, "ensure_gpu", no_gpu)
    monkeypatch.setattr(RUNTIME, "gpu_fallback", False)
    scene.curved_glass.live = True
    try:
        scene.frame_set(1)
        assert RUNTIME.gpu_fallback
        assert "No GPU: reflections rendered with Cycles" in RUNTIME.stats_for(glass.name).note
        assert scene.render.engine == "BLENDER_WORKBENCH"
        high = image_pixels(glass.curved_glass.image).copy()
        # A viewport edit: the throttled update does not render with the engine.
        bpy.data.objects[built_apple(scene)].location.x += 0.3
        live._timer_update()
        assert np.array_equal(image_pixels(glass.curved_glass.image), high)
        assert "frame changes only" in RUNTIME.stats_for(glass.name).note
        # A frame change does (frame 9: the apple is in the glass).
        scene.frame_set(9)
        assert not np.array_equal(image_pixels(glass.curved_glass.image), high)
        # Inside a render the engine cannot render: a clear error, no crash.
        monkeypatch.setattr(STATE, "render_running", True)
        results = scene_update.update_all(scene, bpy.context.evaluated_depsgraph_get())
        assert "while Blender renders" in results[glass.name]
    finally:
        scene.curved_glass.live = False


def test_a_failing_engine_render_is_reported_and_leaves_the_scene_as_it_was(addon, monkeypatch):
    from curved_glass_reflections.render import engine_fallback

    scene, glass = room()
    atlas = image_pixels(glass.curved_glass.image).copy()
    before = scene_state(scene)
    calls = []

    def broken(path):
        calls.append(path)
        raise engine_fallback.EngineRenderError("the disk is full (test)")

    monkeypatch.setattr(engine_fallback, "_read_exr", broken)
    monkeypatch.setenv("CGR_FORCE_ENGINE_FALLBACK", "1")
    # In background mode an operator's error report raises.
    with pytest.raises(RuntimeError, match="rendering the reflections failed: the disk is full"):
        bpy.ops.curved_glass.update()
    assert len(calls) == 1, "it stops at the first failure"
    assert scene_state(scene) == before
    assert "Render Result" not in bpy.data.images
    assert np.array_equal(image_pixels(glass.curved_glass.image), atlas), "the atlas keeps its last reflection"


def test_cameras_render_with_the_engine_samples_setting_not_the_scenes(addon, monkeypatch):
    """A final-quality sample count is not spent on every small reflection camera, and is given back."""
    scene, glass = room(segments=8, facets=2, resolution=16)
    scene.cycles.samples = 4096
    scene.curved_glass.fallback_samples = 2
    seen = []

    def record(render_scene, *_args):
        seen.append(render_scene.cycles.samples)

    bpy.app.handlers.render_pre.append(record)
    monkeypatch.setenv("CGR_FORCE_ENGINE_FALLBACK", "1")
    try:
        assert bpy.ops.curved_glass.update() == {"FINISHED"}
    finally:
        bpy.app.handlers.render_pre.remove(record)
    assert seen and set(seen) == {2}, f"samples seen by the reflection renders: {seen}"
    assert scene.cycles.samples == 4096, "the scene's own sample count is given back"
