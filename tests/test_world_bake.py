"""Worlds the panes cannot draw node by node (a Sky Texture, a Light Path trick), baked by Cycles, against its mirror.

Found by a look at an architect's usual exterior: a world lit by a Sky
Texture (Nishita in Blender 4, the scattering models in 5) was reflected as
the Background socket's unlinked grey, so a glass façade showed a flat grey
sky; a world that shows the camera a backdrop and reflections an HDRI (a
Light Path trick) showed neither. The world is now baked by the same
Blender into an equirectangular sky, once per state of its nodes.
"""

import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blender_support import (  # noqa: E402
    gradient_sky_image,
    mesh_object,
    mirror_comparison,
    render_linear,
    scene_with_camera,
    select_only,
)
from surfaces import cylinder_panel, flat_panel  # noqa: E402

TARGET_DB = 35.0


def _scene():
    scene = scene_with_camera((0.0, -3.0, 0.3))
    scene.render.resolution_x, scene.render.resolution_y = 160, 120
    return scene


def _flat_glass():
    positions, quads = flat_panel(width=2.4, height=1.8, nx=1, ny=1, centre=(0.0, 0.0, 0.3), normal=(0.2, -1.0, 0.4))
    return mesh_object("Glass", positions, quads)


def _world(scene, name):
    from curved_glass_reflections import compat

    world = bpy.data.worlds.new(name)
    compat.enable_nodes(world)
    scene.world = world
    return world, world.node_tree.nodes, world.node_tree.links


def _sky_world(scene, strength=0.3):
    """The Sky Texture as a user adds it (its default model), the sun low and to the side."""
    world, nodes, links = _world(scene, "Sky")
    background = next(n for n in nodes if n.type == "BACKGROUND")
    background.inputs["Strength"].default_value = strength
    sky = nodes.new("ShaderNodeTexSky")
    sky.sun_elevation = math.radians(20.0)
    sky.sun_rotation = math.radians(60.0)
    links.new(sky.outputs["Color"], background.inputs["Color"])
    return world, sky


def _light_path_world(scene):
    """A white backdrop for the camera, an HDRI for everything else: Mix Shader by Is Camera Ray."""
    world, nodes, links = _world(scene, "Backdrop")
    output = next(n for n in nodes if n.type == "OUTPUT_WORLD")
    hdri = next(n for n in nodes if n.type == "BACKGROUND")
    environment = nodes.new("ShaderNodeTexEnvironment")
    environment.image = gradient_sky_image("Gradient Sky")
    links.new(environment.outputs["Color"], hdri.inputs["Color"])
    backdrop = nodes.new("ShaderNodeBackground")
    backdrop.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    mix = nodes.new("ShaderNodeMixShader")
    light_path = nodes.new("ShaderNodeLightPath")
    links.new(light_path.outputs["Is Camera Ray"], mix.inputs["Fac"])
    links.new(hdri.outputs["Background"], mix.inputs[1])
    links.new(backdrop.outputs["Background"], mix.inputs[2])
    links.new(mix.outputs["Shader"], output.inputs["Surface"])
    return world


def _data_counts():
    return {name: len(getattr(bpy.data, name)) for name in
            ("worlds", "images", "scenes", "objects", "cameras", "node_groups", "materials", "libraries")}


@pytest.fixture
def bakes(monkeypatch):
    """The bakes run (world names), the cache emptied first."""
    from curved_glass_reflections.scene import world_bake

    world_bake.forget()
    made = []

    class Counted(world_bake.BakeJob):
        def __init__(self, key, world, *args, **kwargs):
            made.append(world.name)
            super().__init__(key, world, *args, **kwargs)

    monkeypatch.setattr(world_bake, "BakeJob", Counted)
    return made


