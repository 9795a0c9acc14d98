"""The benchmark: `curved_glass bench [--quick]`, `make bench`, `make bench-quick`.

run_bench(quick, out) reproduces the paper's Tables 2 and 3, measures accuracy
against Cycles' perfect mirror, the cube-map baseline and EEVEE, and the
scaling curves, and writes results.json, results.md, plots and an image strip
into `out`. The pieces live in the benchmark package; bench/README.md
documents the JSON schema and how to read the results.

Modes: full (default), quick (under 5 minutes on two cores, no EEVEE) and
smoke (every code path at tiny sizes, for the test suite): run_bench(smoke=True)
or CGR_BENCH_SMOKE=1 in the environment.
"""

import os


def run_bench(quick=False, out="bench", smoke=None):
    """Run the benchmark; returns 0 when every section ran and the results are sane, else 1."""
    if smoke is None:
        smoke = os.environ.get("CGR_BENCH_SMOKE", "").strip().lower() not in ("", "0", "false", "no")
    from .benchmark import runner

    return runner.run(quick=bool(quick), out=out, smoke=bool(smoke))
