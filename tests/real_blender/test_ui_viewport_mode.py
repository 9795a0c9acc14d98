# SPDX-License-Identifier: GPL-3.0-or-later
"""The Viewport draw mode and Esc on Render Animation, in the real Blender UI (Xvfb).

tests/real_blender/scripts/viewport_and_cancel.py runs inside Blender (see
its docstring). It compares the Viewport draw mode's atlas (the 3D
Viewport's Solid shading, flat, texture colours, drawn by draw_view3d) with
the Fast atlas of the same frame on the emission-only paper room, then
starts Render Animation with Reflections modally over 200 frames and
presses Esc.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from process_report import report

SCRIPT = Path(__file__).resolve().parent / "scripts" / "viewport_and_cancel.py"
# Measured in Blender 4.3 under Xvfb (llvmpipe): see the printed figure. The
# edges differ (the viewport filters textures and anti-aliases, Fast does
# not); flat areas agree to 0.2 %.
MIN_PSNR_DB = 22.0


def test_viewport_mode_and_escape_in_the_ui(installed_addon, tmp_path):
    session = installed_addon
    assert session.install.returncode == 0, "the extension did not install:\n" + report(session.install)
    png = tmp_path / "viewport.png"
    start = time.perf_counter()
    proc = session.screenshot_under_xvfb(SCRIPT, png, timeout=240, extra_args=["--enable-event-simulate"])
    elapsed = time.perf_counter() - start
    results_path = png.with_name(png.name + ".json")
    assert results_path.is_file(), "the script wrote no results:\n" + report(proc)
    r = json.loads(results_path.read_text())
    print(f"\nUI run {elapsed:.1f} s; Viewport vs Fast {r.get('psnr_db', 0):.1f} dB, "
          f"{r.get('viewport_rendered')} cameras in {r.get('viewport_draw_ms', 0):.0f} ms "
          f"(update {r.get('update_viewport_s', 0):.2f} s); flat colour {r.get('flat_colour')} reads "
          f"{r.get('flat_colour_read')}; Esc after {r.get('frames_written')} of 200 frames")
    assert proc.returncode == 0, report(proc)
    assert not r["errors"], "\n".join(r["errors"])

    # The Viewport draw mode really drew with the viewport, and put everything back.
    assert r["facetize"] == ["FINISHED"] and r["update_fast"] == ["FINISHED"]
    assert r["update_viewport"] == ["FINISHED"]
    assert r["viewport_note"] == "", r["viewport_note"]
    assert r["viewport_rendered"] == 8
    assert r["view_state_restored"], "overlays, shading, hide or selection not restored"
    assert r["viewport_finite"] and r["viewport_std"] > 0.05
    assert r["psnr_db"] >= MIN_PSNR_DB
    # Scene-linear, like Fast: a colour-managed atlas would read about 0.74 for 0.5.
    assert max(abs(a - b) for a, b in zip(r["flat_colour_read"], r["flat_colour"])) < 0.005

    # Esc: modal while running, stopped between frames, the frame back.
    assert r["render_invoke"] == ["RUNNING_MODAL"]
    assert "CURVED_GLASS_OT_render_animation" in r["modal_running"], r["modal_running"]
    assert 0 < r["frames_written"] < 200
    assert r["frames_written"] >= r["frames_before_esc"]
    assert r["partial_files"] == []
    assert r["frame_after"] == r["frame_before"] == 9
    assert "CURVED_GLASS_OT_render_animation" not in r["modal_after"], r["modal_after"]
