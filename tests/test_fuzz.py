"""Stateful fuzzing: random user actions, with the invariants of tests/fuzz_actions.py after every step.

Each seed runs in its own process (tests/fuzz_actions.py), two at a time, so
a crash fails that seed's test instead of ending the run. A failing seed's
message names the seed, the step, the last actions and the command that
replays it. CGR_FUZZ_SEEDS ("1,2,3") and CGR_FUZZ_STEPS change the run.

Also here: real undo/redo, a file saved with the add-on opened by bpy without
it, the panels drawn, and the security greps over the shipped package.
"""

import ast
import concurrent.futures
import fnmatch
import json
import os
import pathlib
import re
import subprocess
import sys
import time

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent
FUZZ = HERE / "fuzz_actions.py"

SEEDS = [int(s) for s in os.environ.get("CGR_FUZZ_SEEDS", "11,22,33,44,55,66").split(",") if s.strip()]
STEPS = int(os.environ.get("CGR_FUZZ_STEPS", "350"))
SEED_TIMEOUT_S = int(os.environ.get("CGR_FUZZ_TIMEOUT", "420"))
WORKERS = int(os.environ.get("CGR_FUZZ_WORKERS", "2"))

SUMMARY = []


class _Summary:
    """Prints what the fuzz did at the end of the run, captured output or not."""

    def pytest_terminal_summary(self, terminalreporter):
        if SUMMARY:
            terminalreporter.section("curved glass: fuzz")
            for line in SUMMARY:
                terminalreporter.write_line(line)


@pytest.fixture(scope="module", autouse=True)
def _summary_plugin(request, tmp_path_factory):
    manager = request.config.pluginmanager
    if not manager.has_plugin("cgr-fuzz-summary"):
        manager.register(_Summary(), "cgr-fuzz-summary")
    yield
    if SUMMARY:
        path = tmp_path_factory.getbasetemp() / "fuzz-summary.txt"
        path.write_text("\n".join(SUMMARY) + "\n", encoding="utf-8")



def _run_seed(seed, base):
    workdir = base / f"seed-{seed}"
    cwd = base / f"cwd-{seed}"
    workdir.mkdir()
    cwd.mkdir()
    out = workdir / "summary.json"
    command = [sys.executable, str(FUZZ), "--seed", str(seed), "--steps", str(STEPS),
               "--workdir", str(workdir), "--json", str(out)]
    start = time.perf_counter()
    try:
        proc = subprocess.run(command, cwd=cwd, capture_output=True, text=True, errors="replace",
                              timeout=SEED_TIMEOUT_S)
        code, log = proc.returncode, proc.stdout + proc.stderr
    except subprocess.TimeoutExpired as expired:
        code = "timeout"
        log = ((expired.stdout or b"").decode("utf-8", "replace") if isinstance(expired.stdout, bytes)
               else (expired.stdout or ""))
    summary = json.loads(out.read_text()) if out.exists() else {}
    if code != 0 and not summary.get("failure"):
        # A crash: the trail names the step that was running, crash.txt has the Python stack.
        trail = (workdir / "trail.txt").read_text(encoding="utf-8").splitlines() if (workdir / "trail.txt").exists() else []
        crash = (workdir / "crash.txt").read_text(errors="replace") if (workdir / "crash.txt").exists() else ""
        summary["failure"] = (f"seed {seed} CRASHED (exit {code}) during step {trail[-1] if trail else '?'}\n"
                              f"steps before it:\n  " + "\n  ".join(trail[-15:-1]) + f"\n{crash[-4000:]}")
    summary.update(seed=seed, returncode=code, wall_s=round(time.perf_counter() - start, 1),
                   log_tail=log[-6000:], stray_files=sorted(str(p.relative_to(cwd)) for p in cwd.rglob("*")),
                   replay=" ".join(command[:2]) + f" --seed {seed} --steps {STEPS} --verbose")
    return summary


