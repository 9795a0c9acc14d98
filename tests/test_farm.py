"""Farm jobs under the bpy module (issue 17).

The written Open Job Description bundle is run locally with `openjd run`,
Blender being tools/bpy-blender (Blender's command line over the bpy module),
on a tiny scene: the paper room with 4 panes of 32 px, 64x48 pixels, Cycles
with 2 samples and no denoising, frames 1-3 in chunks of 2. Every frame must
equal the same frame rendered in one process with live reflections
(`curved_glass render`): bit for bit where Cycles is deterministic, at least
50 dB PSNR otherwise. The bundle is moved after it is written, so its paths
must be relative. Bad input must give one clear error and leave nothing.

openjd comes from tools/setup_openjd.sh (`make test` runs it and sets
CGR_OPENJD); without it the openjd test is skipped, or fails under
CGR_REQUIRE_OPENJD=1.
"""

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blender_support import fresh_file, image_pixels, select_only  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
CGR = ROOT / "tools" / "cgr.py"
BPY_BLENDER = ROOT / "tools" / "bpy-blender"
FRAMES = (1, 3)
CHUNK = 2
MIN_PSNR_DB = 50.0
TIMINGS = {}

# Registers the add-on (for scene.curved_glass), then makes the scene tiny and
# gives live updates the bake's full quality: no culling, level of detail or
# dirty tracking, so the live render and the bake draw the same atlas.
PREPARE = """
import os, sys
sys.path.insert(0, {tools!r})
import cgr
addon = cgr.import_addon()
addon.register()
import bpy
bpy.ops.wm.open_mainfile(filepath=sys.argv[1])
scene = bpy.context.scene
scene.render.engine = "CYCLES"
scene.cycles.device = "CPU"
scene.cycles.samples = 2
scene.cycles.use_denoising = False
scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 64, 48, 100
settings = scene.curved_glass
settings.use_culling = settings.use_lod = settings.use_dirty = False
bpy.ops.wm.save_mainfile()
addon.unregister()
sys.stdout.flush()
os._exit(0)
"""


def run(args, timeout=300, **kwargs):
    return subprocess.run([str(a) for a in args], capture_output=True, text=True, timeout=timeout, **kwargs)


def cli(*args, timeout=300):
    return run([sys.executable, CGR, *args], timeout=timeout)


def openjd_executable():
    candidates = [os.environ.get("CGR_OPENJD"), ROOT / ".venv" / "openjd" / "bin" / "openjd", shutil.which("openjd")]
    for candidate in candidates:
        if candidate and os.access(candidate, os.X_OK):
            return str(candidate)
    message = "openjd not found: run tools/setup_openjd.sh (make test does) or set CGR_OPENJD"
    if os.environ.get("CGR_REQUIRE_OPENJD") == "1":
        pytest.fail(message + " (CGR_REQUIRE_OPENJD=1)")
    pytest.skip(message)


def _output(proc):
    return f"rc={proc.returncode}\n--- stdout ---\n{proc.stdout[-3000:]}\n--- stderr ---\n{proc.stderr[-3000:]}"


@pytest.fixture(scope="module")
def small_scene(tmp_path_factory):
    root = tmp_path_factory.mktemp("farm_scene")
    scene = root / "room.blend"
    proc = cli("sample", "paper_room", "--out", scene, "--facetize", "--facets", 4, "--resolution", 32)
    assert proc.returncode == 0, _output(proc)
    proc = run([sys.executable, "-c", PREPARE.format(tools=str(ROOT / "tools")), scene])
    assert proc.returncode == 0, _output(proc)
    plain = root / "plain.blend"
    proc = cli("sample", "paper_room", "--out", plain)
    assert proc.returncode == 0, _output(proc)
    return {"scene": scene, "plain": plain, "root": root}


def load_pixels(path):
    image = bpy.data.images.load(str(path))
    try:
        return image_pixels(image).copy()
    finally:
        bpy.data.images.remove(image)


def psnr(a, b):
    mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return float("inf") if mse == 0 else 10 * np.log10(1.0 / mse)


def assert_same_frames(frames_dir, reference_dir, frames):
    for frame in frames:
        name = f"frame_{frame:04d}.png"
        assert (frames_dir / name).is_file(), f"frame {frame} was not written: {sorted(os.listdir(frames_dir))}"
        farm, one = load_pixels(frames_dir / name), load_pixels(reference_dir / name)
        assert farm.shape == one.shape == (48, 64, 4)
        if not np.array_equal(farm, one):
            value = psnr(farm, one)
            differ = np.abs(farm - one).max(axis=2) > 0
            assert value >= MIN_PSNR_DB, (f"frame {frame}: the farm's render is {value:.1f} dB from one process's "
                                          f"({int(differ.sum())} pixels differ, by up to "
                                          f"{float(np.abs(farm - one).max()):.3f})")


