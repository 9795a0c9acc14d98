"""Reflections follow the animation: frame changes, and animation renders."""

import os

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blender_support import fresh_file, image_pixels, select_only  # noqa: E402


def apple_room(addon, resolution=64):
    from curved_glass_reflections import sample_scenes

    fresh_file()
    built = sample_scenes.build("paper_room", radius_cm=80.0, emission_only=True, glass_segments=48)
    scene = bpy.context.scene
    select_only(built["glass"])
    assert bpy.ops.curved_glass.facetize(facets=12, resolution=resolution) == {"FINISHED"}
    return scene, built


ENGINE = os.environ.get("CGR_ENGINE", "BLENDER_WORKBENCH")


def atlas(glass):
    return image_pixels(glass.curved_glass.image).copy()


def test_live_frame_changes_follow_the_falling_apple(addon):
    scene, built = apple_room(addon)
    glass = built["glass"]
    scene.curved_glass.live = True
    scene.frame_set(1)
    high = atlas(glass)
    scene.frame_set(14)
    low = atlas(glass)
    assert np.abs(high - low).max() > 0.2, "the apple moved, so its reflection must"
    scene.frame_set(1)
    assert np.array_equal(atlas(glass), high), "the same frame gives the same reflection"
    scene.curved_glass.live = False
    scene.frame_set(14)
    assert np.array_equal(atlas(glass), high), "with live off, frame changes leave the reflection alone"


def test_animation_render_matches_single_frames(addon, tmp_path):
    scene, built = apple_room(addon, resolution=48)
    scene.curved_glass.live = True
    scene.render.engine = ENGINE
    scene.cycles.samples = 2
    scene.cycles.use_denoising = False
    scene.display.shading.light = "FLAT"
    scene.display.shading.color_type = "TEXTURE"
    scene.render.resolution_x, scene.render.resolution_y = 96, 72
    scene.render.image_settings.file_format = "PNG"
    scene.frame_start, scene.frame_end = 1, 4
    sequence = tmp_path / "seq" / "frame_"
    scene.render.filepath = str(sequence)
    bpy.ops.render.render(animation=True)
    frames = sorted((tmp_path / "seq").glob("frame_*.png"))
    assert len(frames) == 4
    # Frame 3 rendered alone.
    scene.frame_set(3)
    alone = tmp_path / "alone.png"
    scene.render.filepath = str(alone)
    bpy.ops.render.render(write_still=True)

    def pixels(path):
        image = bpy.data.images.load(str(path))
        try:
            return image_pixels(image).copy()
        finally:
            bpy.data.images.remove(image)

    third = pixels(frames[2])
    assert np.array_equal(pixels(alone), third)
    assert not np.array_equal(pixels(frames[0]), third), "frames differ as the apple falls"


def test_a_live_update_does_not_ask_for_another(addon):
    """What a live update writes (atlas, material, UVs, cameras) is not taken for a user edit."""
    from curved_glass_reflections.scene import live, update as scene_update

    scene, built = apple_room(addon)
    glass = built["glass"]
    seen = []

    def record(scene_, depsgraph):
        seen.extend(type(u.id).__name__ for u in depsgraph.updates)

    bpy.app.handlers.depsgraph_update_post.append(record)
    try:
        scene.curved_glass.live = True
        bpy.context.view_layer.update()
        live.reset()
        scene_update.update_all(scene, bpy.context.evaluated_depsgraph_get())
        glass.children[0].location.x += 0.0  # a camera placed again
        bpy.context.view_layer.update()
        assert seen, "the update's writes reach the depsgraph"
        assert not live._requested, f"own writes asked for another update: {sorted(set(seen))}"
        # A user's edits still do: a move, another material's colour, the scene camera's lens
        # (the last two also update the objects that use them).
        def edits():
            yield "the apple moved", lambda: setattr(built["apple"].location, "x", built["apple"].location.x + 0.1)
            apple_material = built["apple"].active_material
            yield "the apple's material", lambda: setattr(apple_material, "diffuse_color", (0.1, 0.9, 0.1, 1.0))
            yield "the camera's lens", lambda: setattr(scene.camera.data, "lens", scene.camera.data.lens + 5.0)

        for label, edit in edits():
            live.reset()
            edit()
            bpy.context.view_layer.update()
            assert live._requested, f"{label}: no live update asked for"
    finally:
        bpy.app.handlers.depsgraph_update_post.remove(record)
        scene.curved_glass.live = False
        live.reset()