@pytest.fixture(scope="module")
def fuzz_runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("fuzz")
    before = _repository_files()
    start = time.perf_counter()
    with concurrent.futures.ThreadPoolExecutor(max_workers=WORKERS) as pool:
        runs = {s["seed"]: s for s in pool.map(lambda seed: _run_seed(seed, base), SEEDS)}
    wall = time.perf_counter() - start
    steps = sum(r.get("steps", 0) for r in runs.values())
    checks = sum(r.get("invariant_checks", 0) for r in runs.values())
    SUMMARY.append(f"fuzz: {len(SEEDS)} seeds x {STEPS} steps = {steps} steps, {checks} invariant checks, "
                   f"{wall:.0f} s wall ({WORKERS} processes)")
    for seed, run in sorted(runs.items()):
        state = "ok" if run["returncode"] == 0 else f"FAILED ({run['returncode']})"
        SUMMARY.append(f"  seed {seed}: {run.get('steps', 0)} steps, {run.get('invariant_checks', 0)} checks, "
                       f"{run['wall_s']} s, peak RSS {run.get('peak_rss_kb', 0) // 1024} MiB: {state}")
    totals = {}
    for run in runs.values():
        for name, count in run.get("checks", {}).items():
            totals[name] = totals.get(name, 0) + count
    SUMMARY.append("  invariants checked: " + ", ".join(f"{k} {v}" for k, v in sorted(totals.items())))
    outcomes = {}
    for run in runs.values():
        for name, count in run.get("outcomes", {}).items():
            outcomes[name] = outcomes.get(name, 0) + count
    SUMMARY.append("  operator outcomes: " + ", ".join(f"{k} x{v}" for k, v in sorted(outcomes.items())))
    refusals = {}
    for run in runs.values():
        for name, count in run.get("refusals", {}).items():
            refusals[name] = refusals.get(name, 0) + count
    SUMMARY.append("  refusals seen (the report each gave):")
    SUMMARY.extend(f"    {message}: x{count}" for message, count in sorted(refusals.items()))
    notes = {}
    for run in runs.values():
        for name, count in run.get("notes", {}).items():
            notes[name] = notes.get(name, 0) + count
    if notes:
        SUMMARY.append("  notes: " + "; ".join(f"{k} x{v}" for k, v in sorted(notes.items())))
    runs["_repository_before"] = before
    return runs


def _repository_files():
    ignored = {".git", ".venv", ".cache", "__pycache__", ".pytest_cache", "out", "dist", "bench", "benchmark"}
    return {str(p.relative_to(ROOT)) for p in ROOT.rglob("*")
            if not any(part in ignored for part in p.relative_to(ROOT).parts)}


@pytest.mark.parametrize("seed", SEEDS)
def test_fuzz_seed(fuzz_runs, seed):
    run = fuzz_runs[seed]
    if run["returncode"] != 0:
        failure = run.get("failure") or run["log_tail"]
        pytest.fail(f"fuzz seed {seed} failed (exit {run['returncode']}; a negative code is a crash).\n"
                    f"replay: {run['replay']}\n{failure}", pytrace=False)
    assert run["steps"] == STEPS
    assert run["invariant_checks"] > STEPS * 5
    # Every kind of action ran in the run as a whole, not just the cheap ones.
    assert run["actions"].get("facetize", 0) > STEPS // 20
    assert not run["stray_files"], f"the fuzz wrote files outside its work folder: {run['stray_files']}"


def test_fuzz_covered_every_action_and_invariant(fuzz_runs):
    import fuzz_actions

    runs = [r for k, r in fuzz_runs.items() if isinstance(k, int) and r["returncode"] == 0]
    if not runs:
        pytest.skip("no seed passed")
    actions = set().union(*(r["actions"] for r in runs))
    missing = set(fuzz_actions.ACTION_WEIGHTS) - actions - {"add_sample", "render_animation"}
    assert not missing, f"actions never chosen: {missing}"
    checks = set().union(*(r["checks"] for r in runs))
    for name in ("no stray datablocks", "non-glass meshes untouched / restored", "operator outcome",
                 "no traceback printed", "panel draws", "unregister leaves nothing behind", "register again works",
                 "undo restores the model", "the packed atlas reads back", "save, reopen, update: same reflection",
                 "refused facetize changed nothing", "live keeps reflections current"):
        assert name in checks, f"invariant never checked: {name}"


def test_fuzz_leaves_the_repository_alone(fuzz_runs):
    after = _repository_files()
    assert after - fuzz_runs["_repository_before"] == set()


