"""How many samples per texel an atlas is drawn with: what the set asks, halved to fit the GPU (core.atlas)."""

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