def test_changing_what_an_update_may_skip_asks_for_a_live_update(addon):
    """Skip Unseen Panes, Detail Follows Size and Redraw Only Changes: with Live on, each change is drawn.

    Turned off, culling and detail skip nothing: the next live update draws what they skipped
    (the soak found Live's atlas stale after Skip Unseen Panes was turned off).
    """
    from curved_glass_reflections.scene import live

    scene, _built = apple_room(addon)
    settings = scene.curved_glass
    try:
        settings.live = True
        for name in ("use_culling", "use_lod", "use_dirty"):
            live.reset()
            setattr(settings, name, not getattr(settings, name))
            assert live._requested, f"{name}: no live update asked for"
    finally:
        settings.live = False
        for name in ("use_culling", "use_lod", "use_dirty"):
            setattr(settings, name, True)
        live.reset()


def test_live_at_a_camera_marker_draws_for_the_marker_camera(addon):
    """Blender switches to a marker's camera only after the frame change handlers ran: Live draws for it anyway."""
    scene, built = apple_room(addon, resolution=48)
    glass = built["glass"]
    scene.curved_glass.eye = "CAMERA"
    first = scene.camera
    second = bpy.data.objects.new("Camera 2", first.data.copy())
    scene.collection.objects.link(second)
    second.matrix_world = first.matrix_world.copy()
    second.location.x += 0.6
    scene.timeline_markers.new("F01", frame=1).camera = first
    scene.timeline_markers.new("F05", frame=5).camera = second
    scene.curved_glass.live = True
    scene.frame_set(1)
    seen_first = atlas(glass)
    scene.frame_set(5)
    live = atlas(glass)
    assert scene.camera == second
    scene.curved_glass.live = False
    assert bpy.ops.curved_glass.update() == {"FINISHED"}
    assert np.array_equal(live, atlas(glass)), "Live drew frame 5 for another camera than Update does"
    assert np.abs(live - seen_first).max() > 0.05, "the second camera sees another reflection"
    from curved_glass_reflections.scene.runtime import RUNTIME

    scene.frame_set(7)  # after the last marker: still its camera
    assert bpy.ops.curved_glass.update() == {"FINISHED"}
    assert "'Camera 2'" in RUNTIME.stats[glass.name].eye, RUNTIME.stats[glass.name].eye


def test_frames_drawn_ahead_past_the_memory_budget_are_uploaded_from_disk(addon, monkeypatch, capsys):
    from curved_glass_reflections.core import frames_ahead
    from curved_glass_reflections.scene import update
    from curved_glass_reflections.scene.runtime import RUNTIME

    scene, built = apple_room(addon, resolution=48)
    glass = built["glass"]
    frames = [1, 8, 14]
    expected = {}
    for frame in frames:
        scene.frame_set(frame)
        update.update_all(scene, bpy.context.evaluated_depsgraph_get(), for_render=True)
        expected[frame] = atlas(glass)
    monkeypatch.setenv(update.AHEAD_MEMORY_VARIABLE, "0")
    try:
        assert update.prerender_frames(scene, frames) == 3
        ahead = RUNTIME.prerendered
        assert len(ahead.spilled) == 3 and ahead.in_memory == 0
        folder = ahead.spill_folder
        assert len(os.listdir(folder)) == 3
        for frame in reversed(frames):
            scene.frame_current = frame  # no frame change: the upload alone writes the atlas
            assert update.upload_prerendered(scene) == 1
            assert np.array_equal(atlas(glass), expected[frame]), f"frame {frame} came back from disk changed"
    finally:
        RUNTIME.prerendered.clear()
    assert not os.path.exists(folder)
    monkeypatch.setenv(update.AHEAD_MEMORY_VARIABLE, "lots")
    assert update.ahead_memory_bytes() == frames_ahead.MEMORY_BYTES
    assert "CGR_AHEAD_MEMORY_MB='lots' is not a number of megabytes" in capsys.readouterr().out
    monkeypatch.setenv(update.AHEAD_MEMORY_VARIABLE, "512")
    assert update.ahead_memory_bytes() == 512 * 2**20