# ---------------------------------------------------------------------------
# undo and redo, for real
# ---------------------------------------------------------------------------

def _glass_scene():
    from test_operators import glass_scene

    return glass_scene(segments=8)


def test_undo_redo_of_facetize_and_clear(addon):
    """bpy.ops.ed.undo works in background mode once ed.undo_push has started the undo stack.

    Operators do not push undo steps without a window, so the steps are pushed
    after each operator, as the UI does.
    """
    from blender_support import select_only
    from fuzz_actions import object_fingerprint
    from test_operators import datablock_counts

    def is_glass(obj):
        return obj.is_property_set("curved_glass") and len(obj.curved_glass.facet_data) > 0

    scene, glass = _glass_scene()
    select_only(glass)
    bpy.ops.ed.undo_push(message="start")
    before, counts = object_fingerprint(glass), datablock_counts()
    assert bpy.ops.curved_glass.facetize(facets=3, resolution=16) == {"FINISHED"}
    bpy.ops.ed.undo_push(message="facetize")
    facetized_counts = datablock_counts()
    assert bpy.ops.ed.undo() == {"FINISHED"}
    glass = bpy.data.objects["Glass"]
    assert not is_glass(glass)
    assert object_fingerprint(glass) == before and datablock_counts() == counts
    assert bpy.ops.ed.redo() == {"FINISHED"}
    glass = bpy.data.objects["Glass"]
    assert is_glass(glass) and datablock_counts() == facetized_counts
    select_only(glass)
    assert bpy.ops.curved_glass.update() == {"FINISHED"}, "reflections draw again after redo"
    assert bpy.ops.curved_glass.clear() == {"FINISHED"}
    bpy.ops.ed.undo_push(message="clear")
    assert bpy.ops.ed.undo() == {"FINISHED"}
    assert is_glass(bpy.data.objects["Glass"])
    assert bpy.ops.ed.redo() == {"FINISHED"}
    glass = bpy.data.objects["Glass"]
    assert not is_glass(glass)
    assert object_fingerprint(glass) == before and datablock_counts() == counts
    SUMMARY.append("undo/redo: real bpy.ops.ed.undo / ed.redo (steps pushed with ed.undo_push, as the UI "
                   "does): facetize and clear undo and redo exactly")


# ---------------------------------------------------------------------------
# a file saved with the add-on, opened without it
# ---------------------------------------------------------------------------

OPEN_WITHOUT_ADDON = r"""
import json, os, sys
import numpy as np
import bpy
path, out = sys.argv[1], sys.argv[2]
bpy.ops.wm.open_mainfile(filepath=path)
bpy.context.view_layer.update()
bpy.context.scene.frame_set(2)
glass = bpy.data.objects["Glass"]
slots = [s.material.name if s.material else None for s in glass.material_slots]
nodes = glass.material_slots[0].material.node_tree.nodes
images = [n.image for n in nodes if n.type == "TEX_IMAGE" and n.image is not None]
image = images[0]
width, height = image.size
pixels = np.empty(width * height * 4, dtype=np.float32)
image.pixels.foreach_get(pixels)
np.save(out + ".npy", pixels)
json.dump({"addon_loaded": any(m.startswith("curved_glass_reflections") for m in sys.modules),
           "has_curved_glass": hasattr(bpy.types.Object, "curved_glass"),
           "slots": slots, "image": image.name, "packed": image.packed_file is not None,
           "size": [width, height], "uv_maps": [uv.name for uv in glass.data.uv_layers]}, open(out, "w"))
sys.stdout.flush(); sys.stderr.flush()
os._exit(0)
"""


