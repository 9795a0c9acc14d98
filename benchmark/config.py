"""The three benchmark modes and their sizes.

full   everything, as the tables in bench/README.md describe (tens of minutes): the
       quick sizes with more frames, samples and cube sizes, 200k polygons and EEVEE
quick  the same sections at smaller sizes, EEVEE left out (under 5 minutes on 2 cores)
smoke  every code path at tiny sizes, for the test suite (well under a minute)

The scaling features (benchmark/features.py) run in every mode: a wall of up to
1,000 panels and 5 timed frames in quick (about 20 s), 20 frames in full, a
wall of 10 panels and 2 frames in smoke (a few seconds).
"""

from dataclasses import dataclass, field, replace

INF = float("inf")

# The paper's Table 2: (radius cm, facets, ms per frame, fps).
PAPER_TABLE2 = (
    (INF, 1, 134.0, 7.47),
    (200.0, 20, 2287.0, 0.44),
    (100.0, 36, 3977.0, 0.25),
    (80.0, 40, 4594.0, 0.22),
)
# The paper's Table 3 (one facet, static environment), milliseconds.
PAPER_TABLE3 = {
    "ours": {"generation_ms": 64.0, "drawing_ms": 70.0},
    "envmap": {"generation_ms": 2212.0, "drawing_ms": 47.0},
}
# The paper's fitted costs: f frames, x facets.
PAPER_FIT = {"ours_ms_per_facet_frame": 113.0, "envmap_ms_per_facet_frame": 24.0, "envmap_ms_per_frame": 2236.0}

TARGETS = {
    "update_ms_r80_40": 100.0,
    "psnr_faceted_db": 35.0,
    "cycles_speedup": 50.0,
    "coplanar_wall_ratio": 2.0,  # a flat curtain wall of 1,000 panels costs at most 2x one panel (issue 6)
}


@dataclass
class Mode:
    name: str
    size: tuple  # render resolution of every accuracy image
    hd_size: tuple  # the resolution the Cycles time comparison is stated at
    texture: int  # pixels along a facet's long side
    frames: int  # timed frames per case
    warmup: int
    aa_samples: int  # Cycles samples of ours and of the references it is compared with
    reference_samples: int  # the high-sample reference of the Cycles sample sweep
    sweep: tuple  # Cycles sample counts tried against it
    table2: tuple  # (radius, facets) cases; facets 0 is automatic
    smooth_segments: int  # glass columns of the smooth curved glass
    scaling_facets: tuple
    scaling_polygons: tuple
    scaling_resolution: tuple
    cube_faces: tuple  # cube face sizes of the Pareto front
    draw_repeats: int
    eevee: bool
    eevee_samples: int = 1
    cube_subsamples: int = 2
    notes: list = field(default_factory=list)
    # The scaling features (benchmark/features.py): timed frames of each of their updates,
    # panels of the coplanar wall, facets of the street's curved wall, the bake and dirty tracking.
    feature_frames: int = 5
    # Follow Curve and Exact at these facet counts join the Pareto front of the accuracy section (its cube-map
    # comparison).
    curved_pareto_facets: tuple = (2, 4, 8, 16)
    # Exact also at these coarser resolutions (pixels along a facet's long side) and facet counts: the cube
    # map is swept over its face size, so ours is over its Resolution setting too.
    curved_pareto_textures: tuple = (32, 64, 128)
    curved_pareto_texture_facets: tuple = (1, 2, 4)
    wall_panels: tuple = (1, 10, 100, 1000)
    street_facets: int = 200
    bake_frames: int = 5
    bake_facets: int = 40
    dirty_facets: int = 40
    # The curvature correction (benchmark/curvature.py): glass of curvature_columns smooth
    # columns x curvature_rows rows, the rooms' radii (plus the convex panel), facet counts,
    # and the density sweep (rows) at one facet count.
    curvature_columns: int = 128
    curvature_rows: int = 16
    curvature_radii: tuple = (200.0, 100.0, 80.0)
    curvature_facets: tuple = (4, 8, 16, 32, 64)
    curvature_density_rows: tuple = (1, 4, 16, 64)
    curvature_density_facets: int = 16
    curvature_facade: bool = True  # the street façade case too
    curvature_orthographic: bool = True  # the convex panel in an orthographic camera too (an elevation)
    # Cycles samples of ours in the curvature section's scores (0: aa_samples). At 64 the render's own noise
    # caps a score near 40-50 dB (Cycles' mirror itself at 64 scores 40.1 dB on the street façade), and a
    # sharper reflection carries more of it: the convex panel at 64 facets scored Exact 46.8 / Follow Curve
    # 46.9 dB at 64 samples and 52.0 / 49.3 at 256.
    curvature_samples: int = 0
    # Interleaved Cycles renders of each of Flat Panes and Exact per scene (the render cost): with 3, one
    # run's medians read 1.25x where others read 0.96-1.12x (R = 200 cm, Flat Panes' own renders 1.03-1.54 s).
    render_pairs: int = 3

    @property
    def curvature_render_samples(self):
        return self.curvature_samples or self.aa_samples


