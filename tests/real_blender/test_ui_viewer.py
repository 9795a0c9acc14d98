# SPDX-License-Identifier: GPL-3.0-or-later
"""The reflection follows the person looking, in the real Blender UI under Xvfb (issue 14).

tests/real_blender/scripts/ui_viewer.py orbits the 3D Viewport of the paper
room with Live on, then checks: the settled atlas equals the one the scene
camera draws from the viewport's eye; Render Image with Reflections renders
the camera's reflection; an orthographic view and a quad view pane are
followed; Live switched Solid shading to Texture colour and Clear gave it back,
and with two scenes in two windows, only in the windows showing its scene.
It runs with Flat Panes and again with Exact, whose search then runs for the
viewport's eye.
"""

import json
import os
import shutil
from pathlib import Path

import pytest

from process_report import report


@pytest.mark.parametrize("correction", ["NONE", "PIXEL"], ids=["flat panes", "exact"])
def test_the_glass_follows_the_viewport_and_renders_use_the_camera(installed_addon, tmp_path, correction):
    session = installed_addon
    blend = tmp_path / "paper_room.blend"
    proc = session.run(["-b", "--command", "curved_glass", "sample", "paper_room", "--out", blend], timeout=120)
    assert proc.returncode == 0, report(proc)
    png = tmp_path / "ui_viewer.png"
    script = Path(__file__).parent / "scripts" / "ui_viewer.py"
    proc = session.screenshot_under_xvfb(script, png, timeout=300, extra_args=[blend],
                                         env={"CGR_UI_CORRECTION": correction})
    results_path = png.with_name(png.name + ".json")
    assert results_path.is_file(), "the UI script wrote no results:\n" + report(proc)
    results = json.loads(results_path.read_text())
    print("\n" + json.dumps({k: v for k, v in results.items() if k not in ("steps",)}, indent=1))
    assert not results["errors"], "\n".join(results["errors"])
    assert results["facetize"] == ["FINISHED"]
    assert results["correction"] == correction
    assert "Scene camera" in results["eye_in_camera_view"], results
    assert "3D Viewport" in results["eye_after_orbit"], results
    assert results["orbit_changed_atlas_max"] > 0.05, "orbiting must change the reflection"
    assert (results["settled_vs_camera_at_eye_max"] <= 1e-6 or results["settled_vs_camera_at_eye_db"] >= 45.0), results
    assert results["render_image"] == ["FINISHED"]
    assert results["render_vs_camera_atlas_max"] == 0.0 or results["render_vs_camera_atlas_db"] >= 45.0, results
    # Blender's Render Animation (Ctrl+F12) draws nothing between frames: it says so (the panel shows it).
    assert results["ctrl_f12"] == ["RUNNING_MODAL"] and len(results["ctrl_f12_frames"]) == 3, results
    assert results["stale_before_ctrl_f12"] == "", results
    assert "Render Animation with Reflections" in results["stale_after_ctrl_f12"], results
    assert "orthographic" in results["eye_ortho"], results
    assert results["quad_views"] == 4 and "quad view" in results["eye_quad"], results
    assert results["windows_added"] == 1, results
    assert results["second_window_screen"] in results["eye_second_window"], results
    # Two windows, two scenes: navigating the one showing A redraws A alone, for that viewport (B's
    # atlas changed, and A was drawn for the other window's eye, before each scene had its own viewer).
    assert results["facetize_again"] == results["update_b"] == ["FINISHED"] and results["atlases_apart"], results
    assert results["window_a_scene"] != results["window_scenes"][0], results
    assert results["a_changed_by_its_orbit"] > 0.05, results
    assert results["b_changed_by_a_orbit"] == 0.0 and results["b_changed_by_a_frame"] == 0.0, results
    for eye in (results["eye_a_after_orbit"], results["eye_a_after_frame"]):
        assert results["window_a_screen"] in eye, results
    assert results["solid_color_after_live"] == "TEXTURE"
    assert results["solid_color_after_clear"] != "TEXTURE", "Clear gives Solid shading its colour back"
    # Each scene's Live and Clear change only the Solid viewports of the windows showing it.
    assert (results["solid_a_after_live_a"], results["solid_b_after_live_a"]) == ("TEXTURE", "MATERIAL"), results
    assert results["clear_a"] == ["FINISHED"], results
    assert (results["solid_a_after_clear_a"], results["solid_b_after_clear_a"]) == ("OBJECT", "MATERIAL"), results
    assert results["import_rc"] == 0 and png.is_file()
    if os.environ.get("CGR_UPDATE_DOCS_SCREENSHOT") == "1" and correction == "NONE":
        shutil.copyfile(png, Path(__file__).resolve().parents[2] / "docs" / "images" / "ui_viewer.png")

