# SPDX-License-Identifier: GPL-3.0-or-later
"""Batch renders in the real Blender: the `curved_glass` CLI and `blender -b -a`.

The scene is the paper room, facetized with 12 panes of 64 px by
``blender -b --command curved_glass sample paper_room --facetize``, then set
to Workbench with texture colour (tests/real_blender/scripts/
prepare_batch_scene.py): Workbench renders 320x240 in a fraction of a
second on software GL, where EEVEE's first render takes most of a minute and
this Blender's Cycles has no denoiser.

The apple falls behind the camera: it is never in view directly, only by
reflection in the window. So whatever changes between frames must lie inside
the glass's bounding box on the image, and does not change at all when the
reflections are not updated (static.blend, live updates off). (Workbench
maps the atlas with the glass's active UV map, not the add-on's; while
test_workbench_texture_mode_shows_mapped_reflection fails, these renders show
the atlas's tiles rather than the mapped reflection, which changes nothing
in what is compared here.)

GPU drawing in `blender -b`: without a display Blender 4.3 creates its GPU
context through EGL, and the provisioned chroot has Mesa's EGL driver but not
libEGL.so.1 (libegl1), so such runs abort ("Couldn't open libEGL.so.1").
Commands that draw (reflections, and Workbench itself) therefore run with an
X display (Xvfb), where Blender uses GLX; they are still background (-b)
runs. The bad-input checks run without one.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from process_report import report

np = pytest.importorskip("numpy")

SCRIPTS = Path(__file__).resolve().parent / "scripts"
FACETS, RESOLUTION = 12, 64
SEQUENCE = range(1, 13)
# Renders of the same frame of the same file are compared pixel by pixel:
# the PNG bytes differ (Blender writes the render date and time into them),
# the pixels must not. Largest allowed difference per channel (0-255):
PIXEL_TOLERANCE = 0
# Pixels of the glass that must change between frame 1 (apple high) and
# frame 12 (apple low): the apple's reflection covers about a hundred.
MIN_CHANGED_PIXELS = 20
# The glass's box on the image is its projected vertices' bounds; anti-aliased
# edge pixels may reach this many pixels further.
BOX_MARGIN = 2
GPU = {"xvfb": True}  # see the module docstring

TIMINGS: dict[str, float] = {}


def _timed(session, name, args, timeout=240, **kwargs):
    start = time.perf_counter()
    proc = session.run(args, timeout=timeout, **kwargs)
    TIMINGS[name] = time.perf_counter() - start
    return proc


@pytest.fixture(scope="module", autouse=True)
def _report_timings():
    yield
    if TIMINGS:
        print("\nreal-Blender batch timings: " + ", ".join(f"{k} {v:.1f} s" for k, v in TIMINGS.items()))


def _pixels(session, path) -> "np.ndarray":
    width, height, channels, rows = session.decode_png(path)
    return np.frombuffer(b"".join(rows), np.uint8).reshape(height, width, channels)[..., :3].astype(np.int16)


def _diff(session, a, b) -> "np.ndarray":
    """Per-pixel largest channel difference of two PNGs of the same size."""
    pa, pb = _pixels(session, a), _pixels(session, b)
    assert pa.shape == pb.shape, f"{a} is {pa.shape}, {b} is {pb.shape}"
    return np.abs(pa - pb).max(axis=2)


def _assert_same_pixels(session, a, b):
    d = _diff(session, a, b)
    changed = int((d > PIXEL_TOLERANCE).sum())
    assert changed == 0, (f"{a} and {b} should show the same frame: {changed} pixels differ "
                          f"by more than {PIXEL_TOLERANCE} (largest difference {int(d.max())})")


def _changed_box(d):
    ys, xs = np.nonzero(d)
    return (int(xs.min()), int(ys.min()), int(xs.max()), int(ys.max())) if len(xs) else None


def _assert_reflection_moves(session, first, last, box):
    """Pixels change between the two frames, and only inside the glass."""
    x0, y0, x1, y1 = box
    d = _diff(session, first, last)
    inside = np.zeros(d.shape, bool)
    inside[max(0, y0 - BOX_MARGIN):y1 + 1 + BOX_MARGIN, max(0, x0 - BOX_MARGIN):x1 + 1 + BOX_MARGIN] = True
    changed_inside = int((d[inside] > 0).sum())
    changed_outside = int((d[~inside] > 0).sum())
    assert changed_inside >= MIN_CHANGED_PIXELS, (
        f"the glass of {first} and {last} hardly differs ({changed_inside} pixels): "
        "the reflection of the falling apple did not move")
    assert changed_outside == 0, (
        f"{changed_outside} pixels outside the glass {box} differ between {first} and {last} "
        f"(changes span {_changed_box(d)}); only the reflection should change")
    return changed_inside


# --------------------------------------------------------------------------
# the scene
# --------------------------------------------------------------------------

@pytest.fixture(scope="module")
def batch(installed_addon, tmp_path_factory):
    """The facetized sample, made with the CLI; falls back to the sample
    without --facetize plus scripts/facetize_sample.py when the CLI flag
    fails (test_sample_facetize_cli reports that)."""
    session = installed_addon
    assert session.install.returncode == 0, "the extension did not install:\n" + report(session.install)
    root = tmp_path_factory.mktemp("batch", numbered=True)
    facetized = root / "S.blend"
    cli = _timed(session, "sample --facetize",
                 ["-b", "--command", "curved_glass", "sample", "paper_room", "--out", facetized,
                  "--facetize", "--facets", FACETS, "--resolution", RESOLUTION], **GPU)
    fallback = None
    if cli.returncode != 0 or not facetized.is_file():
        plain = root / "plain.blend"
        proc = session.run(["-b", "--command", "curved_glass", "sample", "paper_room", "--out", plain],
                           timeout=120)
        assert proc.returncode == 0, "even the plain sample failed:\n" + report(proc)
        fallback = _timed(session, "facetize (fallback)",
                          ["-b", plain, "--python-exit-code", "1", "--python", SCRIPTS / "facetize_sample.py",
                           "--", facetized, FACETS, RESOLUTION], timeout=120, **GPU)
        assert fallback.returncode == 0 and facetized.is_file(), "facetizing the sample failed:\n" + report(fallback)
    prep = _timed(session, "prepare", ["-b", facetized, "--python-exit-code", "1",
                                       "--python", SCRIPTS / "prepare_batch_scene.py", "--", root],
                  timeout=120, **GPU)  # frame_set with live updates on draws
    assert prep.returncode == 0, report(prep)
    info = json.loads((root / "scene.json").read_text())
    assert info["live"] is True, f"the sample with --facetize should have live updates on: {info}"
    assert info["facets"] == FACETS, info
    assert info["static_atlas_packed"] and info["scene_atlas_packed"], (
        f"the reflection atlas was not packed into the prepared files: {info}")
    return {"session": session, "root": root, "cli": cli, "fallback": fallback, "info": info,
            "scene": root / "scene.blend", "static": root / "static.blend"}


@pytest.fixture(scope="module")
def sequence(batch):
    """`curved_glass render --frames 1-12`: the 12 frames, rendered once for the module."""
    session, out = batch["session"], batch["root"] / "sequence"
    proc = _timed(session, "render --frames 1-12",
                  ["-b", "--command", "curved_glass", "render", batch["scene"], "--frames", "1-12",
                   "--out", out, "--engine", "BLENDER_WORKBENCH"], **GPU)
    return proc, out


def test_sample_facetize_cli(batch):
    cli = batch["cli"]
    assert cli.returncode == 0, "`curved_glass sample paper_room --facetize` failed:\n" + report(cli)
    assert "curved_glass: wrote paper_room to" in cli.stdout, report(cli)
    assert "Traceback" not in cli.stderr, report(cli)


# --------------------------------------------------------------------------
# (a) the CLI's render
# --------------------------------------------------------------------------

def test_cli_render_sequence(batch, sequence):
    session = batch["session"]
    proc, out = sequence
    assert proc.returncode == 0, report(proc)
    assert f"wrote {len(SEQUENCE)} frames to {out}" in proc.stdout, report(proc)
    frames = sorted(p.name for p in out.iterdir())
    assert frames == [f"frame_{n:04d}.png" for n in SEQUENCE], frames
    width, height = batch["info"]["resolution"]
    for name in frames:
        w, h, _channels, _rows = session.decode_png(out / name)
        assert (w, h) == (width, height), f"{name} is {w}x{h}"
    stats = session.png_stats(out / "frame_0001.png")
    assert not stats.blank and stats.distinct_colours >= 64, stats
    _assert_reflection_moves(session, out / "frame_0001.png", out / "frame_0012.png",
                             batch["info"]["glass_box"])


def test_without_updates_frames_do_not_change(batch, sequence):
    """The control: with live updates off the frames show the atlas saved in
    the file (frame 1's), so frame 12 equals frame 1 (the apple itself is
    out of view), and both equal the CLI's frame 1."""
    session, out = batch["session"], batch["root"] / "static"
    proc = _timed(session, "static -f 1,12",
                  ["-b", batch["static"], "-o", out / "f_####", "-f", "1,12"], timeout=120, **GPU)
    assert proc.returncode == 0, report(proc)
    assert "curved_glass: Live is off: every frame of this render shows the reflections as last drawn" in proc.stdout, \
        report(proc)
    _assert_same_pixels(session, out / "f_0001.png", out / "f_0012.png")
    if sequence[0].returncode == 0:
        _assert_same_pixels(session, out / "f_0001.png", sequence[1] / "frame_0001.png")