@pytest.fixture(scope="module", autouse=True)
def _report_timings():
    yield
    if TIMINGS:
        print("\nfarm timings: " + ", ".join(f"{k} {v:.1f} s" for k, v in TIMINGS.items()))


def test_openjd_bundle_runs_locally_and_matches_one_process(small_scene, tmp_path):
    openjd = openjd_executable()
    first, last = FRAMES
    written = tmp_path / "written"
    proc = cli("farm", "openjd", small_scene["scene"], "--frames", f"{first}-{last}", "--chunk", CHUNK,
               "--out", written)
    assert proc.returncode == 0, _output(proc)
    assert "next:" in proc.stdout and "openjd run" in proc.stdout
    assert sorted(os.listdir(written)) == ["asset_references.json", "parameter_values.json", "scene",
                                           "template.json"]
    assert not [n for n in os.listdir(tmp_path) if "partial" in n]
    # The bundle moves to "shared storage": nothing in it may point back.
    bundle = tmp_path / "shared" / "job"
    bundle.parent.mkdir()
    os.rename(written, bundle)
    template = bundle / "template.json"
    assert str(written) not in template.read_text()
    check = run([openjd, "check", template], timeout=120)
    assert check.returncode == 0, _output(check)

    env = dict(os.environ, CGR_PYTHON=sys.executable)
    start = time.perf_counter()
    job = run([openjd, "run", template, "-p", f"BlenderCommand={BPY_BLENDER}"], timeout=900, env=env,
              cwd=tmp_path)
    TIMINGS["openjd run (bake + render, 3 frames, 2 chunks)"] = time.perf_counter() - start
    assert job.returncode == 0, _output(job)
    assert "Chunks run: 3" in job.stdout + job.stderr, "one bake task and two render chunks"
    baked = sorted(os.listdir(bundle / "bake"))
    assert baked == ["Glass_Reflection_0001.exr", "Glass_Reflection_0002.exr", "Glass_Reflection_0003.exr",
                     "room_baked.blend"]
    assert sorted(os.listdir(bundle / "render")) == [f"frame_{f:04d}.png" for f in range(first, last + 1)]

    reference = tmp_path / "one_process"
    start = time.perf_counter()
    proc = cli("render", small_scene["scene"], "--frames", f"{first}-{last}", "--out", reference)
    TIMINGS["one process (curved_glass render)"] = time.perf_counter() - start
    assert proc.returncode == 0, _output(proc)
    assert_same_frames(bundle / "render", reference, range(first, last + 1))

    # Baked, the bundle moves again (the bake ran on one machine, the renders
    # run on others): the baked .blend finds its sequences relative to itself.
    moved = tmp_path / "elsewhere"
    os.rename(bundle, moved)
    shutil.rmtree(moved / "render")
    job = run([openjd, "run", moved / "template.json", "--step", "Render", "-p", f"BlenderCommand={BPY_BLENDER}"],
              timeout=900, env=env, cwd=tmp_path)
    assert job.returncode == 0, _output(job)
    assert_same_frames(moved / "render", reference, range(first, last + 1))


STEPPED = """
import os, sys
import bpy
bpy.ops.wm.open_mainfile(filepath=sys.argv[1])
bpy.context.scene.frame_step = 2
bpy.ops.wm.save_as_mainfile(filepath=sys.argv[2], copy=True)
sys.stdout.flush()
os._exit(0)
"""