def test_a_flat_pane_reflects_a_sky_texture_as_cycles_does(addon, bakes):
    from curved_glass_reflections.scene.runtime import RUNTIME

    scene = _scene()
    _sky_world(scene)
    glass = _flat_glass()
    value, ours, reference, mask = mirror_comparison(scene, glass, 1, 256, correction="NONE")
    grey = float(np.abs(reference[mask][:, :3] - reference[mask][:, :3].mean(axis=0)).mean())
    print(f"\nPSNR flat pane under a Sky Texture: {value:.1f} dB over {mask.sum()} px (sky varies by {grey:.3f})")
    assert grey > 0.01, "the reflected sky must vary, or a flat colour would score as well"
    assert value >= TARGET_DB
    assert len(bakes) == 1, bakes
    assert "is reflected from a 1024 x 512 bake by Cycles" in RUNTIME.stats_for(glass.name).note


def test_exact_curved_glass_reflects_a_sky_texture_as_cycles_does(addon, bakes):
    scene = _scene()
    _sky_world(scene)
    positions, quads = cylinder_panel(1.2, chord=2.0, height=1.6, segments=48, axis=(0, 0, 1),
                                      centre=(0.0, 0.0, 0.3), concave=False)
    glass = mesh_object("Glass", positions @ np.diag((1.0, -1.0, 1.0)), quads[:, ::-1])
    for polygon in glass.data.polygons:
        polygon.use_smooth = True
    value, *_ = mirror_comparison(scene, glass, 8, 256, correction="PIXEL")
    print(f"\nPSNR Exact convex panel under a Sky Texture, 8 facets: {value:.1f} dB")
    assert value >= TARGET_DB


def test_a_light_path_backdrop_world_is_reflected_as_reflections_see_it(addon, bakes):
    scene = _scene()
    _light_path_world(scene)
    glass = _flat_glass()
    value, ours, reference, mask = mirror_comparison(scene, glass, 1, 256, correction="NONE")
    print(f"\nPSNR flat pane, Light Path backdrop world: {value:.1f} dB")
    assert value >= TARGET_DB
    assert not np.allclose(ours[mask][:, :3], 1.0, atol=0.05), "the reflection showed the camera's backdrop"


def test_a_still_sky_is_baked_once_and_again_when_it_changes(addon, bakes):
    from curved_glass_reflections.scene.update import update_all

    scene = _scene()
    _world, sky = _sky_world(scene)
    glass = _flat_glass()
    select_only(glass)
    assert bpy.ops.curved_glass.facetize(facets=1, resolution=64) == {"FINISHED"}
    first = render_linear(scene, 4)
    before = _data_counts()  # the glass's own, and the Render Result
    for _ in range(3):
        update_all(scene, bpy.context.evaluated_depsgraph_get())
    assert len(bakes) == 1, "a still sky was baked again"
    sky.sun_rotation += math.radians(150.0)
    sky.sun_elevation = math.radians(5.0)
    update_all(scene, bpy.context.evaluated_depsgraph_get(), for_render=True)
    assert len(bakes) == 2, "a changed sky was not baked again"
    changed = render_linear(scene, 4)
    assert np.abs(changed - first).max() > 0.02, "the reflection did not follow the sky"
    assert _data_counts() == before, "the bake left data in the user's file"


def test_an_animated_sky_is_baked_at_the_frame_drawn(addon, bakes):
    from curved_glass_reflections.scene import world_bake

    scene = _scene()
    world, sky = _sky_world(scene)
    sky.sun_rotation = 0.0
    sky.keyframe_insert("sun_rotation", frame=1)
    sky.sun_rotation = math.radians(180.0)
    sky.keyframe_insert("sun_rotation", frame=11)
    scene.frame_set(6)
    halfway, _note = world_bake.baked_sky(world, scene.frame_current_final, "Sky Texture")
    scene.frame_set(1)
    start, _note = world_bake.baked_sky(world, scene.frame_current_final, "Sky Texture")
    assert len(bakes) == 2
    # The same sky, not animated, with the sun where frame 6 puts it.
    world.node_tree.animation_data_clear()
    sky.sun_rotation = math.radians(90.0)
    still, _note = world_bake.baked_sky(world, 6.0, "Sky Texture")
    assert np.abs(halfway.texels - still.texels).max() < 1e-3 * max(1.0, float(still.texels.max()))
    assert np.abs(start.texels - still.texels).max() > 0.01


