"""Exact curvature probe: PSNR of NONE / VERTEX / PIXEL against Cycles mirror, update ms, render s.

Usage: W=320 H=240 S=32 SEED=7 [CASE=convex|80] [MARGIN=2] [LIN=8 SEC=4] [PROJ=PAPER] [EVALINTERP=Linear]
       python tools/exact_probe.py ROWS FACETS RESOLUTION
(writes /tmp/cgr/pixel.png, ref.png, diff.png). Ends with os._exit (bpy 4.2/4.5 hang at exit).
"""
import os, sys, time

sys.path.insert(0, os.environ.get("CGR_LINK", "/tmp/cgr/link"))  # a folder holding a link named curved_glass_reflections to this checkout
import bpy, numpy as np
import curved_glass_reflections as cgr
cgr.register()
from curved_glass_reflections.benchmark import cases, imaging, curvature
from curved_glass_reflections.scene import update as scene_update
from curved_glass_reflections.core import exact as _exact
if os.environ.get("LIN"): _exact.LINEAR_STEPS = int(os.environ["LIN"]); _exact.SECANT_STEPS = int(os.environ["SEC"])
from curved_glass_reflections.scene.runtime import RUNTIME
rows = int(sys.argv[1]) if len(sys.argv) > 1 else 1
facets = int(sys.argv[2]) if len(sys.argv) > 2 else 16
size = (int(os.environ.get("W", 96)), int(os.environ.get("H", 72))); SAMPLES = int(os.environ.get("S", 16)); SEED = int(os.environ.get("SEED", 1))
build = (lambda: curvature.build_convex_panel(64, rows, size)) if os.environ.get("CASE", "convex") == "convex" else (lambda: curvature._room_case(float(os.environ["CASE"]), 128, rows, size))
try:
    scene, glass = build()
    ref, secs = cases.with_material(glass, imaging.mirror_material(), lambda: imaging.render_linear(scene, SAMPLES, seed=7))
    mask = imaging.glass_mask(scene, glass)
    print("mask", mask.sum(), "ref s", secs)
    ref2, _ = cases.with_material(glass, imaging.mirror_material(), lambda: imaging.render_linear(scene, SAMPLES, seed=SEED)); print("ceiling %.2f" % imaging.psnr(ref2, ref, mask))
    cases.facetize(glass, facets, int(sys.argv[3]) if len(sys.argv) > 3 else 128, projection=os.environ.get("PROJ", "WINDOW"))
    for mode in ("NONE", "VERTEX", "PIXEL"):
        glass.curved_glass.correction = mode; glass.curved_glass.correction_margin = float(os.environ.get("MARGIN", 2.0))
        RUNTIME.rays.clear(); RUNTIME.bvh.clear()
        dg = bpy.context.evaluated_depsgraph_get()
        t = time.perf_counter(); scene_update.update_glass(glass, scene, dg); ms = (time.perf_counter()-t)*1000
        if mode == "PIXEL" and os.environ.get("EVALINTERP"):
            for g in bpy.data.node_groups:
                if g.name.endswith("Eval"):
                    for n in g.nodes:
                        if n.bl_idname == "ShaderNodeTexImage": n.interpolation = os.environ["EVALINTERP"]
        t = time.perf_counter(); scene_update.update_glass(glass, scene, bpy.context.evaluated_depsgraph_get()); ms2 = (time.perf_counter()-t)*1000
        ours, s = imaging.render_linear(scene, SAMPLES, seed=SEED)
        print(mode, "psnr %.2f" % imaging.psnr(ours, ref, mask), "update ms %.1f %.1f" % (ms, ms2), "render s %.2f" % s, flush=True)
        if mode == "PIXEL":
            img = glass.curved_glass.image
            px = imaging.image_pixels(img)
            print("alpha range", px[...,3].min(), np.median(px[...,3]), px[...,3].max())
            imaging.save_png(imaging.display_rgba(ours), "/tmp/cgr/pixel.png")
            imaging.save_png(imaging.display_rgba(ref), "/tmp/cgr/ref.png"); imaging.save_png(imaging.difference_rgba(ours, ref, mask), "/tmp/cgr/diff.png")
except Exception:
    import traceback; traceback.print_exc()
sys.stdout.flush(); os._exit(0)