def test_cli_single_frame_matches_sequence(batch, sequence):
    session, out = batch["session"], batch["root"] / "single"
    assert sequence[0].returncode == 0, "the sequence did not render:\n" + report(sequence[0])
    proc = _timed(session, "render --frames 1",
                  ["-b", "--command", "curved_glass", "render", batch["scene"], "--frames", "1",
                   "--out", out, "--engine", "BLENDER_WORKBENCH"], **GPU)
    assert proc.returncode == 0, report(proc)
    assert sorted(p.name for p in out.iterdir()) == ["frame_0001.png"]
    _assert_same_pixels(session, out / "frame_0001.png", sequence[1] / "frame_0001.png")


# --------------------------------------------------------------------------
# (b) Blender's own animation render, `blender -b FILE -a`
# --------------------------------------------------------------------------

def _animation(batch, name, pre_args=(), drawn_ahead=False):
    """drawn_ahead: the render_init handler draws the frames ahead, and says how many: all four of -a, and of
    -f 3 that frame alone (drawing the whole range for a still took minutes on long ranges)."""
    session, root = batch["session"], batch["root"]
    anim, single = root / f"{name}_anim", root / f"{name}_single"
    proc = _timed(session, f"{name} -a 1-4",
                  ["-b", batch["scene"], *pre_args, "-o", anim / "f_####", "-s", 1, "-e", 4, "-a"], **GPU)
    assert proc.returncode == 0, "`blender -b scene.blend -o ... -s 1 -e 4 -a` failed:\n" + report(proc)
    frames = sorted(p.name for p in anim.iterdir()) if anim.is_dir() else []
    assert frames == [f"f_{n:04d}.png" for n in range(1, 5)], frames
    if drawn_ahead:
        assert "curved_glass: reflections drawn ahead for 4 frames of the render" in proc.stdout, report(proc)
    proc = _timed(session, f"{name} -f 3", ["-b", batch["scene"], *pre_args, "-o", single / "f_####", "-f", 3], **GPU)
    assert proc.returncode == 0, "`blender -b scene.blend -o ... -f 3` failed:\n" + report(proc)
    if drawn_ahead:
        assert "curved_glass: reflections drawn for 1 frame of the render" in proc.stdout, report(proc)
    _assert_same_pixels(session, anim / "f_0003.png", single / "f_0003.png")
    # Reflections were drawn per frame, not once: the apple moved in the glass.
    _assert_reflection_moves(session, anim / "f_0001.png", anim / "f_0004.png", batch["info"]["glass_box"])
    return anim


