# SPDX-License-Identifier: GPL-3.0-or-later
"""A Sky Texture world in the real Blender: its reflection is baked by the binary's own Cycles.

The bpy module's tests (tests/test_world_bake.py) bake with the module's
Python; the installed extension in `blender -b` starts the Blender binary
instead, from the extension's own folder. Drawing in `blender -b` needs an
X display here (tests/real_blender/test_batch.py says why).
"""

from __future__ import annotations

import json
from pathlib import Path

from process_report import report

SCRIPT = Path(__file__).resolve().parent / "scripts" / "world_bake_batch.py"


def test_a_sky_texture_is_baked_and_reflected_in_blender_b(installed_addon, tmp_path):
    session = installed_addon
    assert session.install.returncode == 0, "the extension did not install:\n" + report(session.install)
    proc = session.run(["-b", "--python-exit-code", "1", "--python", SCRIPT, "--", tmp_path], timeout=300,
                       xvfb=True)
    results_path = tmp_path / "results.json"
    assert results_path.is_file(), "the script wrote no results:\n" + report(proc)
    r = json.loads(results_path.read_text())
    assert not r["errors"], "\n".join(r["errors"])
    assert r["facetize"] == ["FINISHED"], report(proc)
    assert "The world's Sky Texture is reflected from a 1024 x 512 bake by Cycles" in r["note"], r["note"]
    # The sky is blue and brighter towards the horizon: not the socket's grey, and not one colour.
    red, green, blue = r["mean"]
    assert blue > red * 1.2, r["mean"]
    assert r["std"] > 0.005, r
    assert "Panorama" not in r["objects"], r["objects"]  # the bake's camera lived in its own process
    print(f"\nfacetize with the world's bake: {r['facetize_s']:.1f} s; reflected sky mean {r['mean']}")