def test_a_failed_bake_is_said_and_reflects_the_background_colour(addon, monkeypatch):
    import sys

    from curved_glass_reflections.scene import world_bake
    from curved_glass_reflections.scene.runtime import RUNTIME

    world_bake.forget()
    failing = [sys.executable, "-c", "import sys; print('CGR_BAKE_ERROR: no Cycles here', file=sys.stderr); "
               "sys.exit(1)"]
    monkeypatch.setattr(world_bake, "_command", lambda arguments: failing)
    scene = _scene()
    _sky_world(scene)
    glass = _flat_glass()
    select_only(glass)
    before = _data_counts()
    assert bpy.ops.curved_glass.facetize(facets=1, resolution=64) == {"FINISHED"}
    note = RUNTIME.stats_for(glass.name).note
    assert "The world's Sky Texture could not be baked for reflections (no Cycles here)" in note, note
    after = _data_counts()
    assert after["worlds"] == before["worlds"] and after["scenes"] == before["scenes"]


def test_the_bake_follows_every_edit_of_the_world_and_a_nan_keeps_its_key(addon):
    """Helper 28: a Color Ramp, an RGB or Value node and a NaN left the key as it was, or made a new one each
    update (a NaN equals nothing): a stale bake shown, or a bake without end."""
    from curved_glass_reflections.scene import world_bake

    scene = _scene()
    world, nodes, links = _world(scene, "Gradient")
    background = next(n for n in nodes if n.type == "BACKGROUND")
    ramp = nodes.new("ShaderNodeValToRGB")
    links.new(nodes.new("ShaderNodeTexGradient").outputs["Fac"], ramp.inputs["Fac"])
    links.new(ramp.outputs["Color"], background.inputs["Color"])
    rgb, value = nodes.new("ShaderNodeRGB"), nodes.new("ShaderNodeValue")
    links.new(value.outputs[0], background.inputs["Strength"])
    edits = [lambda: setattr(ramp.color_ramp.elements[1], "color", (0.2, 0.4, 0.9, 1.0)),
             lambda: setattr(ramp.color_ramp.elements[0], "position", 0.3),
             lambda: setattr(rgb.outputs[0], "default_value", (0.9, 0.1, 0.1, 1.0)),
             lambda: setattr(value.outputs[0], "default_value", 2.5)]
    for edit in edits:
        before = world_bake.world_key(world, 1.0)
        edit()
        assert world_bake.world_key(world, 1.0) != before
    background.inputs["Strength"].default_value = float("nan")
    assert world_bake.world_key(world, 1.0) == world_bake.world_key(world, 1.0)


def test_a_world_linked_from_a_library_is_baked(addon, bakes, tmp_path):
    from curved_glass_reflections.scene import world_bake

    scene = _scene()
    world, _sky = _sky_world(scene)
    library = str(tmp_path / "sky_library.blend")
    bpy.data.libraries.write(library, {world})
    scene.world = None
    bpy.data.worlds.remove(world)
    with bpy.data.libraries.load(library, link=True) as (_source, linked):
        linked.worlds = ["Sky"]
    world = linked.worlds[0]
    assert world.library is not None
    scene.world = world
    worlds = len(bpy.data.worlds)
    sky, note = world_bake.baked_sky(world, 1.0, "Sky Texture")
    assert sky is not None, note
    assert float(sky.texels[..., :3].max()) > 0.01
    assert len(bpy.data.worlds) == worlds, "the local copy written for the bake was left behind"