def test_animation_render(batch, sequence):
    anim = _animation(batch, "live")
    # Same file, same engine: the render_init path draws what the CLI draws.
    if sequence[0].returncode == 0:
        _assert_same_pixels(batch["session"], anim / "f_0003.png", sequence[1] / "frame_0003.png")


# The same with the add-on's GPU set-up done before the render starts, so the
# render_init handler finds a working GPU context: separates the handler's
# drawing (checked here) from how it brings the GPU up (test above).
ENSURE_GPU = ("import importlib; importlib.import_module("
              "'bl_ext.user_default.curved_glass_reflections.render.gpu_context').ensure_gpu()")


def test_animation_render_with_gpu_ready(batch):
    _animation(batch, "gpu_ready", pre_args=("--python-expr", ENSURE_GPU), drawn_ahead=True)


def test_a_list_of_frames_renders_each_frames_reflection(batch):
    """A tester's run: with -f 1 -f 2 ... each -f drew the frame the scene stood at when its render started
    (the frame the file was saved at, 1), and every frame showed frame 1's reflection, silently. Each frame of
    the list draws its own frame once: each drawing the whole list cost the square of its length."""
    session, root = batch["session"], batch["root"]
    listed, anim = root / "listed", root / "listed_anim"
    proc = _timed(session, "-f 1,2 -f 4", ["-b", batch["scene"], "--python-expr", ENSURE_GPU,
                                           "-o", listed / "f_####", "-f", "1,2", "-f", 4], **GPU)
    assert proc.returncode == 0, report(proc)
    assert proc.stdout.count("curved_glass: reflections drawn for 1 frame of the render") == 3, report(proc)
    assert "drawn ahead" not in proc.stdout, report(proc)
    proc = _timed(session, "-a 1-4 (for -f 1,2 -f 4)", ["-b", batch["scene"], "--python-expr", ENSURE_GPU,
                                                       "-o", anim / "f_####", "-s", 1, "-e", 4, "-a"], **GPU)
    assert proc.returncode == 0, report(proc)
    for frame in (1, 2, 4):
        _assert_same_pixels(session, listed / f"f_{frame:04d}.png", anim / f"f_{frame:04d}.png")


