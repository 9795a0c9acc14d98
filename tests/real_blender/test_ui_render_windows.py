# SPDX-License-Identifier: GPL-3.0-or-later
"""Live in the real Blender UI (Xvfb) after render windows opened and closed: it draws, and Blender lives.

Found by a newcomer's run (helper 30): F12 and Render Image with Reflections,
each render window closed after, with Exact glass and Live on; Live's next
drawing crashed Blender in binding its offscreen buffer, in 4 of 4 runs.
tests/real_blender/scripts/ui_render_windows.py (see its docstring) runs the
sequence and moves a box after.
"""

from __future__ import annotations

import json
from pathlib import Path

from process_report import report

SCRIPT = Path(__file__).resolve().parent / "scripts" / "ui_render_windows.py"


def test_live_draws_after_render_windows_close(installed_addon, tmp_path):
    session = installed_addon
    assert session.install.returncode == 0, "the extension did not install:\n" + report(session.install)
    png = tmp_path / "render_windows.png"
    proc = session.screenshot_under_xvfb(SCRIPT, png, timeout=400)
    results_path = png.with_name(png.name + ".json")
    assert results_path.is_file(), "the UI script wrote no results:\n" + report(proc)
    r = json.loads(results_path.read_text())
    print("\n" + json.dumps({k: v for k, v in r.items() if k != "steps"}, indent=1))
    assert not r["errors"], "\n".join(r["errors"])
    assert r.get("survived"), f"Blender ended after step {r['steps'][-1]!r}:\n" + report(proc)
    assert proc.returncode == 0, report(proc)
    assert r["facetize"] == ["FINISHED"]
    for key in ("f12_CYCLES", "image_CYCLES", "f12_EEVEE", "image_EEVEE"):
        assert r[key] in (["FINISHED"], ["RUNNING_MODAL"]), (key, r[key])
    assert r["windows"] == [2, 2, 2, 2], "each render was to open its window"
    assert r["moved_max"] > 0.05, "Live did not draw the moved box"