def _table2_cases():
    return tuple((r, f) for r, f, _ms, _fps in PAPER_TABLE2) + ((80.0, 0),)


FULL = Mode(
    name="full", size=(320, 240), hd_size=(1920, 1080), texture=256, frames=20, warmup=2,
    aa_samples=64, reference_samples=1024, sweep=(1, 2, 4, 8, 16, 32, 64, 128, 256),
    table2=_table2_cases(), smooth_segments=256,
    scaling_facets=(1, 2, 4, 8, 16, 32, 64, 128), scaling_polygons=(2000, 10000, 50000, 200000),
    scaling_resolution=(128, 256, 512, 1024), cube_faces=(64, 128, 256, 512), draw_repeats=10,
    eevee=True, eevee_samples=4, feature_frames=20, bake_frames=12, curvature_samples=256, render_pairs=7,
)

QUICK = Mode(
    name="quick", size=(320, 240), hd_size=(1920, 1080), texture=256, frames=5, warmup=1,
    aa_samples=32, reference_samples=256, sweep=(1, 2, 4, 8, 16, 32, 64),
    table2=_table2_cases(), smooth_segments=256,
    scaling_facets=(1, 2, 4, 8, 16, 32, 64, 128), scaling_polygons=(2000, 10000, 50000, 200000),
    scaling_resolution=(128, 256, 512, 1024), cube_faces=(64, 128, 256), draw_repeats=5,
    eevee=False, curvature_radii=(80.0,), curvature_facets=(8, 16, 32), curvature_density_rows=(1, 4, 16),
)

SMOKE = Mode(
    name="smoke", size=(96, 72), hd_size=(192, 108), texture=32, frames=2, warmup=1,
    aa_samples=4, reference_samples=16, sweep=(1, 4),
    table2=((INF, 1), (80.0, 8), (80.0, 0)), smooth_segments=32,
    scaling_facets=(1, 8), scaling_polygons=(2000, 4000), scaling_resolution=(16, 32),
    cube_faces=(16,), draw_repeats=2, eevee=False,
    feature_frames=2, wall_panels=(1, 10), street_facets=16, bake_frames=2, bake_facets=8, dirty_facets=8,
    curvature_columns=16, curvature_rows=4, curvature_radii=(80.0,), curvature_facets=(4,),
    curvature_density_rows=(1, 4), curvature_density_facets=4, curvature_facade=False,
    curvature_orthographic=False, curved_pareto_facets=(2,), curved_pareto_textures=(16,),
    curved_pareto_texture_facets=(1,),
)


def mode_for(quick, smoke, environ=None):
    """The mode; CGR_BENCH_EEVEE=1 or 0 in the environment turns the EEVEE render on or off in any mode."""
    import os

    mode = SMOKE if smoke else QUICK if quick else FULL
    flag = (os.environ if environ is None else environ).get("CGR_BENCH_EEVEE", "").strip().lower()
    if flag in ("1", "true", "yes", "0", "false", "no"):
        mode = replace(mode, eevee=flag in ("1", "true", "yes"))
    return mode