CYCLES_PERSISTENT = ("import bpy; s = bpy.context.scene; s.render.engine = 'CYCLES'; s.cycles.samples = 1; "
                     "s.cycles.use_denoising = False; s.render.use_persistent_data = True")


def test_animation_render_with_persistent_data_shows_each_frames_reflection(batch):
    """Found by a newcomer run: with Cycles' Persistent Data every frame of `-a` showed the first frame's
    reflection (22 against 31 dB). The render turns it off while it runs, and says so."""
    session, root = batch["session"], batch["root"]
    anim = root / "persistent_anim"
    proc = _timed(session, "persistent data -a 1-4",
                  ["-b", batch["scene"], "--python-expr", ENSURE_GPU, "--python-expr", CYCLES_PERSISTENT,
                   "-o", anim / "f_####", "-s", 1, "-e", 4, "-a"], **GPU)
    assert proc.returncode == 0, report(proc)
    assert "Persistent Data is off for this render" in proc.stdout, report(proc)
    x0, y0, x1, y1 = batch["info"]["glass_box"]
    d = _diff(session, anim / "f_0001.png", anim / "f_0004.png")[y0:y1 + 1, x0:x1 + 1]
    assert int((d > 0).sum()) >= MIN_CHANGED_PIXELS, "frame 4's glass shows frame 1's reflection"