def test_openjd_bundle_of_a_stepped_scene_renders_its_frames_only(small_scene, tmp_path):
    """Found by a newcomer run: with Frame Step 2 the bake baked frames 8, 10, 12 and 14, and the chunks
    rendered 8-15 (chunk 1: the frames between with no bake, magenta glass) or skipped 12 (chunk 3), rc 0."""
    openjd = openjd_executable()
    stepped = tmp_path / "stepped.blend"
    proc = run([sys.executable, "-c", STEPPED, small_scene["scene"], stepped])
    assert proc.returncode == 0, _output(proc)
    bundle = tmp_path / "job"
    proc = cli("farm", "openjd", stepped, "--frames", "1-6", "--chunk", 2, "--out", bundle)
    assert proc.returncode == 0, _output(proc)
    assert "(2 render tasks)" in proc.stdout, proc.stdout
    env = dict(os.environ, CGR_PYTHON=sys.executable)
    job = run([openjd, "run", bundle / "template.json", "-p", f"BlenderCommand={BPY_BLENDER}"], timeout=900, env=env,
              cwd=tmp_path)
    assert job.returncode == 0, _output(job)
    frames = [1, 3, 5]
    assert sorted(os.listdir(bundle / "render")) == [f"frame_{f:04d}.png" for f in frames]
    reference = tmp_path / "one_process"
    proc = cli("render", stepped, "--frames", "1-6", "--out", reference)
    assert proc.returncode == 0, _output(proc)
    assert_same_frames(bundle / "render", reference, frames)


WITH_TEXTURE = """
import os, sys
import bpy
bpy.ops.wm.open_mainfile(filepath=sys.argv[1])
folder = os.path.dirname(sys.argv[2])
os.makedirs(os.path.join(folder, "textures"), exist_ok=True)
image = bpy.data.images.new("Stripes", 4, 4)
image.filepath_raw = os.path.join(folder, "textures", "stripes.png")
image.file_format = "PNG"
image.save()
image.use_fake_user = True
image.filepath = "//textures/stripes.png"  # relative to the file saved next
bpy.ops.wm.save_as_mainfile(filepath=sys.argv[2], relative_remap=False)
sys.stdout.flush()
os._exit(0)
"""

FILES_FOUND = """
import json, os, sys
import bpy
bpy.ops.wm.open_mainfile(filepath=sys.argv[1])
print("FOUND " + json.dumps({image.name: os.path.exists(bpy.path.abspath(image.filepath.replace("#", "0") if "#" in
                             image.filepath else image.filepath))
                             for image in bpy.data.images
                             if image.source in {"FILE", "SEQUENCE"} and image.packed_file is None}))
sys.stdout.flush()
os._exit(0)
"""


def test_a_baked_scene_saved_in_another_folder_keeps_its_textures(small_scene, tmp_path):
    """Found by a newcomer run: `bake --save OTHER/baked.blend --relative-paths` left a texture's relative path
    pointing from the wrong folder, and the baked scene rendered it missing."""
    project = tmp_path / "proj dir" / "scène 1.blend"
    project.parent.mkdir()
    proc = run([sys.executable, "-c", WITH_TEXTURE, small_scene["scene"], project])
    assert proc.returncode == 0, _output(proc)
    baked = tmp_path / "deliver" / "deep" / "x" / "baked.blend"
    proc = cli("bake", project, "--frames", "1-2", "--out", tmp_path / "deliver" / "seq", "--save", baked,
               "--relative-paths")
    assert proc.returncode == 0, _output(proc)
    proc = run([sys.executable, "-c", FILES_FOUND, baked])
    assert proc.returncode == 0, _output(proc)
    found = json.loads(proc.stdout.split("FOUND ", 1)[1].splitlines()[0])
    assert found.get("Stripes") is True and len(found) >= 2 and all(found.values()), found


def test_flamenco_job_is_written_with_its_job_type(small_scene, tmp_path):
    out = tmp_path / "flamenco"
    proc = cli("farm", "flamenco", small_scene["scene"], "--frames", "2-3", "--chunk", 1, "--out", out)
    assert proc.returncode == 0, _output(proc)
    assert sorted(os.listdir(out)) == ["curved_glass_bake_render.js", "flamenco_job.json", "scene"]
    job = json.loads((out / "flamenco_job.json").read_text())
    assert job["type"] == "curved-glass-bake-render"
    assert job["settings"] == {"blendfile": str(out / "scene" / "room.blend"), "frames": "2-3", "chunk_size": 1,
                               "frame_step": 1, "output_folder": str(out)}
    assert (out / "scene" / "room.blend").is_file()
    assert "scripts" in proc.stdout


def _assert_refused(proc, message, out):
    assert proc.returncode != 0, _output(proc)
    errors = [line for line in proc.stderr.splitlines() if line.startswith("curved_glass: error:")]
    assert len(errors) == 1 and message in errors[0], _output(proc)
    assert not os.path.exists(out) or not os.listdir(out), f"{out} was written"
    parent = Path(out).parent
    if parent.is_dir():
        assert not [n for n in os.listdir(parent) if "partial" in n], "a temporary folder was left behind"


