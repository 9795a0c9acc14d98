# SPDX-License-Identifier: GPL-3.0-or-later
"""The sidebar in the real Blender UI, under Xvfb.

Blender starts with the isolated user preferences (the installed extension
enabled) on the paper room written by ``curved_glass sample paper_room``;
tests/real_blender/scripts/ui_sidebar.py then, one step per timer tick so
that the UI draws in between: maximises the 3D Viewport, shows its sidebar
on the "Glass" tab, looks through the scene camera with Solid shading and
texture colour, selects "Glass", runs curved_glass.facetize (as the panel's
button does) and curved_glass.update, lets the UI redraw, writes its
findings to JSON, takes a screenshot with ImageMagick's ``import`` and quits.

With CGR_UPDATE_DOCS_SCREENSHOT=1 the screenshot is also copied to
docs/images/ui_sidebar.png (the picture the README shows); otherwise the
test leaves the repository alone.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from pathlib import Path

from process_report import report

REPO = Path(__file__).resolve().parents[2]
SCRIPT = Path(__file__).resolve().parent / "scripts" / "ui_sidebar.py"
DOCS_SCREENSHOT = REPO / "docs" / "images" / "ui_sidebar.png"

# What the script facetizes with: automatic pane count, 256 px per pane (the
# defaults), on frame 9, where the falling apple's reflection is in the glass.
UI_ENV = {
    "CGR_UI_FACETS": "0",
    "CGR_UI_RESOLUTION": "256",
    "CGR_UI_FRAME": "9",
    "CGR_UI_SHADING": "SOLID",
    # Solid/Texture shading maps the atlas with the glass's active UV map,
    # which the add-on leaves on the mesh's own one (see test_batch.py::
    # test_workbench_texture_mode_shows_mapped_reflection); for the picture
    # the script makes the add-on's map the active one.
    "CGR_UI_ACTIVE_REFLECTION_UV": "1",
}


PAPER_ROOM = ["--command", "curved_glass", "sample", "paper_room", "--out"]  # the blend's path follows
SMALL_SCENE = ["--factory-startup", "--python", SCRIPT.parent / "small_glass_scene.py", "--"]


def _run_sidebar_script(session, tmp_path, png_name, env, scene=PAPER_ROOM, timeout=240):
    """A scene written by Blender (`scene`: its arguments, the blend's path after them), then the sidebar script on
    it under Xvfb; returns (proc, results, png)."""
    assert session.install.returncode == 0, "the extension did not install:\n" + report(session.install)
    blend = tmp_path / "scene.blend"
    proc = session.run(["-b", *scene, blend], timeout=120)
    assert proc.returncode == 0 and blend.is_file(), report(proc)
    png = tmp_path / png_name
    # No --factory-startup: the user preferences with the extension enabled
    # load as for a user. --enable-event-simulate lets the script press keys
    # (ESC for a splash, Ctrl+Wheel to switch tabs if it must).
    proc = session.screenshot_under_xvfb(SCRIPT, png, timeout=timeout,
                                         extra_args=[blend, "--enable-event-simulate"], env=env)
    results_path = png.with_name(png.name + ".json")
    assert results_path.is_file(), "the UI script wrote no results:\n" + report(proc)
    return proc, json.loads(results_path.read_text()), png


def test_sidebar_facetize_update_screenshot(installed_addon, tmp_path):
    session = installed_addon
    start = time.perf_counter()
    proc, results, png = _run_sidebar_script(session, tmp_path, "ui_sidebar.png", UI_ENV)
    elapsed = time.perf_counter() - start
    print(f"\nUI run {elapsed:.1f} s; facetize {results.get('facetize_s', 0):.2f} s, "
          f"update {results.get('update_s', 0):.2f} s, GPU {results.get('gpu_renderer')}")
    assert proc.returncode == 0, report(proc)
    assert not results["errors"], "the UI script failed:\n" + "\n".join(results["errors"])

    # The panel: registered, in the Glass tab of the 3D Viewport's sidebar.
    assert results["panel_registered"], results
    assert results["panel_category"] == "Glass", results
    assert (results["panel_space"], results["panel_region"]) == ("VIEW_3D", "UI"), results
    # The sidebar shows it: open, on the Glass tab (Blender falls back to
    # another tab when a region has no panel of the active category), and
    # Blender really called the panel's draw() there.
    assert results["sidebar_visible"], results
    assert results["active_category"] == "Glass", results
    assert results["panel_draw_calls"] > 0, results
    assert ["VIEW_3D", "UI"] in results["panel_drawn_in"], results

    # The operators, run from the 3D Viewport.
    assert results["facetize"] == ["FINISHED"], results
    assert results["update"] == ["FINISHED"], results
    # Nothing of the add-on's own is offered in Add > Collection Instance: its cameras are
    # children of the glass in the glass's collection, not visible in the viewport.
    assert results["collections_after"] == results["collections_before"], results
    assert results["facet_cameras"] and all(v == [True, True, False] for v in results["facet_cameras"].values()), \
        results["facet_cameras"]
    assert results["is_facetized"], results
    assert results["facet_count"] > 1, results
    # Alt+D on the glass: its panes cannot be the duplicate's too, so Update and Facetize say what to do.
    assert results["linked_shares_mesh"], results
    for key in ("linked_update", "linked_facetize"):
        status, message = results[key]
        assert status == ["CANCELLED"] and "shares its mesh" in message and "Make Single User" in message, results
    assert results["linked_deleted_update"] == [["FINISHED"], ""], results
    status, message = results["linked_clear"]  # Clear of one would take the other's panes too
    assert status == ["CANCELLED"] and "select both" in message, results["linked_clear"]
    # Live off: Ctrl+Z of Clear brings the glass back with its reflection redrawn (it came back black before).
    assert not results["undo_live"] and results["undo_clear"] == ["FINISHED"], results
    assert results["undo"] == ["FINISHED"] and results["undo_image_back"], results
    assert results["undo_redrawn_max"] is not None and results["undo_redrawn_max"] <= 1e-5, results
    # Glass modelled with its wall: Facetize refuses it, with what to do, and changes nothing; a Subdivision
    # Surface on the glass is said, and nothing once it is removed.
    status, message = results["bay_facetize"]
    assert status == ["CANCELLED"] and "faces of 2 materials" in message and "Separate" in message, results
    assert results["bay_slots"] == ["cgr ui bay glass", "cgr ui bay wall"], results
    assert results["subsurf_update"] == [["FINISHED"], ""], results
    assert "modifier 'Subdivision' changes its faces" in results["subsurf_note"], results
    assert results["subsurf_removed_update"] == [["FINISHED"], ""] and not results["subsurf_removed_note"], results
    # Shift+D: the copy becomes glass of its own on Update, the glass stays as it was; Clear and Delete leave nothing.
    assert results["duplicate_is_copy"] and results["duplicate_update"] == [["FINISHED"], ""], results
    assert results["duplicate_own"] == [True] * 5 and results["duplicate_glass_same"] == [True, True], results
    assert results["duplicate_clear"] == [["FINISHED"], ""] and results["duplicate_left"] == [], results

    # The atlas holds a drawn reflection, not a constant fill.
    assert results["atlas_name"], results
    assert min(results["atlas_size"]) > 0, results
    assert results["atlas_std"] > 0.02, f"the reflection atlas is (nearly) constant: {results}"

    # The screenshot.
    assert results["import_rc"] == 0, results
    assert png.is_file() and png.stat().st_size > 0, report(proc)
    stats = session.png_stats(png)
    assert (stats.width, stats.height) == (1280, 800), stats
    assert not stats.blank, f"the screenshot is a single colour: {stats}"
    assert stats.distinct_colours >= 256 and stats.dominant_fraction < 0.8, stats

    if os.environ.get("CGR_UPDATE_DOCS_SCREENSHOT") == "1":
        DOCS_SCREENSHOT.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(png, DOCS_SCREENSHOT)


def test_exact_from_the_sidebar(installed_addon, tmp_path):
    """A user switches the paper room's glass to Exact in the panel and updates: the GPU search runs in the UI.

    In Solid/Texture shading (the material is the UV lookup for every curvature, so the viewport shows
    the Exact image as it shows Flat Panes'), 8 panes, so the curve between pane corners is large.
    """
    session = installed_addon
    env = {**UI_ENV, "CGR_UI_FACETS": "8", "CGR_UI_CORRECTION": "PIXEL", "CGR_UI_ANTI_ALIASING": "2"}
    proc, results, png = _run_sidebar_script(session, tmp_path, "ui_exact.png", env)
    print(f"\nExact from the sidebar: update {results.get('curvature_update_s', 0):.2f} s, the image changed by "
          f"up to {results.get('curvature_changed_max')}, GPU {results.get('gpu_renderer')}")
    assert proc.returncode == 0, report(proc)
    assert not results["errors"], "the UI script failed:\n" + "\n".join(results["errors"])
    assert results["facetize"] == ["FINISHED"] and results["update"] == ["FINISHED"], results
    assert results["curvature_update"] == ["FINISHED"], results
    assert results["curvature_image_finite"], results
    assert results["curvature_changed_max"] > 0.05, "Exact's image is Flat Panes' image"
    assert results["atlas_std"] > 0.02, results
    # The Look panel draws both anti-aliasing settings; Viewport 2 x 2 from its dropdown redraws every pane
    # (Exact: its samples drawn as panes, and its image, of twice the texels).
    assert {"render_anti_aliasing", "viewport_anti_aliasing"} <= set(results["look_panel_props_before"]), results
    assert results["anti_aliasing_update"] == ["FINISHED"], results
    supersampling, rendered, groups = results["anti_aliasing_stats"]
    assert supersampling == 2 and rendered == groups, results
    assert results["anti_aliasing_changed_max"] > 0.01, "the anti-aliased image is the image drawn before"
    before, after = results["anti_aliasing_image_sizes"]
    assert after == [2 * n for n in before], "Exact's image is kept at its panes' scale"
    stats = session.png_stats(png)
    assert not stats.blank and stats.distinct_colours >= 256, stats


def test_exact_in_material_preview(installed_addon, tmp_path):
    """EEVEE in the real UI: Material Preview of a small scene, Exact from the sidebar, the shaders compiled.

    The material is Flat Panes' UV lookup for Exact too, so what Material Preview costs is EEVEE's
    compile of the scene's few materials; the paper room's take minutes on software GL, hence a scene
    of its own (scripts/small_glass_scene.py).
    """
    session = installed_addon
    env = {**UI_ENV, "CGR_UI_FACETS": "6", "CGR_UI_RESOLUTION": "128", "CGR_UI_FRAME": "1",
           "CGR_UI_SHADING": "MATERIAL", "CGR_UI_CORRECTION": "PIXEL"}
    proc, results, png = _run_sidebar_script(session, tmp_path, "ui_material_preview.png", env,
                                             scene=SMALL_SCENE, timeout=300)
    print(f"\nMaterial Preview with Exact: shaders compiled in {results.get('shader_wait_s', 0):.1f} s, Exact "
          f"update {results.get('curvature_update_s', 0):.2f} s, the image changed by up to "
          f"{results.get('curvature_changed_max')}")
    assert proc.returncode == 0, report(proc)
    assert not results["errors"], "the UI script failed:\n" + "\n".join(results["errors"])
    assert results["shading"] == "MATERIAL", results
    assert results["curvature_update"] == ["FINISHED"] and results["curvature_image_finite"], results
    assert results["curvature_changed_max"] > 0.05, "Exact's image is Flat Panes' image"
    assert results["shader_wait_s"] < 120, "EEVEE was still compiling when the wait gave up"
    stats = session.png_stats(png)
    assert not stats.blank and stats.distinct_colours >= 64, stats
