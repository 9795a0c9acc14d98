"""Farm job descriptions as plain data (no Blender): the Open Job Description
template's steps and chunks, and the Flamenco job type compiled by node
against tests/flamenco_standin.js (Flamenco's authoring API and frameChunker).
"""

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

from curved_glass_reflections.farm import flamenco_job, openjd_bundle

TESTS = Path(__file__).resolve().parent
STANDIN = TESTS / "flamenco_standin.js"
NODE = shutil.which("node") or shutil.which("nodejs")
BLENDFILE = "/farm/shots/room/scene/room.blend"
OUT = "/farm/shots/room"


@pytest.mark.parametrize("first,last,size,expected", [
    (1, 3, 2, [(1, 2), (3, 3)]),
    (1, 3, 1, [(1, 1), (2, 2), (3, 3)]),
    (5, 5, 4, [(5, 5)]),
    (1, 10, 3, [(1, 3), (4, 6), (7, 9), (10, 10)]),
    (1, 4, 10, [(1, 4)]),
])
def test_frame_chunks_cover_the_range_once(first, last, size, expected):
    chunks = openjd_bundle.frame_chunks(first, last, size)
    assert chunks == expected
    frames = [f for start, end in chunks for f in range(start, end + 1)]
    assert frames == list(range(first, last + 1))


@pytest.mark.parametrize("size,expected", [(1, [(8, 8), (10, 10), (12, 12), (14, 14)]), (3, [(8, 12), (14, 14)])])
def test_frame_chunks_keep_to_the_frame_step(size, expected):
    """A newcomer run's Frame Step 2 over 8-15: chunks of the frames 8, 10, 12, 14 alone, each rendered with -j 2."""
    assert openjd_bundle.frame_chunks(8, 15, size, 2) == expected
    render = openjd_bundle.job_template("room", 8, 15, size, 2)["steps"][1]
    args = render["script"]["actions"]["onRun"]["args"]
    assert args[args.index("-j") + 1] == "2" and args[-1] == "-a"
    assert "-j" not in openjd_bundle.job_template("room", 8, 15, size)["steps"][1]["script"]["actions"]["onRun"]["args"]


@pytest.mark.parametrize("first,last,size,message", [(1, 3, 0, "at least 1"), (4, 3, 1, "empty")])
def test_frame_chunks_refuse_bad_input(first, last, size, message):
    with pytest.raises(ValueError, match=message):
        openjd_bundle.frame_chunks(first, last, size)
    with pytest.raises(ValueError, match="frame step must be at least 1"):
        openjd_bundle.frame_chunks(1, 3, 1, 0)


def test_openjd_template_bakes_once_then_renders_chunks_that_depend_on_it():
    template = openjd_bundle.job_template("room", 1, 5, 2)
    assert template["specificationVersion"] == "jobtemplate-2023-09"
    bake, render = template["steps"]
    assert (bake["name"], render["name"]) == ("Bake", "Render")
    assert "parameterSpace" not in bake, "one bake task writes the baked .blend once"
    assert render["dependencies"] == [{"dependsOn": "Bake"}]
    space = render["parameterSpace"]
    starts, ends = (p["range"] for p in space["taskParameterDefinitions"])
    assert list(zip(starts, ends)) == [(1, 2), (3, 4), (5, 5)] and space["combination"] == "(ChunkStart, ChunkEnd)"
    bake_run = bake["script"]["actions"]["onRun"]
    render_run = render["script"]["actions"]["onRun"]
    assert bake_run["command"] == render_run["command"] == "{{Param.BlenderCommand}}"
    assert bake_run["args"][:4] == ["-b", "--command", "curved_glass", "bake"]
    assert "1-5" in bake_run["args"] and "--relative-paths" in bake_run["args"]
    args = render_run["args"]
    assert args[:2] == ["-b", "{{Param.BakedSceneFile}}"] and args[-1] == "-a"
    assert args[args.index("-s") + 1] == "{{Task.Param.ChunkStart}}"
    assert args[args.index("-e") + 1] == "{{Task.Param.ChunkEnd}}"
    parameters = {p["name"]: p for p in template["parameterDefinitions"]}
    assert parameters["BlenderCommand"]["default"] == "blender"
    for name in ("SceneFile", "BakeFolder", "BakedSceneFile", "RenderFolder"):
        assert parameters[name]["type"] == "PATH" and not os.path.isabs(parameters[name]["default"]), (
            f"{name} must be relative to the bundle so the bundle can move")


def test_openjd_bundle_documents_agree_with_the_template():
    documents = openjd_bundle.bundle_documents("room", 1, 3, 1)
    template = documents[openjd_bundle.TEMPLATE_FILE]
    values = documents[openjd_bundle.PARAMETER_VALUES_FILE]["parameterValues"]
    assert [v["name"] for v in values] == [p["name"] for p in template["parameterDefinitions"]]
    inputs = documents[openjd_bundle.ASSET_REFERENCES_FILE]["assetReferences"]["inputs"]["filenames"]
    assert inputs == ["scene/room.blend"]


def compile_job(settings):
    if NODE is None:
        pytest.skip("node is not installed")
    proc = subprocess.run([NODE, str(STANDIN), flamenco_job.JOB_TYPE_SCRIPT, json.dumps({"settings": settings})],
                          capture_output=True, text=True, timeout=60)
    return proc


