"""The command line on files someone else saved: one error line and a non-zero exit, or a note, never a traceback."""

import pytest

bpy = pytest.importorskip("bpy")

from blender_support import fresh_file, mesh_object, scene_with_camera, select_only  # noqa: E402
from surfaces import cylinder_panel  # noqa: E402


def _error_line(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("curved_glass: error: "), err
    return err[0]


def _saved_glass_without_camera(tmp_path):
    """A file with facetized glass whose camera was deleted afterwards (as a colleague might send it)."""
    scene = scene_with_camera()
    cam = scene.camera
    positions, quads = cylinder_panel(1.0, segments=6)
    glass = mesh_object("Glass", positions, quads)
    glass.location = (0.0, 2.0, 1.0)
    select_only(glass)
    assert bpy.ops.curved_glass.facetize(facets=4, resolution=16) == {"FINISHED"}
    bpy.data.objects.remove(cam)
    path = tmp_path / "no_camera.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    return path


def test_bake_without_a_camera_is_one_error_line(addon, tmp_path, capsys):
    from curved_glass_reflections import cli_commands

    path = _saved_glass_without_camera(tmp_path)
    capsys.readouterr()
    assert cli_commands.main(["bake", str(path), "--frames", "1", "--out", str(tmp_path / "bake")]) == 1
    assert "no camera" in _error_line(capsys)
    assert not any((tmp_path / "bake").iterdir()), "a refused bake wrote frames"


def test_render_refuses_samples_below_one_and_names_every_engine(addon, tmp_path, capsys):
    from curved_glass_reflections import cli_commands

    fresh_file()
    scene = bpy.context.scene
    scene.camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(scene.camera)
    path = tmp_path / "plain.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    capsys.readouterr()
    out = str(tmp_path / "frames")
    assert cli_commands.main(["render", str(path), "--frames", "1", "--out", out, "--samples", "-3"]) == 1
    assert "--samples must be 1 or more, not -3" in _error_line(capsys)
    assert cli_commands.main(["render", str(path), "--frames", "1", "--out", out, "--engine", "FOO"]) == 1
    line = _error_line(capsys)
    for engine in ("CYCLES", "BLENDER_WORKBENCH"):
        assert engine in line, line


def test_a_missing_texture_gets_a_note(addon, tmp_path, capsys):
    from curved_glass_reflections import cli_commands, compat

    fresh_file()
    material = bpy.data.materials.new("Wall")
    compat.enable_nodes(material)  # use_nodes is deprecated from Blender 5.0, where every material has nodes
    for name in ("Wall Texture", "Packed Texture"):
        node = material.node_tree.nodes.new("ShaderNodeTexImage")
        node.image = bpy.data.images.new(name, 4, 4)
        if name == "Packed Texture":
            node.image.pack()  # packed: it renders wherever the file goes, no note
        else:
            node.image.filepath = "//textures/missing_wall.png"
            node.image.source = "FILE"
    mesh_object("Wall", *cylinder_panel(1.0, segments=2)).data.materials.append(material)
    capsys.readouterr()
    assert cli_commands.missing_images() == ["Wall Texture"]
    cli_commands.note_missing_images("colleague.blend")
    assert "'Wall Texture'" in capsys.readouterr().out


def test_the_command_line_leaves_nothing_in_the_temporary_folder(tmp_path):
    """A bpy process ends with os._exit (bpy can hang in its shutdown), past Blender's own clean-up: the
    command line removes Blender's session folder itself, on a refused command as on any other."""
    import os
    import pathlib
    import subprocess
    import sys

    cli = pathlib.Path(__file__).resolve().parents[1] / "tools" / "cgr.py"
    private = tmp_path / "tmp"
    private.mkdir()
    env = {**os.environ, "TMPDIR": str(private), "TEMP": str(private), "TMP": str(private)}
    done = subprocess.run([sys.executable, str(cli), "render", str(tmp_path / "missing.blend"), "--frames", "1",
                           "--out", str(tmp_path / "frames")], env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode != 0, done.stdout + done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    left = sorted(p.name for p in private.iterdir() if not p.name.startswith("cgr-cli-"))  # the import link stays
    assert left == [], left


def _newer_header(header):
    """(header, a saved file's first bytes, with its version put past this Blender's, and that version as the
    command line writes it): the most either layout holds, 9.99 before 5.0 and 99.0 from it."""
    from curved_glass_reflections.core import blend_header

    assert blend_header.header_version(header) == tuple(bpy.app.version[:2]), header
    if header[7:8].isdigit():  # "BLENDER17-01v0503"
        newer = header[:13] + b"9900" + header[17:]
    else:  # "BLENDER-v402"
        newer = header[:9] + b"999" + header[12:]
    major, minor = blend_header.header_version(newer)
    return newer, f"{major}.{minor}"


def test_a_file_from_a_newer_blender_is_named_so(addon, tmp_path, capsys):
    """Blender opens a newer file of its own layout with a warning, and one of 5.0's layout not at all ("not
    a blend file"): the command line says which Blender saved it, as a note or as its one error line."""
    from curved_glass_reflections import cli_commands

    scene = scene_with_camera()
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 16, 12, 100
    saved = tmp_path / "saved.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(saved), copy=True, compress=False)
    data = saved.read_bytes()
    header, version = _newer_header(data[:17])
    newer = tmp_path / "newer.blend"
    newer.write_bytes(header + data[17:])
    capsys.readouterr()
    code = cli_commands.main(["render", str(newer), "--frames", "1", "--out", str(tmp_path / "frames"),
                              "--engine", "BLENDER_WORKBENCH"])
    captured = capsys.readouterr()
    if code == 0:
        assert f"was saved by Blender {version}, newer than this one" in captured.out, captured.out
        assert (tmp_path / "frames").is_dir() and any((tmp_path / "frames").iterdir()), "no frame rendered"
    else:
        assert f"saved by Blender {version}, which this Blender" in _error_line_of(captured.err)
    # A header alone (the rest of the file lost): Blender cannot read it, and the version is still named.
    cut = tmp_path / "cut.blend"
    cut.write_bytes(header + b"\x00" * 64)
    assert cli_commands.main(["render", str(cut), "--frames", "1", "--out", str(tmp_path / "frames")]) == 1
    line = _error_line_of(capsys.readouterr().err)
    assert f"saved by Blender {version}, which this Blender" in line and "or newer" in line, line


def _error_line_of(err):
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("curved_glass: error: "), lines
    return lines[0]