def test_cli_refuses_bad_input_and_writes_nothing(small_scene, tmp_path):
    scene = small_scene["scene"]
    out = tmp_path / "job"
    _assert_refused(cli("farm", "openjd", small_scene["plain"], "--frames", "1-3", "--out", out),
                    "no facetized glass", out)
    _assert_refused(cli("farm", "openjd", scene, "--frames", "20-30", "--out", out),
                    "outside the scene's range", out)
    _assert_refused(cli("farm", "flamenco", scene, "--frames", "1-3", "--chunk", 0, "--out", out),
                    "chunk size must be at least 1", out)
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    _assert_refused(cli("farm", "openjd", scene, "--frames", "1-3", "--out", blocker / "job"),
                    "cannot write the output folder", blocker / "job")
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "keep.txt").write_text("someone's file")
    proc = cli("farm", "openjd", scene, "--frames", "1-3", "--out", busy)
    assert proc.returncode != 0 and "is not empty" in proc.stderr, _output(proc)
    assert os.listdir(busy) == ["keep.txt"]


def test_a_failure_while_writing_leaves_nothing(addon, small_scene, tmp_path, monkeypatch):
    from curved_glass_reflections.scene import farm

    bpy.ops.wm.open_mainfile(filepath=str(small_scene["scene"]))
    real_dump = json.dump

    def disk_full(document, stream, **kwargs):
        if "steps" in document:  # the template, after the scene copy was written
            raise OSError(28, "No space left on device")
        return real_dump(document, stream, **kwargs)

    monkeypatch.setattr(farm.json, "dump", disk_full)
    out = tmp_path / "job"
    request = farm.FarmRequest("OPENJD", 1, 3, 1, str(out))
    with pytest.raises(farm.FarmError, match="No space left"):
        farm.write_farm_job(bpy.context.scene, request)
    assert os.listdir(tmp_path) == [], "the staging folder must be removed"


# ---------------------------------------------------------------------------
# the Farm box's Write operator
# ---------------------------------------------------------------------------

def farm_settings(engine, directory, first=1, last=3, chunk=2):
    settings = bpy.context.scene.curved_glass_farm
    settings.engine, settings.directory, settings.use_scene_range = engine, str(directory), False
    settings.frame_start, settings.frame_end, settings.chunk_size = first, last, chunk
    return settings


@pytest.fixture
def facetized_room(addon, tmp_path):
    from curved_glass_reflections import sample_scenes

    fresh_file()
    built = sample_scenes.build("paper_room", radius_cm=80.0, emission_only=True, glass_segments=24)
    select_only(built["glass"])
    assert bpy.ops.curved_glass.facetize(facets=4, resolution=16) == {"FINISHED"}
    path = tmp_path / "studio.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    return bpy.context.scene


@pytest.mark.parametrize("engine,expected", [
    ("OPENJD", ["asset_references.json", "parameter_values.json", "scene", "template.json"]),
    ("FLAMENCO", ["curved_glass_bake_render.js", "flamenco_job.json", "scene"]),
])
def test_write_operator_writes_the_job_and_says_what_next(facetized_room, tmp_path, engine, expected):
    out = tmp_path / "farm_job"
    settings = farm_settings(engine, out)
    assert bpy.ops.curved_glass.write_farm_job() == {"FINISHED"}
    assert sorted(os.listdir(out)) == expected
    assert (out / "scene" / "studio.blend").is_file()
    assert settings.last_folder == str(out) and settings.last_next_steps
    assert ("openjd run" if engine == "OPENJD" else "scripts folder") in settings.last_next_steps
    if engine == "OPENJD":
        template = json.loads((out / "template.json").read_text())
        starts, ends = (p["range"] for p in template["steps"][1]["parameterSpace"]["taskParameterDefinitions"])
        assert list(zip(starts, ends)) == [(1, 2), (3, 3)]