def compiled(settings):
    proc = compile_job(settings)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def settings(**overrides):
    base = {"frames": "1-5", "chunk_size": 2, "output_folder": OUT, "blendfile": BLENDFILE}
    base.update(overrides)
    return base


def test_flamenco_job_type_declares_its_settings():
    job_type = compiled(settings())["job_type"]
    keys = {s["key"]: s for s in job_type["settings"]}
    assert set(keys) == {"frames", "chunk_size", "frame_step", "output_folder", "blendfile"}
    assert keys["chunk_size"]["type"] == "int32" and keys["output_folder"]["subtype"] == "dir_path"
    assert job_type["label"]
    assert os.path.basename(flamenco_job.JOB_TYPE_SCRIPT).replace("_", "-") == flamenco_job.JOB_TYPE_NAME + ".js"


@pytest.mark.parametrize("frames,chunk,expected", [
    ("1-5", 2, [(1, 2), (3, 4), (5, 5)]),
    ("1-3", 1, [(1, 1), (2, 2), (3, 3)]),
    ("10..12", 5, [(10, 12)]),
    ("7", 3, [(7, 7)]),
])
def test_flamenco_job_bakes_then_renders_chunks(frames, chunk, expected):
    tasks = compiled(settings(frames=frames, chunk_size=chunk))["tasks"]
    bake, renders = tasks[0], tasks[1:]
    assert bake["name"] == "bake-reflections" and bake["type"] == "blender" and bake["dependencies"] == []
    (command,) = bake["commands"]
    p = command["parameters"]
    assert command["name"] == "blender-render" and p["exe"] == "{blender}" and p["exeArgs"] == "{blenderArgs}"
    assert p["argsBefore"] == ["--command", "curved_glass", "bake"] and p["blendfile"] == BLENDFILE
    first, last = expected[0][0], expected[-1][1]
    baked = f"{OUT}/bake/room_baked.blend"
    assert p["args"] == ["--frames", f"{first}-{last}", "--out", f"{OUT}/bake", "--save", baked, "--relative-paths"]
    assert len(renders) == len(expected)
    for task, (start, end) in zip(renders, expected):
        assert task["dependencies"] == ["bake-reflections"] and task["type"] == "blender"
        (command,) = task["commands"]
        p = command["parameters"]
        assert p["blendfile"] == baked and p["argsBefore"] == []
        args = p["args"]
        assert args[args.index("-s") + 1] == str(start) and args[args.index("-e") + 1] == str(end)
        assert args[-1] == "-a" and args[args.index("--render-output") + 1] == f"{OUT}/render/frame_######"


@pytest.mark.parametrize("overrides,message", [
    ({"frames": ""}, "frames must be one range"),
    ({"frames": "5-3"}, "holds no frames"),
    ({"frames": "1-3,7"}, "frames must be one range"),
    ({"chunk_size": 0}, "chunk_size must be a whole number of at least 1"),
    ({"chunk_size": -2}, "chunk_size must be"),
    ({"chunk_size": 1.5}, "chunk_size must be"),
    ({"output_folder": ""}, "output_folder is empty"),
    ({"blendfile": ""}, "blendfile is empty"),
    ({"frames": "-3-2"}, "starts below frame 0, which the bake cannot take"),
    ({"frame_step": 0}, "frame_step must be a whole number of at least 1"),
])
def test_flamenco_job_type_refuses_bad_settings(overrides, message):
    proc = compile_job(settings(**overrides))
    assert proc.returncode == 1 and proc.stdout == ""
    assert proc.stderr.startswith("error: ") and message in proc.stderr, proc.stderr


def test_flamenco_job_keeps_to_the_frame_step():
    """A newcomer run's Frame Step 2 over 8-15, chunks of 3: 8-12 and 14, each rendered with -j 2."""
    renders = compiled(settings(frames="8-15", chunk_size=3, frame_step=2))["tasks"][1:]
    bounds = []
    for task in renders:
        args = task["commands"][0]["parameters"]["args"]
        assert args[args.index("-j") + 1] == "2" and args[-1] == "-a"
        bounds.append((int(args[args.index("-s") + 1]), int(args[args.index("-e") + 1])))
    assert bounds == [(8, 12), (14, 14)] and [t["name"] for t in renders] == ["render-8-12", "render-14"]
    assert flamenco_job.job_submission("room", BLENDFILE, 8, 15, 3, OUT, 2)["settings"]["frame_step"] == 2


def test_the_standin_chunks_like_flamenco():
    """The stand-in's frameChunker itself, on Flamenco's notations ("A-B", "A..B", lists)."""
    if NODE is None:
        pytest.skip("node is not installed")
    code = (f"const {{frameChunker}} = require({json.dumps(str(STANDIN))});"
            "console.log(JSON.stringify([frameChunker('1-10,20..25,40', 4), frameChunker('3', 2),"
            " frameChunker('1,3,5', 2)]));")
    proc = subprocess.run([NODE, "-e", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout) == [["1-4", "5-8", "9-10,20-21", "22-25", "40"], ["3"], ["1,3", "5"]]
    for bad in ("frameChunker('', 2)", "frameChunker('1-3', 0)"):
        proc = subprocess.run([NODE, "-e", f"require({json.dumps(str(STANDIN))}).{bad}"],
                              capture_output=True, text=True, timeout=60)
        assert proc.returncode != 0
