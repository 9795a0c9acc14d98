"""The order in which the benchmark runs, and what each section records.

Sections run one after the other in one process; a section that fails is
recorded under "errors" and the others still run. All medians and ratios
come from this one run.
"""

import datetime
import json
import math
import os
import platform
import time
import traceback

import bpy
import numpy as np

from .. import compat
from ..render import gpu_context, shaders
from ..scene.draw import render_glass
from ..scene.upload import apply_frame
from ..scene.runtime import RUNTIME
from . import cases, config, cubemap, curvature, features, imaging, orbit, report, viewdraw

SCHEMA = "cgr-bench/1"


def _cpu_model():
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as handle:
            for line in handle:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _usable_cores():
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count()


def _radius_key(radius):
    return "inf" if radius is None or math.isinf(radius) else f"{radius:g}"


def _radius_json(radius):
    return None if radius is None or math.isinf(radius) else float(radius)


def _ms_summary(values):
    return cases.summary(values)


class Bench:
    def __init__(self, mode, out):
        self.mode = mode
        self.out = out
        self.started = time.perf_counter()
        self.results = {
            "schema": SCHEMA,
            "mode": mode.name,
            "header": {},
            "settings": {},
            "setup": {},
            "table2": [],
            "table3": {},
            "accuracy": {},
            "scaling": {"facets": [], "polygons": [], "resolution": []},
            "features": {},
            "targets": [],
            "files": [],
            "errors": [],
        }
        self._smooth_refs = {}
        self._faceted_refs = {}
        self._faceted_acc = {}
        self._smooth_acc = {}
        self.images = {}

    # Helpers ---------------------------------------------------------------

    def log(self, message):
        print(f"bench: [{time.perf_counter() - self.started:7.1f} s] {message}", flush=True)

    def section(self, name, function):
        start = time.perf_counter()
        self.log(f"{name} ...")
        try:
            function()
        except Exception as error:  # keep the other sections
            self.results["errors"].append({"section": name, "error": f"{type(error).__name__}: {error}",
                                           "traceback": traceback.format_exc()})
            self.log(f"{name} FAILED: {type(error).__name__}: {error}")
        self.results.setdefault("section_seconds", {})[name] = round(time.perf_counter() - start, 2)

    # Header and setup ------------------------------------------------------

    def header(self):
        start = time.perf_counter()
        was_ready = gpu_context._ready
        gpu_context.ensure_gpu()
        gpu_init_ms = (time.perf_counter() - start) * 1000.0
        import gpu

        backend = gpu.platform.backend_type_get() if hasattr(gpu.platform, "backend_type_get") else None
        self.results["header"] = {
            "gpu": {"renderer": gpu.platform.renderer_get(), "vendor": gpu.platform.vendor_get(),
                    "version": gpu.platform.version_get(), "backend": backend},
            "cpu_model": _cpu_model(),
            "cpu_cores": os.cpu_count(),
            "cpu_cores_usable": _usable_cores(),
            "blender_version": bpy.app.version_string,
            "bpy_module": bool(getattr(bpy.app, "background", True)),
            "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "python": platform.python_version(),
            "numpy": np.__version__,
            "os": platform.platform(),
        }
        compiled_here = shaders._shader is None
        start = time.perf_counter()
        shaders.surface_shader()
        surface_ms = (time.perf_counter() - start) * 1000.0
        _shader, glass_ms = viewdraw.glass_shader()
        self.results["setup"] = {
            "gpu_init_ms": round(gpu_init_ms, 3) if not was_ready else None,
            "surface_shader_compile_ms": round(surface_ms, 3) if compiled_here else None,
            "bench_glass_shader_compile_ms": round(glass_ms, 3) if glass_ms else None,
            "note": "Shader compilation and GPU start are measured once here and never enter a timed "
                    "update; null means it had already happened in this process.",
        }
        m = self.mode
        self.results["settings"] = {
            "render_px": list(m.size), "hd_px": list(m.hd_size), "texture_resolution": m.texture,
            "timed_frames": m.frames, "warmup_frames": m.warmup, "projection": "WINDOW",
            "aa_samples": m.aa_samples, "reference_samples": m.reference_samples,
            "sweep_samples": list(m.sweep), "smooth_glass_segments": m.smooth_segments,
            "timing_glass_segments": 96, "cube_subsamples": m.cube_subsamples,
            "eevee": m.eevee,
        }

    # References ------------------------------------------------------------

    def smooth_reference(self, radius):
        """Cycles' perfect mirror on the smooth curved glass: (image, mask, info), cached."""
        key = _radius_key(radius)
        if key not in self._smooth_refs:
            m = self.mode
            scene, built = cases.build_room(radius, emission_only=True, segments=m.smooth_segments,
                                            size=m.size, smooth=True)
            glass = built["glass"]
            mirror = imaging.mirror_material()
            image, seconds = cases.with_material(
                glass, mirror, lambda: imaging.render_linear(scene, m.reference_samples, seed=7))
            mask = imaging.glass_mask(scene, glass)
            info = {"engine": "CYCLES", "samples": m.reference_samples, "seed": 7, "seconds": round(seconds, 3),
                    "glass_segments": m.smooth_segments, "shading": "smooth", "px": list(m.size)}
            self._smooth_refs[key] = (image, mask, info)
        return self._smooth_refs[key]

    def faceted_reference(self, radius, segments, samples=None, seed=1):
        """Cycles' perfect mirror on glass of `segments` planar columns: (image, mask, info), cached."""
        m = self.mode
        samples = samples or m.aa_samples
        key = (_radius_key(radius), segments, samples, seed)
        if key not in self._faceted_refs:
            scene, built = cases.build_room(radius, emission_only=True, segments=segments, size=m.size)
            glass = built["glass"]
            mirror = imaging.mirror_material()
            image, seconds = cases.with_material(glass, mirror,
                                                 lambda: imaging.render_linear(scene, samples, seed=seed))
            mask = imaging.glass_mask(scene, glass)
            info = {"engine": "CYCLES", "samples": samples, "seed": seed, "seconds": round(seconds, 3),
                    "glass_segments": segments, "shading": "flat", "px": list(m.size)}
            self._faceted_refs[key] = (image, mask, info)
        return self._faceted_refs[key]

    def faceted_accuracy(self, radius, facets, resolution=None):
        """Ours on glass of exactly `facets` planar columns against the mirror on the same glass.

        Both renders use seed 1, so they share their pixel-filter samples and the
        difference is the method's alone.
        """
        m = self.mode
        resolution = resolution or m.texture
        key = (_radius_key(radius), facets) + ((resolution,) if resolution != m.texture else ())
        if key not in self._faceted_acc:
            ref, mask, info = self.faceted_reference(radius, facets)
            scene, built = cases.build_room(radius, emission_only=True, segments=facets, size=m.size)
            count = cases.facetize(built["glass"], facets, resolution)
            ours, seconds = imaging.render_linear(scene, m.aa_samples, seed=1)
            result = imaging.compare(ours, ref, mask)
            result.update({"facets": count, "texture_resolution": resolution, "ours_samples": m.aa_samples,
                           "reference": info})
            self._faceted_acc[key] = result
        return self._faceted_acc[key]

    def smooth_accuracy(self, radius, facets):
        """Ours on the smooth curved glass (facetized into `facets`, 0 automatic) against its mirror."""
        key = (_radius_key(radius), facets)
        if key not in self._smooth_acc:
            m = self.mode
            ref, mask, info = self.smooth_reference(radius)
            scene, built = cases.build_room(radius, emission_only=True, segments=m.smooth_segments,
                                            size=m.size, smooth=True)
            count = cases.facetize(built["glass"], facets, m.texture)
            ours, seconds = imaging.render_linear(scene, m.aa_samples, seed=1)
            result = imaging.compare(ours, ref, mask)
            result.update({"facets": count, "ours_samples": m.aa_samples, "reference": info})
            self._smooth_acc[key] = result
            self.images[("smooth", key)] = ours
        return self._smooth_acc[key]

    # Table 2 ---------------------------------------------------------------

    def table2(self):
        m = self.mode
        paper = {(_radius_key(r), f): (ms, fps) for r, f, ms, fps in config.PAPER_TABLE2}
        for radius, facets in m.table2:
            scene, built = cases.build_room(radius, emission_only=False, segments=96, size=m.size)
            glass = built["glass"]
            polygons = cases.scene_polygons(scene)
            count = cases.facetize(glass, facets, m.texture, bare=False)
            timing = cases.time_updates(scene, glass, m.frames, m.warmup)
            # The same frames with the add-on's defaults: only changed, visible panes are redrawn.
            cases.set_update_options(scene, full=False)
            RUNTIME.previous.clear()
            timing_default = cases.time_updates(scene, glass, m.frames, m.warmup)
            figure = paper.get((_radius_key(radius), facets))
            entry = {
                "id": f"R{_radius_key(radius)}_F{facets or 'auto'}",
                "params": {"radius_cm": _radius_json(radius), "facets_requested": facets, "facets": count,
                           "glass_segments": 96, "texture_resolution": m.texture, "projection": "WINDOW",
                           "scene_polygons": polygons, "lit": True},
                "timings": timing,
                "timings_default": timing_default,
                "paper": ({"facets": facets, "ms_per_frame": figure[0], "fps": figure[1]} if figure else None),
                "ratio_paper_over_ours": (round(figure[0] / timing["update_ms"]["median"], 2) if figure else None),
            }
            self.log(f"  R={_radius_key(radius)} facets={count}: {timing['update_ms']['median']:.1f} ms/update")
            accuracy_facets = count if facets == 0 else facets
            faceted = dict(self.faceted_accuracy(radius, accuracy_facets))
            if facets == 0:
                faceted["note"] = (f"glass of {accuracy_facets} planar columns, the count automatic mode chose "
                                   "for the timed glass")
            if radius is None or math.isinf(radius):
                smooth = dict(faceted)
                smooth["note"] = "flat glass: the smooth and the faceted glass are the same plane"
            else:
                smooth = self.smooth_accuracy(radius, facets)
            entry["accuracy"] = {"faceted": faceted, "smooth": smooth}
            self.log(f"    PSNR faceted {faceted['psnr_db']:.2f} dB, smooth {smooth['psnr_db']:.2f} dB")
            self.results["table2"].append(entry)

    # Table 3 ---------------------------------------------------------------

    def _upload_ms(self, pixels):
        """The add-on's upload path (Image.pixels.foreach_set + update) for an array of this size."""
        height, width = pixels.shape[:2]
        image = bpy.data.images.get("CGR Bench Upload")
        if image is None or tuple(image.size) != (width, height):
            if image is not None:
                bpy.data.images.remove(image)
            image = bpy.data.images.new("CGR Bench Upload", width, height, alpha=True, float_buffer=True)
        start = time.perf_counter()
        image.pixels.foreach_set(pixels.ravel())
        image.update()
        return (time.perf_counter() - start) * 1000.0

    def _time_cubemap(self, scene, glass, face):
        """Per-frame regeneration of the cube map over the falling apple, warm-up excluded."""
        m = self.mode
        totals, draws, reads, uploads = [], [], [], []
        centre = cubemap.glass_centre(glass)
        for index in range(m.warmup + m.frames):
            scene.frame_set(scene.frame_start + index)
            depsgraph = bpy.context.evaluated_depsgraph_get()
            start = time.perf_counter()
            pixels, timing, _ = cubemap.render_cubemap(scene, depsgraph, glass, face, centre)
            upload = self._upload_ms(pixels)
            total = (time.perf_counter() - start) * 1000.0
            if index < m.warmup:
                continue
            totals.append(total)
            draws.append(timing.draw_ms)
            reads.append(timing.readback_ms)
            uploads.append(upload)
        return {"generation_ms": _ms_summary(totals), "draw_ms": _ms_summary(draws),
                "readback_ms": _ms_summary(reads), "upload_ms": _ms_summary(uploads),
                "texture_bytes": int(6 * face * face * 16)}

    def table3(self):
        m = self.mode
        scene, built = cases.build_room(None, emission_only=False, segments=96, size=m.size)
        glass = built["glass"]
        cases.facetize(glass, 1, m.texture, bare=False)
        timing = cases.time_updates(scene, glass, m.frames, m.warmup)
        tile = list(glass.curved_glass.facet_data[0].tile)
        face = max(4, int(round(math.sqrt(tile[2] * tile[3]))))
        cube = self._time_cubemap(scene, glass, face)
        scene.frame_set(scene.frame_start)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        frame = render_glass(glass, scene, depsgraph)
        apply_frame(glass, scene, frame)
        cube_pixels, _t, _c = cubemap.render_cubemap(scene, depsgraph, glass, face)
        drawing = {}
        for label, size in (("render_px", m.size), ("hd_px", m.hd_size)):
            scene.render.resolution_x, scene.render.resolution_y = size
            drawer = viewdraw.ViewDrawer(scene, glass, depsgraph, *size)
            try:
                ours_tex = viewdraw.texture_from_pixels(frame.pixels)
                cube_tex = viewdraw.texture_from_pixels(cube_pixels)
                drawing[label] = {
                    "px": list(size),
                    "ours_ms": _ms_summary(drawer.time_draws(ours_tex, 0, repeats=m.draw_repeats)),
                    "cubemap_ms": _ms_summary(drawer.time_draws(cube_tex, 1, face, (3 * face, 2 * face),
                                                                repeats=m.draw_repeats)),
                }
            finally:
                drawer.free()
        scene.render.resolution_x, scene.render.resolution_y = m.size
        ours_gen = timing["update_ms"]["median"]
        cube_gen = cube["generation_ms"]["median"]
        ours_draw = drawing["render_px"]["ours_ms"]["median"]
        cube_draw = drawing["render_px"]["cubemap_ms"]["median"]
        accuracy = self._table3_accuracy(face)
        p = config.PAPER_TABLE3
        self.results["table3"] = {
            "params": {"radius_cm": None, "facets": 1, "tile_px": tile[2:], "cube_face_px": face,
                       "texture_resolution": m.texture, "drawing_px": list(m.size), "lit": True},
            "ours": {"generation_ms": timing["update_ms"], "generation_split": {
                         k: timing[k] for k in ("draw_ms", "readback_ms", "upload_ms", "other_ms")},
                     "drawing_ms": drawing["render_px"]["ours_ms"],
                     "drawing_hd_ms": drawing["hd_px"]["ours_ms"],
                     "texture_bytes": timing["texture_bytes"], "accuracy": accuracy.get("ours")},
            "cubemap": {"generation_ms": cube["generation_ms"], "generation_split": {
                            k: cube[k] for k in ("draw_ms", "readback_ms", "upload_ms")},
                        "drawing_ms": drawing["render_px"]["cubemap_ms"],
                        "drawing_hd_ms": drawing["hd_px"]["cubemap_ms"],
                        "texture_bytes": cube["texture_bytes"], "accuracy": accuracy.get("cubemap")},
            "paper": p,
            "ratios_paper_over_ours": {
                "ours_generation": round(p["ours"]["generation_ms"] / ours_gen, 2),
                "ours_drawing": round(p["ours"]["drawing_ms"] / ours_draw, 2),
                "envmap_generation": round(p["envmap"]["generation_ms"] / cube_gen, 2),
                "envmap_drawing": round(p["envmap"]["drawing_ms"] / cube_draw, 2),
            },
            "per_frame_ms": {
                "ours_regenerated": round(ours_gen + ours_draw, 3),
                "cubemap_regenerated": round(cube_gen + cube_draw, 3),
                "cubemap_generated_once": round(cube_draw, 3),
                "cubemap_generated_once_first_frame": round(cube_gen + cube_draw, 3),
            },
            "fit": {
                "note": "Cost of f frames and x facets from this run: ours y = (a x + d) f, "
                        "cube map regenerated y = (g + e) f, generated once y = g + e f.",
                "ours_ms_per_facet_frame_a": round(ours_gen, 3), "ours_draw_ms_d": round(ours_draw, 3),
                "cube_generation_ms_g": round(cube_gen, 3), "cube_draw_ms_e": round(cube_draw, 3),
                "paper": config.PAPER_FIT,
            },
        }

    def _table3_accuracy(self, face):
        """Flat glass, emission-only room: ours and the cube map against the mirror on the same glass."""
        m = self.mode
        ours = self.faceted_accuracy(None, 1)
        ref, mask, info = self.faceted_reference(None, 1)
        scene, built = cases.build_room(None, emission_only=True, segments=1, size=m.size)
        glass = built["glass"]
        depsgraph = bpy.context.evaluated_depsgraph_get()
        pixels, _t, _c = cubemap.render_cubemap(scene, depsgraph, glass, face)
        image, missed = cubemap.reflection_image(scene, scene.camera, glass, depsgraph, mask, pixels, face, ref,
                                                 m.cube_subsamples)
        result = imaging.compare(image, ref, mask)
        result.update({"reference": info, "missed_ray_fraction": round(missed, 5)})
        return {"ours": ours, "cubemap": result}

    # Accuracy: cube maps, Cycles, EEVEE --------------------------------------

    def _table2_entry(self, radius, facets):
        for entry in self.results["table2"]:
            p = entry["params"]
            if _radius_key(radius) == _radius_key(p["radius_cm"]) and p["facets_requested"] == facets:
                return entry
        return None

    def _paper_case(self):
        """(radius, facets) of the case the accuracy section studies: R = 80 cm at the paper's 40 facets."""
        cases_ = [c for c in self.mode.table2 if c[1]]
        fixed = [c for c in cases_ if c[0] == 80.0]
        return fixed[-1] if fixed else cases_[-1]

    def accuracy(self):
        m = self.mode
        radius, facets = self._paper_case()
        # These build (or reuse) files of their own, so they come before this section's scene.
        ref, mask, ref_info = self.smooth_reference(radius)
        ours_acc = self.smooth_accuracy(radius, facets)
        entry = self._table2_entry(radius, facets)
        update_ms = entry["timings"]["update_ms"]["median"] if entry else None
        # Cube maps are timed in the lit room, as the updates of Table 2 are.
        lit_scene, lit_built = cases.build_room(radius, emission_only=False, segments=96, size=m.size)
        cube_timings = {face: self._time_cubemap(lit_scene, lit_built["glass"], face) for face in m.cube_faces}

        # Ours on the smooth glass, and its drawing at both resolutions.
        scene, built = cases.build_room(radius, emission_only=True, segments=m.smooth_segments, size=m.size,
                                        smooth=True)
        glass = built["glass"]
        count = cases.facetize(glass, facets, m.texture)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        frame = render_glass(glass, scene, depsgraph)
        draws = {}
        for label, size in (("render_px", m.size), ("hd_px", m.hd_size)):
            scene.render.resolution_x, scene.render.resolution_y = size
            drawer = viewdraw.ViewDrawer(scene, glass, depsgraph, *size)
            try:
                texture = viewdraw.texture_from_pixels(frame.pixels)
                draws[label] = _ms_summary(drawer.time_draws(texture, 0, repeats=m.draw_repeats))
                if label == "render_px":
                    _ms, gpu_image = drawer.draw(texture, 0, read=True)
            finally:
                drawer.free()
        scene.render.resolution_x, scene.render.resolution_y = m.size
        gpu_acc = imaging.compare(gpu_image, ref, mask)
        ours_frame = (update_ms or 0.0) + draws["render_px"]["median"]
        ours_hd = (update_ms or 0.0) + draws["hd_px"]["median"]
        methods = [{
            "method": "ours", "facets": count, "radius_cm": _radius_json(radius),
            "time_ms": round(ours_frame, 3), "time_hd_ms": round(ours_hd, 3),
            "time_note": "median update (Table 2, lit room) + GPU drawing of the frame",
            "update_ms": update_ms, "drawing_ms": draws["render_px"], "drawing_hd_ms": draws["hd_px"],
            "psnr_db": ours_acc["psnr_db"], "ssim": ours_acc["ssim"],
            "gpu_drawn": {"psnr_db": gpu_acc["psnr_db"], "ssim": gpu_acc["ssim"],
                          "note": "the same reflection drawn by the GPU view (no anti-aliasing) instead of "
                                  "displayed by Cycles"},
        }]
        # Cube maps (regenerated every frame) at several face sizes.
        cube_best = None
        for face in m.cube_faces:
            timing = cube_timings[face]
            scene.frame_set(scene.frame_start)
            depsgraph = bpy.context.evaluated_depsgraph_get()
            pixels, _t, _c = cubemap.render_cubemap(scene, depsgraph, glass, face)
            image, missed = cubemap.reflection_image(scene, scene.camera, glass, depsgraph, mask, pixels, face,
                                                     ref, m.cube_subsamples)
            drawer = viewdraw.ViewDrawer(scene, glass, depsgraph, *m.size)
            try:
                texture = viewdraw.texture_from_pixels(pixels)
                drawing = _ms_summary(drawer.time_draws(texture, 1, face, (3 * face, 2 * face),
                                                        repeats=m.draw_repeats))
            finally:
                drawer.free()
            acc = imaging.compare(image, ref, mask)
            item = {"method": "cubemap", "face_px": face, "generation_ms": timing["generation_ms"],
                    "drawing_ms": drawing,
                    "time_ms": round(timing["generation_ms"]["median"] + drawing["median"], 3),
                    "time_note": "regenerated every frame (lit room): six faces drawn, read back, uploaded; "
                                 "then the frame drawn",
                    "psnr_db": acc["psnr_db"], "ssim": acc["ssim"], "missed_ray_fraction": round(missed, 5)}
            methods.append(item)
            self.images[("cubemap", face)] = image
            cube_best = face
            self.log(f"  cube map {face} px: {item['time_ms']:.1f} ms, {acc['psnr_db']:.2f} dB")
        self.images["cubemap_face"] = cube_best
        # Ours at other facet counts, for the Pareto front (filled by the facet scaling).
        sweeps = {}
        for kind in ("smooth", "faceted"):
            sweeps[kind] = self._cycles_sweep(kind, radius, facets, count, update_ms, draws, methods)
        eevee = self._eevee(radius, ref, mask) if m.eevee else {
            "skipped": True, "reason": f"left out of the {m.name} mode: its first frame compiles EEVEE's shaders, "
                                       "about 45 s with llvmpipe and a cold shader cache; CGR_BENCH_EEVEE=1 "
                                       "runs it"}
        if not eevee.get("skipped"):
            methods.append({"method": "eevee", "time_ms": eevee["seconds"] * 1000.0, "psnr_db": eevee["psnr_db"],
                            "ssim": eevee["ssim"], "samples": eevee["samples"],
                            "time_note": "first frame, shader compilation included"})
        self.results["accuracy"] = {
            "case": {"radius_cm": _radius_json(radius), "facets": count, "px": list(m.size)},
            "reference": ref_info,
            "methods": methods,
            "cycles_sweep": sweeps,
            "eevee": eevee,
        }

    def _cycles_sweep(self, kind, radius, facets, count, update_ms, draws, methods):
        """Cycles at 1, 2, 4 ... samples against the high-sample reference; the count that matches ours."""
        m = self.mode
        if kind == "smooth":
            ref, mask, info = self.smooth_reference(radius)
            scene, built = cases.build_room(radius, emission_only=True, segments=m.smooth_segments, size=m.size,
                                            smooth=True)
            ours = self.smooth_accuracy(radius, facets)
            ours_psnr, ours_ssim = ours["psnr_db"], ours["ssim"]
        else:
            ref, mask, info = self.faceted_reference(radius, count, samples=m.reference_samples, seed=7)
            scene, built = cases.build_room(radius, emission_only=True, segments=count, size=m.size)
            cases.facetize(built["glass"], count, m.texture)
            ours_image, _s = imaging.render_linear(scene, m.aa_samples, seed=1)
            acc = imaging.compare(ours_image, ref, mask)
            ours_psnr, ours_ssim = acc["psnr_db"], acc["ssim"]
        glass = built["glass"]
        mirror = imaging.mirror_material()
        rows = []
        for samples in m.sweep:
            image, seconds = cases.with_material(glass, mirror,
                                                 lambda s=samples: imaging.render_linear(scene, s, seed=1))
            acc = imaging.compare(image, ref, mask)
            rows.append({"samples": samples, "seconds": round(seconds, 3), "psnr_db": acc["psnr_db"],
                         "ssim": acc["ssim"]})
            if kind == "smooth":
                self.images[("cycles", samples)] = image
                methods.append({"method": "cycles", "samples": samples, "time_ms": round(seconds * 1000.0, 3),
                                "psnr_db": acc["psnr_db"], "ssim": acc["ssim"],
                                "time_note": "one render call at the accuracy resolution"})
        needed = next((r["samples"] for r in rows if r["psnr_db"] >= ours_psnr), None)
        used = needed if needed is not None else rows[-1]["samples"]
        scene.render.resolution_x, scene.render.resolution_y = m.hd_size
        _image, hd_seconds = cases.with_material(glass, mirror,
                                                 lambda: imaging.render_linear(scene, used, seed=1))
        scene.render.resolution_x, scene.render.resolution_y = m.size
        bench_seconds = next(r["seconds"] for r in rows if r["samples"] == used)
        ours_ms = (update_ms or 0.0) + draws["render_px"]["median"]
        ours_hd_ms = (update_ms or 0.0) + draws["hd_px"]["median"]
        if kind == "smooth":
            self.images["cycles_matched"] = used
        return {
            "reference": info,
            "ours_psnr_db": ours_psnr, "ours_ssim": ours_ssim,
            "rows": rows,
            "samples_to_match_ours": needed,
            "note": (None if needed is not None else
                     f"no tested count reached ours; the times are for {used} samples, a lower bound"),
            "cycles_ms": round(bench_seconds * 1000.0, 3),
            "cycles_hd_ms": round(hd_seconds * 1000.0, 3),
            "cycles_hd_samples": used,
            "ours_ms": round(ours_ms, 3), "ours_hd_ms": round(ours_hd_ms, 3),
            "speedup": round(bench_seconds * 1000.0 / ours_ms, 3),
            "speedup_hd": round(hd_seconds * 1000.0 / ours_hd_ms, 3),
            "px": list(m.size), "hd_px": list(m.hd_size),
        }

    def _eevee(self, radius, ref, mask):
        m = self.mode
        scene, built = cases.build_room(radius, emission_only=True, segments=m.smooth_segments, size=m.size,
                                        smooth=True)
        glass = built["glass"]
        probe_data = bpy.data.lightprobes.new("Bench Sphere Probe", "SPHERE")
        probe = bpy.data.objects.new("Bench Sphere Probe", probe_data)
        scene.collection.objects.link(probe)
        centre = cubemap.glass_centre(glass)
        probe.location = (centre[0], centre[1] - 0.1, centre[2])
        if hasattr(probe_data, "influence_distance"):
            probe_data.influence_distance = 5.0
        eevee = scene.eevee
        if hasattr(eevee, "use_raytracing"):
            eevee.use_raytracing = True
        engine = compat.eevee_engine_id()
        image, seconds = cases.with_material(glass, imaging.mirror_material(),
                                             lambda: imaging.render_linear(scene, m.eevee_samples, engine=engine))
        acc = imaging.compare(image, ref, mask)
        self.images["eevee"] = image
        return {"skipped": False, "engine": engine, "samples": m.eevee_samples, "seconds": round(seconds, 3),
                "psnr_db": acc["psnr_db"], "ssim": acc["ssim"],
                "setup": "sphere light probe at the glass centre, screen-space ray tracing on; first frame"}

    # Scaling -----------------------------------------------------------------

    def scaling_facets(self):
        m = self.mode
        for facets in m.scaling_facets:
            scene, built = cases.build_room(80.0, emission_only=False, segments=m.smooth_segments, size=m.size)
            count = cases.facetize(built["glass"], facets, m.texture, bare=False)
            timing = cases.time_updates(scene, built["glass"], m.frames, m.warmup)
            polygons = cases.scene_polygons(scene)
            entry = {"params": {"radius_cm": 80.0, "facets": count, "glass_segments": m.smooth_segments,
                                "texture_resolution": m.texture, "scene_polygons": polygons},
                     "timings": timing,
                     "paper_ms": round(config.PAPER_FIT["ours_ms_per_facet_frame"] * count, 1),
                     "accuracy": {"faceted": self.faceted_accuracy(80.0, facets),
                                  "smooth": self.smooth_accuracy(80.0, facets)}}
            self.results["scaling"]["facets"].append(entry)
            self.log(f"  {count} facets: {timing['update_ms']['median']:.1f} ms, "
                     f"{entry['accuracy']['faceted']['psnr_db']:.1f} / {entry['accuracy']['smooth']['psnr_db']:.1f} dB")

    def _paper_facets(self):
        return self._paper_case()[1]

    def scaling_polygons(self):
        m = self.mode
        facets = self._paper_facets()
        for target in m.scaling_polygons:
            scene, built = cases.build_room(80.0, emission_only=False, segments=96, size=m.size)
            polygons = cases.add_clutter(scene, target)
            count = cases.facetize(built["glass"], facets, m.texture, bare=False)
            timing = cases.time_updates(scene, built["glass"], m.frames, m.warmup)
            self.results["scaling"]["polygons"].append(
                {"params": {"radius_cm": 80.0, "facets": count, "target_polygons": target,
                            "scene_polygons": polygons, "texture_resolution": m.texture},
                 "timings": timing})
            self.log(f"  {polygons} polygons: {timing['update_ms']['median']:.1f} ms")

    def scaling_resolution(self):
        m = self.mode
        facets = self._paper_facets()
        for resolution in m.scaling_resolution:
            scene, built = cases.build_room(80.0, emission_only=False, segments=96, size=m.size)
            count = cases.facetize(built["glass"], facets, resolution, bare=False)
            timing = cases.time_updates(scene, built["glass"], m.frames, m.warmup)
            polygons = cases.scene_polygons(scene)
            accuracy = self.faceted_accuracy(80.0, facets, resolution)  # in a fresh file of its own
            self.results["scaling"]["resolution"].append(
                {"params": {"radius_cm": 80.0, "facets": count, "texture_resolution": resolution,
                            "scene_polygons": polygons},
                 "timings": timing, "accuracy": {"faceted": accuracy}})
            self.log(f"  texture {resolution}: {timing['update_ms']['median']:.1f} ms, {accuracy['psnr_db']:.2f} dB")

    # Scaling features (issue 6) ---------------------------------------------

    FEATURES = ("coplanar_wall", "street_culling", "bake", "dirty_tracking")

    def feature(self, name):
        """One of benchmark/features.py's measurements, into results["features"][name]."""
        result = getattr(features, f"measure_{name}")(self.mode)
        self.results["features"][name] = result
        self.log(f"  {name}: {features.summary_line(name, result)}")

    def orbit(self):
        """The viewer's eye (issue 14): settled and moving update rates over a scripted orbit."""
        result = orbit.measure_orbit(self.mode)
        self.results["orbit"] = result
        self.log(f"  orbit: {orbit.summary_line(result)}")

    def pareto(self):
        """Ours at every facet count of the facet scaling, added to the accuracy methods."""
        methods = self.results["accuracy"].get("methods")
        if methods is None:
            return
        draw = next((x["drawing_ms"]["median"] for x in methods if x["method"] == "ours"), 0.0)
        for entry in self.results["scaling"]["facets"]:
            methods.append({"method": "ours_scaling", "facets": entry["params"]["facets"],
                            "time_ms": round(entry["timings"]["update_ms"]["median"] + draw, 3),
                            "psnr_db": entry["accuracy"]["smooth"]["psnr_db"],
                            "ssim": entry["accuracy"]["smooth"]["ssim"],
                            "time_note": "median update (glass of 256 columns, lit) + GPU drawing"})

    # Outputs -----------------------------------------------------------------

    def outputs(self):
        files = []
        files += report.write_plots(self.results, self.out)
        files += curvature.write_plot(self.results, self.out)
        strip = report.write_strip(self, self.out)
        if strip:
            files.append(strip)
        self.results["files"] = [os.path.basename(f) for f in files] + ["results.json", "results.md"]

    def run(self):
        self.section("header", self.header)
        self.section("table2", self.table2)
        self.section("table3", self.table3)
        self.section("scaling_facets", self.scaling_facets)
        self.section("accuracy", self.accuracy)
        self.section("pareto", self.pareto)
        self.section("scaling_polygons", self.scaling_polygons)
        self.section("scaling_resolution", self.scaling_resolution)
        for name in self.FEATURES:
            self.section(f"features_{name}", lambda name=name: self.feature(name))
        self.section("curvature", lambda: curvature.run_section(self))
        self.section("orbit", self.orbit)
        self.section("targets", lambda: self.results.__setitem__("targets", report.targets(self.results)))
        self.section("outputs", self.outputs)
        self.results["wall_seconds"] = round(time.perf_counter() - self.started, 2)
        self.results["peak_rss_bytes"] = cases.peak_rss_bytes()
        clean = report.sanitise(self.results)
        problems = report.validate(clean)
        clean["validation_problems"] = problems
        with open(os.path.join(self.out, "results.json"), "w", encoding="utf-8") as handle:
            json.dump(clean, handle, indent=1, allow_nan=False)
        markdown = report.markdown(clean)
        with open(os.path.join(self.out, "results.md"), "w", encoding="utf-8") as handle:
            handle.write(markdown)
        print(markdown, flush=True)
        self.log(f"wrote {self.out}/results.json and results.md in {clean['wall_seconds']:.1f} s")
        return 0 if not clean["errors"] and not problems else 1


def run(quick=False, out="bench", smoke=False):
    mode = config.mode_for(quick, smoke)
    os.makedirs(out, exist_ok=True)
    return Bench(mode, out).run()
