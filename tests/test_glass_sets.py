"""A glass set's settings are the set's: the panel says so and a change reaches every member (issue 15)."""

from types import SimpleNamespace

import pytest

bpy = pytest.importorskip("bpy")

from blender_support import mesh_object, scene_with_camera, select_only  # noqa: E402
from surfaces import flat_panel  # noqa: E402


def two_panel_set():
    scene = scene_with_camera()
    panes = []
    for index in range(2):
        positions, quads = flat_panel(width=0.5, height=0.5, nx=1, ny=1, centre=(-0.4 + 0.8 * index, 0.0, 1.0))
        panes.append(mesh_object(f"Pane {index}", positions, quads))
    select_only(*panes)
    assert bpy.ops.curved_glass.facetize(facets=1, resolution=16) == {"FINISHED"}
    return scene, panes


class RecordingLayout:
    """Enough of UILayout for a panel's draw(): records the labels and properties it shows."""

    def __init__(self, log):
        self.log = log

    def __getattr__(self, name):
        if name.startswith("_"):
            raise AttributeError(name)
        return lambda *args, **kwargs: self._call(name, args, kwargs)

    def _call(self, name, args, kwargs):
        if name == "label":
            self.log.append(("label", kwargs.get("text", "")))
        elif name == "prop":
            self.log.append(("prop", args[1]))
        return RecordingLayout(self.log)


def test_a_setting_changed_on_one_member_applies_to_the_whole_set(addon):
    from curved_glass_reflections.scene.glass_sets import SHARED_SETTINGS, glass_sets, read_settings

    scene, (a, b) = two_panel_set()
    assert a.curved_glass.set_id == b.curved_glass.set_id
    a.curved_glass.reflectivity = 0.3  # from Python, as a script does; the panel's slider sets the same property
    b.curved_glass.tint = (0.2, 0.4, 0.6)
    a.curved_glass.correction = "VERTEX"
    assert b.curved_glass.reflectivity == pytest.approx(0.3)
    assert tuple(a.curved_glass.tint) == pytest.approx((0.2, 0.4, 0.6))
    assert b.curved_glass.correction == "VERTEX"
    assert read_settings([b, a], scene).corrected and read_settings([a, b], scene).corrected
    for name in SHARED_SETTINGS:
        values = {repr(tuple(v) if hasattr(v, "__len__") and not isinstance(v, str) else v)
                  for v in (getattr(a.curved_glass, name), getattr(b.curved_glass, name))}
        assert len(values) == 1, f"{name} differs between the members of a set"
    # The material shows it after an update.
    assert bpy.ops.curved_glass.update() == {"FINISHED"}
    # Turning reflections off on one member turns the set off: no half-drawn set.
    b.curved_glass.enabled = False
    assert not a.curved_glass.enabled and glass_sets(scene) == []


def test_the_look_panel_says_it_edits_the_set(addon):
    from curved_glass_reflections.panels.glass_panel import CURVED_GLASS_PT_look

    scene, (a, b) = two_panel_set()
    bpy.context.view_layer.objects.active = a
    log = []
    CURVED_GLASS_PT_look.draw(SimpleNamespace(layout=RecordingLayout(log)), bpy.context)
    labels = " ".join(text for kind, text in log if kind == "label")
    assert "Glass set of 2 objects" in labels, labels
    assert ("prop", "reflectivity") in log


def test_cli_errors_name_the_program_once_and_frames_follow_the_scene_step(addon, capsys):
    from curved_glass_reflections import cli_commands

    assert cli_commands.main(["render"]) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("curved_glass: error: ") and err[0].count("curved_glass") == 2, err
    assert "curved_glass render --help" in err[0]
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end, scene.frame_step = 1, 10, 3
    assert list(cli_commands.scene_frames(scene)) == [1, 4, 7, 10]
    assert list(cli_commands.parse_frames("2-8", scene)) == [2, 5, 8]
    scene.frame_step = 1