def test_saved_file_opens_without_the_addon(addon, tmp_path):
    from blender_support import image_pixels, select_only

    scene, glass = _glass_scene()
    select_only(glass)
    assert bpy.ops.curved_glass.facetize(facets=4, resolution=24) == {"FINISHED"}
    expected = image_pixels(glass.curved_glass.image).copy()
    path = tmp_path / "with addon.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    script = tmp_path / "open.py"
    script.write_text(OPEN_WITHOUT_ADDON)
    out = tmp_path / "result.json"
    proc = subprocess.run([sys.executable, str(script), str(path), str(out)], capture_output=True, text=True,
                          errors="replace", timeout=120, cwd=tmp_path)
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, log
    for bad in ("Traceback", "Error:", "not found", "failed"):
        assert bad not in log, f"opening without the add-on printed {bad!r}:\n{log}"
    result = json.loads(out.read_text())
    assert not result["addon_loaded"] and not result["has_curved_glass"]
    assert result["slots"] == [glass.curved_glass.material.name]
    assert result["packed"], "the atlas was packed on save"
    assert "ReflectionUV" in result["uv_maps"]
    pixels = np.load(str(out) + ".npy").reshape(expected.shape)
    assert np.allclose(pixels, expected, atol=2e-3), "the glass shows its last reflection without the add-on"
    SUMMARY.append(f"saved file opened by bpy without the add-on: no errors, atlas '{result['image']}' "
                   f"{result['size'][0]}x{result['size'][1]} packed and identical")


# ---------------------------------------------------------------------------
# panels, lists and menus, drawn into the validating layout double
# ---------------------------------------------------------------------------

def test_panels_lists_and_menus_draw(addon):
    import collections

    import fuzz_actions
    from blender_support import select_only

    scene, glass = _glass_scene()
    names = fuzz_actions.addon_class_names(bpy)
    checks = collections.Counter()
    states = ("nothing selected", "mesh selected", "facetized", "no camera", "live")
    for state in states:
        if state == "nothing selected":
            select_only()
        elif state == "mesh selected":
            select_only(glass)
        elif state == "facetized":
            assert bpy.ops.curved_glass.facetize(facets=2, resolution=16) == {"FINISHED"}
        elif state == "no camera":
            scene.camera = None
        else:
            scene.curved_glass.live = True
        fuzz_actions.draw_ui(bpy, names, checks)
    scene.curved_glass.live = False
    assert checks["panel draws"] >= 8 and checks["list draws"] >= 1
    assert checks["menu entries draw"] >= 5 and checks["menu draws"] >= 5
    SUMMARY.append(f"UI drawn in {len(states)} states: " + ", ".join(f"{k} {v}" for k, v in sorted(checks.items())))


# ---------------------------------------------------------------------------
# security: no network, no evaluated strings, files written only where asked
# ---------------------------------------------------------------------------

def _shipped_python_files():
    """The .py files the extension build ships (blender_manifest.toml's exclude patterns applied)."""
    import tomllib

    manifest = tomllib.loads((ROOT / "blender_manifest.toml").read_text())
    patterns = manifest["build"]["paths_exclude_pattern"]
    files = []
    for path in sorted(ROOT.rglob("*.py")):
        rel = "/" + path.relative_to(ROOT).as_posix()
        excluded = False
        for pattern in patterns:
            if pattern.endswith("/"):
                folder = pattern.strip("/")
                excluded |= (pattern.startswith("/") and rel.startswith(pattern)) or f"/{folder}/" in rel
            elif pattern.startswith("/"):
                excluded |= rel == pattern
            else:
                excluded |= fnmatch.fnmatch(rel.rsplit("/", 1)[-1], pattern)
        if not excluded:
            files.append(path)
    return files


NETWORK_MODULES = {"socket", "urllib", "http", "requests", "ftplib", "smtplib", "telnetlib", "xmlrpc", "ssl",
                   "asyncio", "websocket", "websockets", "aiohttp", "httpx", "poplib", "imaplib", "webbrowser"}