def test_animation_frames_past_the_memory_budget_are_kept_on_disk(batch, sequence):
    """With no memory for frames drawn ahead (CGR_AHEAD_MEMORY_MB=0) every frame goes to disk, and each
    frame of -a shows its own reflection, the CLI's to the pixel: past the 2 GiB budget in memory alone,
    the later frames of a long animation showed the last reflection drawn. The files go when it ends."""
    session, root = batch["session"], batch["root"]
    anim, spill = root / "on_disk_anim", root / "on_disk_tmp"
    spill.mkdir()
    proc = _timed(session, "on disk -a 1-4",
                  ["-b", batch["scene"], "--python-expr", ENSURE_GPU, "-o", anim / "f_####", "-s", 1, "-e", 4, "-a"],
                  env={"CGR_AHEAD_MEMORY_MB": "0", "TMPDIR": str(spill)}, **GPU)
    assert proc.returncode == 0, report(proc)
    assert "curved_glass: reflections drawn ahead for 4 frames of the render" in proc.stdout, report(proc)
    assert "(4 kept on disk in " in proc.stdout, report(proc)
    left = [p.name for p in spill.iterdir() if p.name.startswith("curved_glass_ahead_")]  # Blender's own stays
    assert left == [], f"the frames kept on disk were left behind: {left}"
    assert sequence[0].returncode == 0, report(sequence[0])
    for frame in range(1, 5):
        _assert_same_pixels(session, anim / f"f_{frame:04d}.png", sequence[1] / f"frame_{frame:04d}.png")


def test_an_add_on_enabled_by_a_script_after_the_file_loads_renders_without_crashing(batch):
    """--factory-startup (the extension not enabled), the add-on registered by --python-expr once the Live file is
    open, then -f 1: no GPU context at the render's start, and Live's frame change must not bring one up by a render
    inside the render (Blender crashed, rc 139: a newcomer's run). The frame renders and says why it keeps the
    reflections as saved."""
    session, root = batch["session"], batch["root"]
    package = root / "late" / "curved_glass_reflections"
    package.parent.mkdir(exist_ok=True)
    package.symlink_to(Path(__file__).resolve().parents[2], target_is_directory=True)
    register = (f"import sys; sys.path.insert(0, {str(package.parent)!r}); "
                "import curved_glass_reflections as addon; addon.register()")
    proc = _timed(session, "late register -f 1",
                  ["--factory-startup", "-b", batch["scene"], "--python-expr", register,
                   "-o", root / "late" / "f_####", "-f", 1], **GPU)
    assert proc.returncode == 0, report(proc)
    assert (root / "late" / "f_0001.png").is_file(), report(proc)
    assert "curved_glass: no GPU context at render start; reflections keep their last state" in proc.stdout, \
        report(proc)


# --------------------------------------------------------------------------
# the saved atlas
# --------------------------------------------------------------------------

RESAVE = """
import bpy, json, sys
copy = sys.argv[sys.argv.index("--") + 1]
def atlas():
    image = bpy.data.objects["Glass"].curved_glass.image
    return {"packed": image is not None and image.packed_file is not None,
            "size": list(image.size) if image is not None else None}
state = {"opened": atlas()}
bpy.ops.wm.save_as_mainfile(filepath=copy, check_existing=False, copy=True)
state["after_save"] = atlas()
bpy.ops.wm.open_mainfile(filepath=copy)
state["reopened"] = atlas()
print("CGR_RESAVE " + json.dumps(state))
"""


def test_resave_keeps_reflection_atlas(batch):
    """Open a facetized file and save it again, changing nothing: the atlas
    packed in it must still be there (scene/handlers.py on_save packs it)."""
    session, copy = batch["session"], batch["root"] / "resaved.blend"
    proc = _timed(session, "resave", ["-b", batch["scene"], "--python-exit-code", "1",
                                      "--python-expr", RESAVE, "--", copy], timeout=120, **GPU)
    assert proc.returncode == 0, report(proc)
    line = next(l for l in proc.stdout.splitlines() if l.startswith("CGR_RESAVE "))
    state = json.loads(line.split(" ", 1)[1])
    assert state["opened"]["packed"], state
    assert state["reopened"]["packed"] and state["reopened"]["size"][0] > 0, (
        f"saving the file again dropped its packed reflection atlas: {state}")


