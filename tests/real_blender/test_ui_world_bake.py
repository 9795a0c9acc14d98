# SPDX-License-Identifier: GPL-3.0-or-later
"""Live in the real Blender UI (Xvfb) while a changed Sky Texture is baked: the UI keeps running.

Found by a newcomer's run (helper 27): each change to a Sky Texture with Live on
froze Blender's UI for the bake, 2-2.7 s, and a dragged slider baked every
value it passed. tests/real_blender/scripts/ui_world_bake.py (see its
docstring) turns the sun three times a tick apart with Live on and watches.
"""

from __future__ import annotations

import json
from pathlib import Path

from process_report import report

SCRIPT = Path(__file__).resolve().parent / "scripts" / "ui_world_bake.py"
# The longest the UI may go without running a 50 ms timer while the bake runs: a bake in the UI's own
# thread takes 1.5-3 s here; Live's redraws of the pane take a fraction of a second.
LONGEST_GAP_S = 1.0


def test_live_keeps_the_ui_running_while_a_changed_sky_is_baked(installed_addon, tmp_path):
    session = installed_addon
    assert session.install.returncode == 0, "the extension did not install:\n" + report(session.install)
    png = tmp_path / "world_bake.png"
    proc = session.screenshot_under_xvfb(SCRIPT, png, timeout=240)
    results_path = png.with_name(png.name + ".json")
    assert results_path.is_file(), "the UI script wrote no results:\n" + report(proc)
    r = json.loads(results_path.read_text())
    print("\n" + json.dumps({k: v for k, v in r.items() if k != "steps"}, indent=1))
    assert not r["errors"], "\n".join(r["errors"])
    assert r["facetize"] == ["FINISHED"]
    assert "bake by Cycles" in r["note_after_facetize"], r
    assert any("is being baked for reflections" in note and "the world's last bake" in note for note in r["notes"]), r
    assert "landed_after_s" in r, "the bake never landed"
    # Three states of the sun, a tick apart: the last one alone was baked (one bake before, one after).
    assert r["bakes_after"] == r["bakes_before"] + 1, r
    assert r["longest_gap_s"] < LONGEST_GAP_S, r
    assert r["live_vs_first_max"] > 0.01, "Live never showed the new sky"
    assert r["update"] == ["FINISHED"] and r["live_vs_update_max"] == 0.0, r