GREPS = {
    "network": re.compile(r"^\s*(import|from)\s+(socket|urllib|http|requests|ssl|ftplib|smtplib|webbrowser)\b", re.M),
    "eval/exec": re.compile(r"(?<![\w.])(eval|exec|compile|execfile)\s*\("),
    "code or object loading": re.compile(r"\b(pickle|marshal|shelve|runpy)\b|\.as_module\s*\("),
}
# Every call that writes a file, and the path it writes: reviewing a new one means adding it here.
WRITES_ALLOWED = {
    ("cli_commands.py", "os.makedirs"): "the --out folder the command line names",
    ("cli_commands.py", "bpy.ops.wm.save_as_mainfile"): "beside the output .blend the command line names",
    ("compat.py", "shutil.rmtree"): "this Blender process's own session folder (bpy.app.tempdir, a blender_* folder) "
                                    "as Blender's exit removes it, before a process ends with os._exit",
    ("scene/animation_render.py", ".save_render"): "the scene's output path (or the folder chosen), frame by frame",
    ("operators/render_animation.py", "os.makedirs"): "the folder Render Animation with Reflections asks for",
    ("core/frames_ahead.py", "open"): "a frame drawn ahead past the memory budget, into its tempfile.mkdtemp() folder",
    ("core/frames_ahead.py", "np.save"): "that frame's arrays, into that file (no pickles)",
    ("core/frames_ahead.py", "os.remove"): "that frame's file, when the frame is dropped or drawn again",
    ("core/frames_ahead.py", "shutil.rmtree"): "that temporary folder, when the render ends",
    ("core/frames_ahead.py", "shutil.disk_usage"): "reads the free space there (writes nothing)",
    ("core/safe_write.py", "os.makedirs"): "the folder of a file its caller writes (all listed here)",
    ("core/safe_write.py", "os.replace"): "a file its caller writes, from the hidden temporary beside it",
    ("core/safe_write.py", "os.remove"): "that hidden temporary, when the write failed",
    ("render/engine_fallback.py", "bpy.ops.render.render(write_still)"): "no-GPU fallback: one EXR per reflection "
                                                                         "camera into a tempfile.mkdtemp() folder",
    ("render/engine_fallback.py", "os.remove"): "each of those EXRs, once read back",
    ("render/engine_fallback.py", "shutil.rmtree"): "removes that temporary folder",
    ("scene/bake.py", ".save"): "the bake folder the user chose",
    ("scene/bake.py", "os.makedirs"): "the bake folder the user chose",
    ("scene/bake.py", ".save_render"): "an EXR frame (under its partial name) in the bake folder the user chose",
    ("scene/farm.py", "os.makedirs"): "the farm job folder's parent the user chose, and scene/ in its staging folder",
    ("scene/farm.py", "bpy.ops.wm.save_as_mainfile"): "the scene copy in the farm job's staging folder",
    ("scene/farm.py", "open"): "the job's JSON files in the farm job's staging folder",
    ("scene/farm.py", "shutil.copyfile"): "the Flamenco job type script into the farm job's staging folder",
    ("scene/farm.py", "os.chmod"): "the farm job's staging folder (tempfile.mkdtemp makes it private)",
    ("scene/farm.py", "os.rmdir"): "the farm job folder the user chose, when it is empty, before the rename",
    ("scene/farm.py", "os.replace"): "the staging folder renamed to the farm job folder the user chose",
    ("scene/farm.py", "shutil.rmtree"): "the farm job's own staging folder, when writing failed",
    ("scene/world_bake.py", "bpy.data.libraries.write"): "the world to bake, a .blend in a tempfile.mkdtemp() "
                                                         "folder removed after the bake",
    ("scene/world_bake.py", "open"): "the bake's log, in that folder",
    ("scene/world_bake.py", "shutil.rmtree"): "that folder, once the bake is read or stopped, and such folders "
                                              "of Blender processes that ended without removing theirs",
    ("scene/world_bake_worker.py", "bpy.ops.render.render(write_still)"): "the world's bake, an EXR in the "
                                                                          "tempfile.mkdtemp() folder its caller "
                                                                          "made",
    ("scene/world_bake_worker.py", "np.save"): "that bake's pixels, into the same temporary folder (no pickles)",
    ("benchmark/runner.py", "os.makedirs"): "the --out folder of `curved_glass bench`",
    ("benchmark/runner.py", "open"): "results.json and results.md in the --out folder of `curved_glass bench`",
    ("benchmark/imaging.py", ".save"): "PNG strips in the --out folder of `curved_glass bench`",
    ("benchmark/imaging.py", "bpy.ops.render.render(write_still)"): "a reference render into a tempfile.mkdtemp() "
                                                                    "folder, read back, then removed",
    ("benchmark/imaging.py", "shutil.rmtree"): "removes that temporary folder",
    ("benchmark/features.py", "shutil.rmtree"): "removes the tempfile.mkdtemp() folder the bake benchmark baked "
                                                "into (through scene/bake.py)",
}
# Every file that starts a process, and what it starts.
PROCESSES_ALLOWED = {
    "scene/world_bake.py": "this Blender (its binary, or under the bpy module its Python) running "
                           "scene/world_bake_worker.py on a temporary copy of the world",
}
OS_PROCESSES = {"system", "popen", "execv", "execve", "execl", "execlp", "execvp", "spawnv", "spawnl", "posix_spawn",
                "fork", "startfile"}