def test_a_set_shows_another_sets_tint_as_it_is_now(addon):
    """Set A reflects set B's glass. B's tint changed: one update draws A with B's new tint, although A is drawn
    before B's own update gives B's material that tint (the soak found A stale: seed 20240607, step 6596)."""
    import numpy as np

    from curved_glass_reflections.scene.glass_objects import glass_objects
    from curved_glass_reflections.scene.glass_sets import drawing_order, glass_sets
    from curved_glass_reflections.scene.update import update_all

    scene = scene_with_camera()
    scene.world = bpy.data.worlds.new("World")
    scene.world.color = (0.8, 0.8, 0.8)  # the ambient light, and the background
    a = mesh_object("A pane", *flat_panel(width=0.6, height=0.6, nx=1, ny=1, centre=(0.0, 0.0, 1.0)))
    b = mesh_object("B pane", *flat_panel(width=0.5, height=0.5, nx=1, ny=1, centre=(0.0, -1.5, 1.0), normal=(0, 1, 0)))
    for pane in (a, b):
        select_only(pane)
        assert bpy.ops.curved_glass.facetize(facets=1, resolution=32) == {"FINISHED"}
    assert a.curved_glass.set_id != b.curved_glass.set_id
    order = [members[0].name for members in drawing_order(glass_sets(scene, glass_objects(scene)))]
    assert order == ["A pane", "B pane"], "A is drawn first: B's material is behind when A is drawn"

    def atlas(obj):
        image = obj.curved_glass.image
        pixels = np.empty(image.size[0] * image.size[1] * 4, dtype=np.float32)
        image.pixels.foreach_get(pixels)
        return pixels

    update_all(scene, bpy.context.evaluated_depsgraph_get())
    before = atlas(a)
    b.curved_glass.tint = (0.9, 0.1, 0.1)
    update_all(scene, bpy.context.evaluated_depsgraph_get())
    once = atlas(a)
    update_all(scene, bpy.context.evaluated_depsgraph_get())
    twice = atlas(a)
    # B is faint in A (its tint at 30%, drawn at a quarter, lit by the world: 0.003 where bpy 5.3's world
    # keeps its default node colour, 0.05, and 0.05 with this world's 0.8); untouched texels differ by 0.
    assert np.abs(twice - before).max() > 1e-3, "A does not show B's glass at all"
    assert np.array_equal(once, twice), "A showed B's old tint after the update that changed it"


def _set_back_facade(metres_per_unit):
    """12 coplanar panels 1.2 x 2.5 m, each set back 0-2 mm (site tolerance), in a file of that Unit Scale,
    facetized as one set; the reflection cameras made."""
    import numpy as np

    scene = scene_with_camera(location=(0.0, -6.0 / metres_per_unit, 1.2 / metres_per_unit))
    scene.unit_settings.scale_length = metres_per_unit
    rng = np.random.default_rng(1)
    panels = []
    for index in range(12):
        positions, quads = flat_panel(width=1.19 / metres_per_unit, height=2.5 / metres_per_unit, nx=1, ny=1,
                                      centre=((-6.6 + 1.2 * index) / metres_per_unit,
                                              rng.uniform(0.0, 0.002) / metres_per_unit, 1.25 / metres_per_unit))
        panels.append(mesh_object(f"Panel {index}", positions, quads))
    select_only(*panels)
    assert bpy.ops.curved_glass.facetize(facets=1, resolution=16) == {"FINISHED"}
    return scene, len({item.camera.name for obj in panels for item in obj.curved_glass.facet_data})


def test_coplanar_distance_is_a_length_whatever_the_unit_scale(addon):
    """Found by a newcomer run: Coplanar Distance was 0.005 units, so a millimetre file's panels set back a
    millimetre or two shared no camera (11 cameras and 4 times the update time, against one in metres), and
    5 mm could not be typed there (the limit was 1 unit). It is now 5 mm (at most 1 m) in any file's units."""
    scene, metres = _set_back_facade(1.0)
    assert scene.curved_glass.share_distance == pytest.approx(0.005)
    scene, millimetres = _set_back_facade(0.001)
    settings = scene.curved_glass
    assert settings.share_distance == pytest.approx(5.0)  # 5 mm, in the file's units
    assert metres == millimetres == 1
    settings.share_distance = 20.0
    assert settings.share_distance == pytest.approx(20.0)
    settings.share_distance = 5000.0
    assert settings.share_distance == pytest.approx(1000.0)  # at most 1 m
    settings.property_unset("share_distance_set")
    assert settings.share_distance == pytest.approx(5.0)  # as Reset to Default leaves it (a second newcomer run: 0)
    settings.share_distance = 800.0
    scene.unit_settings.scale_length = 1.0  # 800 units are 800 m now: still at most 1 m
    assert settings.share_distance == pytest.approx(1.0)
    scene.unit_settings.scale_length = 0.001
    settings.share_distance = -3.0  # typed below 0: none, not the default
    assert settings.share_distance == 0.0
    settings.share_distance = settings.bl_rna.properties["share_distance"].default  # Reset to Default
    assert settings.share_distance == pytest.approx(5.0)
    settings.share_distance_set = -1.0
    settings["share_distance"] = 0.01  # as a file saved by an earlier version holds the setting
    assert settings.share_distance == pytest.approx(0.01)
