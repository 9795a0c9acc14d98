"""How many samples per texel an atlas is drawn with (core.atlas): what the set asks, halved to fit the GPU;
Exact's finer panes and image."""

import numpy as np

from curved_glass_reflections.core import atlas


def test_the_factor_asked_is_kept_where_it_fits():
    assert atlas.supersampling_factor(364, 520, 4) == 4
    assert atlas.supersampling_factor(364, 520, 2) == 2
    assert atlas.supersampling_factor(364, 520, 1) == 1


def test_the_factor_is_halved_until_the_drawn_atlas_fits_the_gpu_and_the_texel_budget():
    # 4 x 5000 px is past a 16,384 px texture; 2 x 5000 is not.
    assert atlas.supersampling_factor(5000, 100, 4, max_size=16384) == 2
    assert atlas.supersampling_factor(9000, 100, 2, max_size=16384) == 1
    # 4,096 x 1,024 texels at 4 x 4 are 4 times the budget, at 2 x 2 exactly the budget.
    assert atlas.supersampling_factor(4096, 1024, 4, max_size=16384, max_texels=2**24) == 2
    assert atlas.supersampling_factor(4096, 1025, 2, max_size=16384, max_texels=2**24) == 1


def test_exact_spends_its_anti_aliasing_on_finer_panes_first():
    from curved_glass_reflections.core.set_settings import SetSettings

    for correction, draw_mode, samples, scale in (("PIXEL", "FAST", 4, 2), ("PIXEL", "FAST", 2, 2),
                                                  ("PIXEL", "FAST", 1, 1), ("PIXEL", "VIEWPORT", 4, 1),
                                                  ("VERTEX", "FAST", 4, 1), ("NONE", "FAST", 4, 1)):
        settings = SetSettings(correction=correction, draw_mode=draw_mode, supersampling=samples)
        assert settings.pane_scale == scale
        assert settings.pane_supersampling * settings.pane_scale == samples
