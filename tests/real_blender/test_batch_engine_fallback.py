# SPDX-License-Identifier: GPL-3.0-or-later
"""No OpenGL at all, in the real Blender: `blender -b` renders the reflections with Cycles.

Without an X display and with glvnd given no EGL vendor
(__EGL_VENDOR_LIBRARY_FILENAMES names a file that does not exist), Blender
4.3 cannot bring its GPU up: trying aborts it (the control run below shows
it). The add-on cannot catch an abort, so on such machines the fallback is
asked for with CGR_FORCE_ENGINE_FALLBACK=1; scripts/engine_fallback_batch.py
then facetizes, follows frames and renders without touching the GPU, and
an animation render (-a) with Live on refuses to update the reflections
from inside the render (a nested render crashes Blender) instead of crashing.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from process_report import report

SCRIPT = Path(__file__).resolve().parent / "scripts" / "engine_fallback_batch.py"


NO_OPENGL = {"__EGL_VENDOR_LIBRARY_FILENAMES": "/nonexistent/egl_vendor.json", "DISPLAY": ""}


def test_background_without_opengl_renders_reflections_with_cycles(installed_addon, tmp_path):
    session = installed_addon
    assert session.install.returncode == 0, "the extension did not install:\n" + report(session.install)
    # Control: without the switch, GPU drawing is tried. Blender 4.3 aborts;
    # should a later one fail gracefully, the add-on must fall back by itself.
    control_dir = tmp_path / "control"
    control_dir.mkdir()
    control = session.run(["-b", "--python-exit-code", "1", "--python", SCRIPT, "--", control_dir], timeout=300,
                          env={**NO_OPENGL, "CGR_FORCE_ENGINE_FALLBACK": "0"})
    control_results = control_dir / "results.json"
    if control.returncode == 0 and control_results.is_file():
        assert json.loads(control_results.read_text())["note"].startswith("No GPU"), report(control)
    else:
        assert control.returncode != 0, report(control)
    start = time.perf_counter()
    proc = session.run(["-b", "--python-exit-code", "1", "--python", SCRIPT, "--", tmp_path], timeout=300,
                       env={**NO_OPENGL, "CGR_FORCE_ENGINE_FALLBACK": "1"})
    elapsed = time.perf_counter() - start
    results_path = tmp_path / "results.json"
    assert results_path.is_file(), "the script wrote no results (did Blender abort?):\n" + report(proc)
    r = json.loads(results_path.read_text())
    print(f"\nno-OpenGL run {elapsed:.1f} s (control: rc {control.returncode}): facetize (with its first "
          f"update) {r.get('facetize_s', 0):.1f} s, a frame's update {r.get('frame_update_s', 0):.1f} s; "
          f"{r.get('note')}")
    assert proc.returncode == 0, report(proc)
    assert not r["errors"], "\n".join(r["errors"])
    assert r["facetize"] == ["FINISHED"]
    assert "reflections rendered with Cycles, 6 cameras, slow" in r["note"], r["note"]
    assert r["scene_restored"], (r.get("state_before"), r.get("state_after"))
    assert r["atlas_finite"] and r["atlas_std"] > 0.05
    assert r["frames_differ"] > 0.2, "the apple falls: frames 1 and 9 must differ"
    assert r["stats_error"] == ""
    assert r["still_written"]
    assert r["animation_frames"] == ["anim_0001.png", "anim_0002.png"]
    # (render_write also fires for the engine's own tile renders after the animation.)
    frames = r["errors_in_render"][:2]
    assert len(frames) == 2 and all("while Blender renders" in e for e in frames), r["errors_in_render"]
