"""results.json checked: every figure a section recorded is there, finite and sane."""

import math

import numpy as np

from . import features_report

MODES = ("full", "quick", "smoke")


def sanitise(value):
    """Plain JSON values: numpy scalars to Python, tuples to lists, inf/NaN to None."""
    if isinstance(value, dict):
        return {str(k): sanitise(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [sanitise(v) for v in value]
    if isinstance(value, np.ndarray):
        return sanitise(value.tolist())
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (float, np.floating)):
        value = float(value)
        return value if math.isfinite(value) else None
    return value


def _positive(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and x > 0


def _non_negative(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and x >= 0


def _check_summary(problems, where, s, positive=True, min_n=1):
    if not isinstance(s, dict):
        problems.append(f"{where}: missing")
        return
    ok = _positive if positive else _non_negative
    for key in ("median", "min", "max"):
        if not ok(s.get(key)):
            problems.append(f"{where}.{key} = {s.get(key)!r} is not a {'positive' if positive else 'non-negative'} "
                            "number")
    if all(_non_negative(s.get(k)) for k in ("median", "min", "max")):
        if not s["min"] <= s["median"] <= s["max"]:
            problems.append(f"{where}: min <= median <= max does not hold ({s})")
    if not isinstance(s.get("n"), int) or s["n"] < min_n:
        problems.append(f"{where}.n = {s.get('n')!r}, fewer than {min_n} frames")


def _check_accuracy(problems, where, a, low=10.0, high=80.0):
    if not isinstance(a, dict):
        problems.append(f"{where}: missing")
        return
    p = a.get("psnr_db")
    if not isinstance(p, (int, float)) or not low <= p <= high:
        problems.append(f"{where}.psnr_db = {p!r} is outside the plausible {low}-{high} dB")
    s = a.get("ssim")
    if not isinstance(s, (int, float)) or not -1.0 <= s <= 1.0:
        problems.append(f"{where}.ssim = {s!r} is outside [-1, 1]")
    if not _positive(a.get("pixels", 1)):
        problems.append(f"{where}.pixels = {a.get('pixels')!r}: no glass pixels were compared")


def _check_timings(problems, where, t, min_n, full=True):
    if not isinstance(t, dict):
        problems.append(f"{where}: missing")
        return
    _check_summary(problems, f"{where}.update_ms", t.get("update_ms"), True, min_n)
    # Only what changed is drawn where not full: a frame with nothing to draw runs no GPU pass (0 ms).
    _check_summary(problems, f"{where}.draw_ms", t.get("draw_ms"), full, min_n)
    for key in ("readback_ms", "upload_ms", "other_ms"):
        _check_summary(problems, f"{where}.{key}", t.get(key), False, min_n)
    if all(isinstance(t.get(k), dict) and _positive(t[k].get("median")) for k in ("update_ms", "draw_ms")):
        if t["draw_ms"]["median"] > t["update_ms"]["median"] * 1.001:
            problems.append(f"{where}: the draw share exceeds the whole update")
    for key in ("fps", "texture_bytes", "peak_rss_bytes", "first_update_ms"):
        if not _positive(t.get(key)):
            problems.append(f"{where}.{key} = {t.get(key)!r} is not positive")
    facets, groups = t.get("facets"), t.get("groups")
    rendered = t.get("facets_rendered_per_frame")
    if not isinstance(facets, int) or facets < 1:
        problems.append(f"{where}.facets = {facets!r}")
    elif not isinstance(groups, int) or not 1 <= groups <= facets:
        problems.append(f"{where}.groups = {groups!r} for {facets} facets")
    elif not isinstance(rendered, int) or not 0 <= rendered <= groups:
        problems.append(f"{where}: {rendered!r} of {groups} cameras re-rendered per frame")
    elif full and rendered != groups:
        problems.append(f"{where}: a full update re-rendered {rendered} of {groups} cameras")


def validate(results):
    """Problems with a results.json object, as sentences; empty when it is well formed and sane."""
    problems = []
    if results.get("schema") != "cgr-bench/1":
        problems.append(f"schema is {results.get('schema')!r}")
    mode = results.get("mode")
    if mode not in MODES:
        problems.append(f"mode is {mode!r}")
    min_n = 2 if mode == "smoke" else 5
    header = results.get("header") or {}
    gpu = header.get("gpu") or {}
    if not gpu.get("renderer"):
        problems.append("header.gpu.renderer is empty")
    for key in ("cpu_model", "blender_version", "date"):
        if not header.get(key):
            problems.append(f"header.{key} is empty")
    if not _positive(header.get("cpu_cores")):
        problems.append("header.cpu_cores is not positive")
    table2 = results.get("table2")
    if not table2:
        problems.append("table2 is empty")
    for entry in table2 or []:
        where = f"table2[{entry.get('id')}]"
        _check_timings(problems, f"{where}.timings", entry.get("timings"), min_n)
        if entry.get("timings_default") is not None:
            _check_timings(problems, f"{where}.timings_default", entry["timings_default"], min_n, full=False)
        acc = entry.get("accuracy") or {}
        _check_accuracy(problems, f"{where}.accuracy.faceted", acc.get("faceted"))
        _check_accuracy(problems, f"{where}.accuracy.smooth", acc.get("smooth"))
        if entry.get("paper") and not _positive(entry.get("ratio_paper_over_ours")):
            problems.append(f"{where}.ratio_paper_over_ours is not positive")
    t3 = results.get("table3") or {}
    for side in ("ours", "cubemap"):
        part = t3.get(side)
        if not isinstance(part, dict):
            problems.append(f"table3.{side} is missing")
            continue
        _check_summary(problems, f"table3.{side}.generation_ms", part.get("generation_ms"), True, min_n)
        _check_summary(problems, f"table3.{side}.drawing_ms", part.get("drawing_ms"), True, 1)
        _check_accuracy(problems, f"table3.{side}.accuracy", part.get("accuracy"), low=5.0)
    acc = results.get("accuracy") or {}
    methods = acc.get("methods") or []
    kinds = {m.get("method") for m in methods}
    for needed in ("ours", "cubemap", "cycles"):
        if needed not in kinds:
            problems.append(f"accuracy.methods has no {needed!r} entry")
    for i, m in enumerate(methods):
        if not _positive(m.get("time_ms")):
            problems.append(f"accuracy.methods[{i}] ({m.get('method')}).time_ms = {m.get('time_ms')!r}")
        _check_accuracy(problems, f"accuracy.methods[{i}] ({m.get('method')})", m, low=5.0, high=100.0)
    for kind in ("smooth", "faceted", "smooth_exact"):
        sweep = (acc.get("cycles_sweep") or {}).get(kind)
        if not isinstance(sweep, dict):
            problems.append(f"accuracy.cycles_sweep.{kind} is missing")
            continue
        for key in ("cycles_ms", "cycles_hd_ms", "ours_ms", "ours_hd_ms", "speedup", "speedup_hd"):
            if not _positive(sweep.get(key)):
                problems.append(f"accuracy.cycles_sweep.{kind}.{key} = {sweep.get(key)!r}")
        rows = sweep.get("rows") or []
        if not rows:
            problems.append(f"accuracy.cycles_sweep.{kind}.rows is empty")
        psnrs = [r.get("psnr_db") for r in rows]
        if any(not isinstance(p, (int, float)) for p in psnrs):
            problems.append(f"accuracy.cycles_sweep.{kind}: a PSNR is missing")
    scaling = results.get("scaling") or {}
    for key in ("facets", "polygons", "resolution"):
        series = scaling.get(key)
        if not series:
            problems.append(f"scaling.{key} is empty")
            continue
        for j, entry in enumerate(series):
            _check_timings(problems, f"scaling.{key}[{j}].timings", entry.get("timings"), min_n)
    for j, entry in enumerate(scaling.get("facets") or []):
        for kind in ("faceted", "smooth"):
            _check_accuracy(problems, f"scaling.facets[{j}].accuracy.{kind}", (entry.get("accuracy") or {}).get(kind))
    problems += features_report.problems(results, _check_timings, min_n)
    targets = results.get("targets")
    if not targets:
        problems.append("targets is empty")
    for t in targets or []:
        if t.get("met") not in (True, False, None):
            problems.append(f"target {t.get('name')!r}: met is {t.get('met')!r}")
    if not _positive(results.get("wall_seconds")):
        problems.append("wall_seconds is not positive")
    return problems


# Targets -----------------------------------------------------------------------