def test_write_operator_keeps_to_the_frame_step_and_says_what_the_farm_does_otherwise(facetized_room, tmp_path,
                                                                                      capsys):
    """Found by a newcomer run: Write Farm Job said nothing of a texture outside the job (rendered missing once
    the job moved) or of Follow Curve glass (baked as Flat Panes, 14-17 dB from a render here), and ignored
    the scene's Frame Step."""
    scene = facetized_room
    texture = tmp_path / "textures" / "stripes.png"
    texture.parent.mkdir()
    image = bpy.data.images.new("Stripes", 4, 4)
    image.filepath_raw, image.file_format = str(texture), "PNG"
    image.save()
    image.use_fake_user = True
    frames = []  # an image sequence: each frame is a file the job reads (a tester's run: only the first listed)
    for frame in (1, 2):
        frame_image = bpy.data.images.new(f"Frame {frame}", 2, 2)
        frame_image.filepath_raw, frame_image.file_format = str(texture.parent / f"seq_{frame:04d}.png"), "PNG"
        frame_image.save()
        frames.append(frame_image.filepath_raw)
        bpy.data.images.remove(frame_image)
    sequence = bpy.data.images.load(frames[0])
    sequence.source, sequence.use_fake_user = "SEQUENCE", True
    glass = next(obj for obj in scene.objects if obj.curved_glass.facet_data)
    glass.curved_glass.correction = "VERTEX"
    scene.frame_step = 2
    out = tmp_path / "farm_job"
    farm_settings("OPENJD", out)
    try:
        assert bpy.ops.curved_glass.write_farm_job() == {"FINISHED"}
    finally:
        glass.curved_glass.correction = "NONE"
        scene.frame_step = 1
        bpy.data.images.remove(image)
        bpy.data.images.remove(sequence)
    said = capsys.readouterr().out
    assert f"Follow Curve glass as Flat Panes (its baked frames share one UV map): '{glass.name}'" in said, said
    assert "reads 2 files from outside the job ('seq_0001.png', 'stripes.png')" in said, said
    references = json.loads((out / "asset_references.json").read_text())["assetReferences"]["inputs"]["filenames"]
    assert references == ["scene/studio.blend", *frames, str(texture)], references
    template = json.loads((out / "template.json").read_text())
    starts, ends = (p["range"] for p in template["steps"][1]["parameterSpace"]["taskParameterDefinitions"])
    assert list(zip(starts, ends)) == [(1, 3)], "frames 1 and 3 of 1-3, in one chunk of 2"


def test_write_operator_refuses_bad_input(facetized_room, tmp_path):
    # An operator that reports an error raises it when called from Python.
    scene = facetized_room
    out = tmp_path / "farm_job"
    farm_settings("OPENJD", out, first=scene.frame_end, last=scene.frame_end + 5)
    with pytest.raises(RuntimeError, match="Farm job not written: .*outside the scene's range"):
        bpy.ops.curved_glass.write_farm_job()
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    farm_settings("FLAMENCO", blocker / "job")
    with pytest.raises(RuntimeError, match="Farm job not written: cannot write the output folder"):
        bpy.ops.curved_glass.write_farm_job()
    farm_settings("OPENJD", out, first=3, last=1)
    with pytest.raises(RuntimeError, match="Farm job not written: .*reversed"):
        bpy.ops.curved_glass.write_farm_job()
    assert sorted(os.listdir(tmp_path)) == ["a_file", "studio.blend"], "nothing may be left behind"
    assert not scene.curved_glass_farm.last_folder
    settings = farm_settings("FLAMENCO", out, first=3, last=1)
    settings.use_scene_range = True  # the scene's own range, whatever Start and End say
    assert bpy.ops.curved_glass.write_farm_job() == {"FINISHED"}
    job = json.loads((out / "flamenco_job.json").read_text())
    assert job["settings"]["frames"] == f"{scene.frame_start}-{scene.frame_end}"
    shutil.rmtree(out)
    fresh_file()  # no glass: the button is greyed out with the reason
    with pytest.raises(RuntimeError, match="Facetize first"):
        bpy.ops.curved_glass.write_farm_job()


def test_write_operator_refuses_a_relative_folder_in_an_unsaved_file(addon):
    from curved_glass_reflections import sample_scenes

    fresh_file()
    built = sample_scenes.build("paper_room", radius_cm=80.0, emission_only=True, glass_segments=24)
    select_only(built["glass"])
    assert bpy.ops.curved_glass.facetize(facets=2, resolution=16) == {"FINISHED"}
    farm_settings("OPENJD", "//farm/")
    with pytest.raises(RuntimeError, match="not saved yet"):
        bpy.ops.curved_glass.write_farm_job()


def test_unregister_removes_the_farm_box(addon):
    for _ in range(2):
        addon.unregister()
        assert not hasattr(bpy.types.Scene, "curved_glass_farm")
        assert not hasattr(bpy.types, "CURVED_GLASS_OT_write_farm_job")
        assert not hasattr(bpy.types, "CURVED_GLASS_PT_farm")
        addon.register()
        assert hasattr(bpy.types.Scene, "curved_glass_farm") and hasattr(bpy.types, "CURVED_GLASS_PT_farm")