def test_a_bake_leaves_no_folder_behind_and_a_failed_one_is_tried_again(addon, bakes, monkeypatch, tmp_path):
    """Helper 28: the worker's Blender left its own blender_* folder in the temporary folder at every bake."""
    import os
    import sys
    import tempfile

    from curved_glass_reflections.scene import world_bake

    private = tmp_path / "tmp"
    private.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(private))  # where the bakes' folders go, away from others'
    monkeypatch.setenv("TMPDIR", str(private))  # and where the worker's Blender would put its own
    scene = _scene()
    world, _sky = _sky_world(scene)
    # A bake replaced while it runs is stopped: its process and folder go.
    world_bake.BakeJob(("stopped",), world, 1.0, "Sky Texture").stop()
    real = world_bake._command
    failing = [sys.executable, "-c", "import sys; print('CGR_BAKE_ERROR: busy', file=sys.stderr); sys.exit(1)"]
    monkeypatch.setattr(world_bake, "_command", lambda arguments: failing)
    sky, note = world_bake.baked_sky(world, 1.0, "Sky Texture")
    assert sky is None and "(busy)" in note
    monkeypatch.setattr(world_bake, "_command", real)
    assert world_bake.baked_sky(world, 1.0, "Sky Texture")[0] is None, "a failure is kept a while"
    key = world_bake.world_key(world, 1.0)
    world_bake._failed_at[key] -= world_bake.RETRY_S + 1.0
    sky, note = world_bake.baked_sky(world, 1.0, "Sky Texture")
    assert sky is not None, note
    own = os.path.basename(os.path.normpath(bpy.app.tempdir))  # this Blender's own, made on a new file here
    assert [name for name in os.listdir(private) if name != own] == [], f"left behind: {os.listdir(private)}"


def test_a_bake_stopped_for_another_world_is_asked_for_again(addon, bakes, monkeypatch):
    """Helper 29: an Update in one scene stopped the other scene's bake running for Live, and nothing asked for it
    again: that glass stayed on its old sky."""
    from curved_glass_reflections.scene import world_bake

    scene = _scene()
    first, _sky = _sky_world(scene)
    second, second_sky = _sky_world(scene)
    second_sky.sun_elevation = math.radians(50.0)
    asked = []
    monkeypatch.setattr(world_bake, "LISTENERS", [lambda: asked.append(True)])
    shown, note = world_bake.baked_sky(second, 1.0, "Sky Texture", wait=False)
    assert shown is None and "is being baked for reflections" in note
    assert world_bake._job is not None
    sky, _note = world_bake.baked_sky(first, 1.0, "Sky Texture", wait=True)
    assert sky is not None and world_bake._job is None
    assert asked == [True], "Live was not asked to draw the second world again"
    assert world_bake.baked_sky(second, 1.0, "Sky Texture", wait=True)[0] is not None


def test_a_killed_bake_says_so(addon, bakes):
    from curved_glass_reflections.scene import world_bake

    scene = _scene()
    world, _sky = _sky_world(scene)
    job = world_bake.BakeJob(("killed",), world, 1.0, "Sky Texture")
    job.process.kill()
    with pytest.raises(RuntimeError, match="stopped by signal 9"):
        job.finish()


def test_a_bake_removes_the_folders_of_blenders_that_died_baking(addon, bakes, monkeypatch, tmp_path):
    """A Blender killed or crashed while it baked left its bake's folder (about 12 MB) in the temporary folder:
    the next bake removes such folders, and only those of processes that ended."""
    import os
    import subprocess
    import sys
    import tempfile

    from curved_glass_reflections.scene import world_bake

    private = tmp_path / "tmp"
    private.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(private))
    monkeypatch.setenv("TMPDIR", str(private))
    ended = subprocess.Popen([sys.executable, "-c", "pass"])
    ended.wait()  # its pid names no process now
    dead = private / f"{world_bake.FOLDER_PREFIX}{ended.pid}_x1"
    dead.mkdir()
    (dead / "world.blend").write_bytes(b"left behind")
    alive = private / f"{world_bake.FOLDER_PREFIX}{os.getppid()}_x2"  # the process that started this one
    mine = private / f"{world_bake.FOLDER_PREFIX}{os.getpid()}_x3"
    unrelated = private / "cgr_world_notes"
    for folder in (alive, mine, unrelated):
        folder.mkdir()
    scene = _scene()
    world, _sky = _sky_world(scene)
    sky, note = world_bake.baked_sky(world, 1.0, "Sky Texture")
    assert sky is not None, note
    assert not dead.exists(), "the folder of a Blender that ended was left"
    assert alive.exists() and mine.exists() and unrelated.exists(), sorted(os.listdir(private))
