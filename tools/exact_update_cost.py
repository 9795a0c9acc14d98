"""Exact's update cost against Flat Panes while the apple falls: rounds alternate the modes, best median kept.

Usage: [CASE=convex|ortho|facade|80] [FACETS=16] [MARGIN=2] [FULL=1] python tools/exact_update_cost.py
(CGR_LINK: a folder with a link named curved_glass_reflections to this checkout). ortho: the convex panel
seen by the orthographic camera (the bench's worst case at FACETS=4); MARGIN: Exact's Margin (0: its frusta
not widened); FULL=1: every pane redrawn, as the bench's first ratio (else the add-on's defaults). The machine is shared: alternating rounds and keeping each
mode's best median takes the other loads out as far as that goes. Ends with compat.end_process (bpy can
hang in its shutdown), status 1 where it failed.
"""
import os
import sys
import time

sys.path.insert(0, os.environ.get("CGR_LINK", "/tmp/cgr/link"))
import bpy  # noqa: E402
import numpy as np  # noqa: E402

import curved_glass_reflections as cgr  # noqa: E402
from curved_glass_reflections import compat  # noqa: E402

cgr.register()
from curved_glass_reflections.benchmark import cases, curvature_scenes  # noqa: E402
from curved_glass_reflections.scene import update as scene_update  # noqa: E402

try:
    size = (320, 240)
    case = os.environ.get("CASE", "convex")
    scene, glass = (curvature_scenes.build_convex_panel(128, 16, size) if case == "convex"
                    else curvature_scenes.build_orthographic_panel(128, 16, size) if case == "ortho"
                    else curvature_scenes.build_street_facade(128, 16, size) if case == "facade"
                    else curvature_scenes.room_case(float(case), 128, 16, size))
    cases.facetize(glass, int(os.environ.get("FACETS", "16")), 256)
    cases.set_update_options(scene, os.environ.get("FULL") == "1")
    glass.curved_glass.correction_margin = float(os.environ.get("MARGIN", "2"))
    best = {}
    for _round in range(3):
        for mode in ("NONE", "VERTEX", "PIXEL"):
            glass.curved_glass.correction = mode
            scene.frame_set(1)
            scene_update.update_glass(glass, scene, bpy.context.evaluated_depsgraph_get())
            times = []
            for frame in range(2, 12):
                scene.frame_set(frame)
                depsgraph = bpy.context.evaluated_depsgraph_get()
                start = time.perf_counter()
                scene_update.update_glass(glass, scene, depsgraph)
                times.append((time.perf_counter() - start) * 1000.0)
            best[mode] = min(best.get(mode, 1e9), float(np.median(times)))
    print(f"{case}, {os.environ.get('FACETS', '16')} facets, Margin {glass.curved_glass.correction_margin:g}, "
          f"{'every pane redrawn' if os.environ.get('FULL') == '1' else 'defaults'}: update ms (best median of 3 rounds): " + ", ".join(f"{m} {v:.1f}" for m, v in best.items())
          + f"; Exact / Flat Panes {best['PIXEL'] / best['NONE']:.2f}x, Follow Curve / Flat Panes "
          f"{best['VERTEX'] / best['NONE']:.2f}x", flush=True)
    code = 0
except Exception:
    import traceback

    traceback.print_exc()
    code = 1
compat.end_process(code)
