"""The bench's curvature scenes, Exact against Flat Panes and Follow Curve (PSNR vs Cycles' mirror, same seed).

Usage: python tools/exact_cases.py [SAMPLES] (CGR_LINK: a folder with a link named curved_glass_reflections
to this checkout). Prints one line per scene and facet count. Ends with os._exit (bpy 4.2/4.5 hang at exit).
"""
import os
import sys
import time

sys.path.insert(0, os.environ.get("CGR_LINK", "/tmp/cgr/link"))
import bpy  # noqa: E402
import numpy as np  # noqa: E402

import curved_glass_reflections as cgr  # noqa: E402

cgr.register()
from curved_glass_reflections.benchmark import cases, curvature_scenes, imaging  # noqa: E402
from curved_glass_reflections.scene import update as scene_update  # noqa: E402
from curved_glass_reflections.scene.runtime import RUNTIME  # noqa: E402

SAMPLES = int(sys.argv[1]) if len(sys.argv) > 1 else 32
SIZE = (320, 240)
TEXTURE = 256
SCENES = [("room R=200", lambda: curvature_scenes.room_case(200.0, 128, 16, SIZE)),
          ("room R=100", lambda: curvature_scenes.room_case(100.0, 128, 16, SIZE)),
          ("room R=80", lambda: curvature_scenes.room_case(80.0, 128, 16, SIZE)),
          ("room R=80, 1 row", lambda: curvature_scenes.room_case(80.0, 128, 1, SIZE)),
          ("convex, 16 rows", lambda: curvature_scenes.build_convex_panel(128, 16, SIZE)),
          ("convex, 1 row", lambda: curvature_scenes.build_convex_panel(128, 1, SIZE))]
try:
    for label, build in SCENES:
        scene, glass = build()
        reference, _ = cases.with_material(glass, imaging.mirror_material(),
                                           lambda: imaging.render_linear(scene, SAMPLES, seed=7))
        mask = imaging.glass_mask(scene, glass)
        for facets in (16, 64):
            scene, glass = build()
            count = cases.facetize(glass, facets, TEXTURE)
            line = []
            for mode in ("NONE", "VERTEX", "PIXEL"):
                glass.curved_glass.correction = mode
                RUNTIME.rays.clear()
                RUNTIME.bvh.clear()
                scene_update.update_glass(glass, scene, bpy.context.evaluated_depsgraph_get())
                start = time.perf_counter()
                ours, _ = imaging.render_linear(scene, SAMPLES, seed=7)
                seconds = time.perf_counter() - start
                line.append(f"{mode} {imaging.psnr(ours, reference, mask):.2f} dB ({seconds:.2f} s)")
            print(f"{label}, {count} facets: " + ", ".join(line), flush=True)
except Exception:
    import traceback

    traceback.print_exc()
sys.stdout.flush()
os._exit(0)