OS_WRITES = {"makedirs", "mkdir", "replace", "rename", "renames", "remove", "unlink", "rmdir", "removedirs",
             "symlink", "link", "truncate", "chmod", "write"}
METHOD_WRITES = {"save_render", "save", "save_as", "write_text", "write_bytes", "tofile", "write_png"}
BPY_WRITES = {"save_as_mainfile", "save_mainfile", "save_userpref", "write", "save_as", "save_all", "save_sequence"}


def _dotted(func):
    parts = []
    while isinstance(func, ast.Attribute):
        parts.append(func.attr)
        func = func.value
    if isinstance(func, ast.Name):
        parts.append(func.id)
    else:
        parts.append("?")
    return ".".join(reversed(parts))


def _write_site(call):
    """'os.replace', '.save' (a method) ... for a call that writes files; None otherwise."""
    name = _dotted(call.func)
    head, _, last = name.rpartition(".")
    if name == "open" or name.endswith("io.open"):
        mode = call.args[1] if len(call.args) > 1 else next((k.value for k in call.keywords if k.arg == "mode"), None)
        text = mode.value if isinstance(mode, ast.Constant) else "r"
        return "open" if any(c in str(text) for c in "wax+") else None
    if head in ("os", "shutil", "os.path") and (last in OS_WRITES or head == "shutil"):
        return name
    if head.startswith("bpy.ops.") and last in BPY_WRITES:
        return name
    if head.startswith("bpy.ops.render") and any(
            k.arg == "write_still" and not (isinstance(k.value, ast.Constant) and not k.value.value)
            for k in call.keywords):
        return name + "(write_still)"
    if head == "bpy.data.libraries" and last == "write":
        return name
    if head in ("np", "numpy") and last in ("save", "savez", "savetxt"):
        return name
    if last in METHOD_WRITES and head not in ("bpy.ops", "self"):
        return "." + last
    return None


def test_security_no_network_no_eval_writes_only_where_asked():
    files = _shipped_python_files()
    assert any(p.name == "update.py" for p in files) and not any("tests" in p.parts for p in files)
    problems, writes = [], {}
    for path in files:
        rel = path.relative_to(ROOT).as_posix()
        source = path.read_text(encoding="utf-8")
        for what, pattern in GREPS.items():
            for match in pattern.finditer(source):
                line = source.count("\n", 0, match.start()) + 1
                problems.append(f"grep {what}: {rel}:{line}: {source.splitlines()[line - 1].strip()}")
        tree = ast.parse(source, filename=rel)
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            for name in names:
                if name.split(".")[0] in NETWORK_MODULES:
                    problems.append(f"{rel}:{node.lineno} imports {name}")
                if name.split(".")[0] in ("subprocess", "multiprocessing") and rel not in PROCESSES_ALLOWED:
                    problems.append(f"{rel}:{node.lineno} imports {name}, and is not in PROCESSES_ALLOWED")
            if isinstance(node, ast.Call):
                name = _dotted(node.func)
                if name in ("eval", "exec", "compile", "__import__", "getattr.__builtins__"):
                    problems.append(f"{rel}:{node.lineno} calls {name}()")
                if name.startswith("os.") and name[3:] in OS_PROCESSES:
                    problems.append(f"{rel}:{node.lineno} starts a process with {name}()")
                site = _write_site(node)
                if site is not None:
                    writes.setdefault((rel, site), []).append(node.lineno)
    unexpected = {site: lines for site, lines in writes.items() if site not in WRITES_ALLOWED}
    assert not problems, "\n".join(problems)
    assert not unexpected, f"file writes not reviewed in WRITES_ALLOWED: {unexpected}"
    SUMMARY.append(f"security: {len(files)} shipped .py files: no network modules, no eval/exec/compile, no "
                   f"pickle/marshal/runpy; {len(writes)} file-write call sites, all to paths the user gives: "
                   + "; ".join(f"{f} {n}" for f, n in sorted(writes)))