# --------------------------------------------------------------------------
# Workbench's texture mode shows the mapped reflection
# --------------------------------------------------------------------------

def test_workbench_texture_mode_shows_mapped_reflection(batch):
    """scene/material.py: the reflection looks the same in Cycles, EEVEE and
    Workbench's textured mode. Workbench maps the atlas with the glass's
    active UV map, so the render must not change when the add-on's UV map
    is made the active one."""
    session, out = batch["session"], batch["root"] / "uv_check"
    out.mkdir()
    proc = _timed(session, "workbench uv check",
                  ["-b", batch["static"], "--python-exit-code", "1",
                   "--python", SCRIPTS / "workbench_uv_check.py", "--", out], timeout=120, **GPU)
    assert proc.returncode == 0, report(proc)
    info = json.loads((out / "uv_check.json").read_text())
    assert info["has_reflection_uv"], info
    d = _diff(session, out / "as_is.png", out / "reflection_uv.png")
    changed = int((d > 0).sum())
    assert changed == 0, (
        f"Workbench (Solid/Texture) shows a different glass than the add-on's UV map gives: "
        f"{changed} pixels differ; UV maps (name, active, active_render): {info['uv_layers']}")


# --------------------------------------------------------------------------
# (c) bad input
# --------------------------------------------------------------------------

def _one_error_line(proc, *expected):
    assert proc.returncode != 0, "bad input should fail:\n" + report(proc)
    # Mesa's EGL prints its own diagnostics while the GPU comes up; only the
    # add-on's lines count.
    lines = [line for line in proc.stderr.splitlines() if line.strip() and not line.startswith("EGL Error")]
    assert len(lines) == 1, "expected exactly one line on stderr:\n" + report(proc)
    assert lines[0].startswith("curved_glass: error: "), report(proc)
    for text in expected:
        assert text in lines[0], f"{text!r} not in the error line:\n" + report(proc)
    assert "Traceback" not in proc.stdout, report(proc)


def test_render_missing_file(batch):
    out = batch["root"] / "bad_missing"
    proc = batch["session"].run(["-b", "--command", "curved_glass", "render", "missing.blend", "--out", out],
                                timeout=120)
    _one_error_line(proc, "missing.blend")


def test_render_reversed_frames(batch):
    out = batch["root"] / "bad_reversed"
    proc = batch["session"].run(["-b", "--command", "curved_glass", "render", batch["scene"],
                                 "--frames", "9-2", "--out", out], timeout=120)
    _one_error_line(proc, "9-2")
    assert not any(out.glob("*.png")), "nothing should be rendered"


def test_render_unwritable_out(batch):
    blocker = batch["root"] / "a_regular_file"
    blocker.write_text("not a folder\n")
    proc = batch["session"].run(["-b", "--command", "curved_glass", "render", batch["scene"],
                                 "--frames", "1", "--out", blocker / "frames"], timeout=120)
    _one_error_line(proc, str(blocker / "frames"))


def test_render_unknown_engine(batch):
    out = batch["root"] / "bad_engine"
    proc = batch["session"].run(["-b", "--command", "curved_glass", "render", batch["scene"],
                                 "--frames", "1", "--out", out, "--engine", "NO_SUCH_ENGINE"], timeout=120)
    _one_error_line(proc, "NO_SUCH_ENGINE")


@pytest.mark.parametrize("args", [["--help"], ["render", "--help"]], ids=["help", "render-help"])
def test_help(batch, args):
    proc = batch["session"].run(["-b", "--command", "curved_glass", *args], timeout=120)
    assert proc.returncode == 0, report(proc)
    assert proc.stdout.lstrip().startswith("usage: curved_glass"), report(proc)
    assert "Traceback" not in proc.stderr, report(proc)
