"""Soak test: one long fuzz run, with memory watched (`make soak`).

    .venv/bpy-4.5/bin/python tools/soak.py --steps 10000 [--seed 7] [--json soak.json]

Runs the random user actions of tests/fuzz_actions.py, checking every
invariant after every step, and prints the peak RSS (getrusage) and current
VmRSS at steps 1,000, 5,000 and 10,000 (and every --every steps). Exits 1 on
an invariant failure, and 2 when memory keeps growing: the current RSS over
the second half of the run rises faster than --max-growth-mb per 1,000 steps.
A crash ends the process with the signal's status.
"""

import argparse
import json
import pathlib
import sys
import tempfile
import time

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(ROOT / "tests"))

from cgr import end_process, import_addon  # noqa: E402

CHECKPOINTS = (1000, 5000, 10000)


def main(argv=None):
    parser = argparse.ArgumentParser(description="Long fuzz run with memory checkpoints")
    parser.add_argument("--steps", type=int, default=10000)
    parser.add_argument("--seed", type=int, default=20240607)
    parser.add_argument("--every", type=int, default=500, help="sample memory every N steps")
    parser.add_argument("--max-growth-mb", type=float, default=25.0,
                        help="largest tolerated RSS growth per 1,000 steps over the run's second half")
    parser.add_argument("--json", default=None, help="write the figures here")
    parser.add_argument("--workdir", default=None)
    args = parser.parse_args(argv)

    try:
        import bpy  # noqa: F401
    except ImportError:
        sys.exit("soak: the bpy module is missing: run `make setup` first")
    addon = import_addon()
    import fuzz_actions

    workdir = args.workdir or tempfile.mkdtemp(prefix="cgr-soak-")
    fuzzer = fuzz_actions.Fuzzer(args.seed, workdir, addon)
    samples = []
    start = time.perf_counter()

    def progress(f):
        step = f.step_index
        if step % args.every == 0 or step in CHECKPOINTS or step == args.steps:
            from curved_glass_reflections.scene.runtime import RUNTIME

            sample = {
                "step": step,
                "seconds": round(time.perf_counter() - start, 1),
                "peak_rss_mb": round(fuzz_actions.peak_rss_kb() / 1024, 1),
                "rss_mb": round(fuzz_actions.current_rss_kb() / 1024, 1),
                "objects": len(bpy.data.objects),
                "images": len(bpy.data.images),
                "runtime_entries": sum(len(getattr(RUNTIME, n, ())) for n in (
                    "stats", "last_uv", "previous", "prerendered", "meshes", "fits", "set_geometry", "rays",
                    "facet_indices", "reads")),
                "invariant_checks": sum(f.checks.values()),
            }
            samples.append(sample)
            marker = "  <- checkpoint" if step in CHECKPOINTS else ""
            print(f"step {step:>6}: {sample['seconds']:>7.1f} s, peak RSS {sample['peak_rss_mb']:>7.1f} MiB, "
                  f"RSS {sample['rss_mb']:>7.1f} MiB, {sample['objects']} objects, "
                  f"{sample['runtime_entries']} runtime cache entries, "
                  f"{sample['invariant_checks']} invariant checks{marker}", flush=True)

    import bpy

    code = 0
    failure = None
    try:
        fuzzer.run(args.steps, on_progress=progress)
    except Exception as error:
        import traceback

        code = 1
        failure = (f"seed {args.seed}, step {fuzzer.step_index}: "
                   + (str(error) if isinstance(error, fuzz_actions.FuzzFailure) else traceback.format_exc())
                   + "\nlast actions:\n  " + "\n  ".join(fuzzer.history)
                   + f"\nreplay: {sys.executable} tests/fuzz_actions.py --seed {args.seed} "
                     f"--steps {fuzzer.step_index} --verbose")
        print("SOAK FAILURE " + failure, flush=True)

    growth = None
    half = [s for s in samples if s["step"] >= args.steps // 2]
    if code == 0 and len(half) >= 3:
        # Least-squares slope of the current RSS over the second half, per 1,000 steps.
        n = len(half)
        mean_x = sum(s["step"] for s in half) / n
        mean_y = sum(s["rss_mb"] for s in half) / n
        cov = sum((s["step"] - mean_x) * (s["rss_mb"] - mean_y) for s in half)
        var = sum((s["step"] - mean_x) ** 2 for s in half)
        growth = 1000.0 * cov / var if var else 0.0
        if growth > args.max_growth_mb:
            code = 2
            failure = (f"memory keeps growing: {growth:.1f} MiB per 1,000 steps over steps "
                       f"{half[0]['step']}-{half[-1]['step']} (limit {args.max_growth_mb})")
            print("SOAK FAILURE " + failure, flush=True)

    wall = time.perf_counter() - start
    checkpoints = {s["step"]: s for s in samples if s["step"] in CHECKPOINTS}
    print(f"\nsoak: seed {args.seed}, {fuzzer.step_index} steps in {wall:.0f} s "
          f"({1000 * wall / max(fuzzer.step_index, 1):.1f} ms a step), "
          f"{sum(fuzzer.checks.values())} invariant checks, {'FAILED' if code else 'ok'}")
    for step in CHECKPOINTS:
        if step in checkpoints:
            s = checkpoints[step]
            print(f"  peak RSS at step {step:>6}: {s['peak_rss_mb']:.1f} MiB (current {s['rss_mb']:.1f} MiB)")
    if growth is not None:
        print(f"  RSS trend over the second half: {growth:+.1f} MiB per 1,000 steps (limit {args.max_growth_mb})")
    print("  actions: " + ", ".join(f"{k} {v}" for k, v in sorted(fuzzer.actions.items())))
    if fuzzer.notes:
        print("  notes: " + "; ".join(f"{k} x{v}" for k, v in sorted(fuzzer.notes.items())))
    if args.json:
        with open(args.json, "w") as out:
            json.dump({"seed": args.seed, "steps": fuzzer.step_index, "wall_s": round(wall, 1), "code": code,
                       "failure": failure, "samples": samples, "growth_mb_per_1k": growth,
                       "summary": fuzzer.summary()}, out, indent=1)
    # The bpy module can hang in its exit handlers.
    end_process(code)


if __name__ == "__main__":
    main()
