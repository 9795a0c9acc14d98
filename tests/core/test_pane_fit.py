"""Exact's pane frusta fitted to their rays' hits (core.pane_fit), numpy only."""

import numpy as np
import pytest

from curved_glass_reflections.core import pane_fit
from curved_glass_reflections.core.facets import Facet


def _pane():
    """A 0.2 x 2 m pane in the plane y = 0 facing -Y; its mirrored eye 3 m behind it."""
    facet = Facet(np.zeros(3), np.array([0.0, -1.0, 0.0]), np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]),
                  np.array([0.1, 1.0]), np.arange(1))
    return facet, np.array([0.0, 3.0, 0.0])


def _seen_at(virtual_eye, uv, depth=2.0):
    """Points beyond the pane (away from the virtual eye) that it sees at plane coordinates uv."""
    crossing = np.column_stack((uv[:, 0], np.zeros(len(uv)), uv[:, 1]))
    return virtual_eye + (crossing - virtual_eye) * (1.0 + depth / 3.0)


def test_the_frustum_grows_to_the_hits_and_keeps_an_axis_they_stay_inside():
    facet, virtual_eye = _pane()
    inner, full = np.array([0.1, 1.0]), np.array([0.12, 1.05])
    # Hits from 0.05 to 0.35 across, and inside the pane's height (gutter included).
    hits = _seen_at(virtual_eye, np.array([[0.05, -1.02], [0.35, 0.9], [0.2, 0.0]]))
    fitted, grew = pane_fit.fitted_facet(facet, virtual_eye, hits, 4.0, inner, full)
    assert grew
    # About the pane's centre (moved off it, the frustum scored 2-4 dB higher or lower from case to case).
    assert fitted.half_size[0] == pytest.approx(0.35) and np.array_equal(fitted.centre, facet.centre)
    # The height is exactly the pane camera's: its rows are the glass image's.
    assert fitted.half_size[1] == inner[1]
    # Capped by the margin: at most (1 + margin) half sizes from the centre.
    far = _seen_at(virtual_eye, np.array([[0.05, 0.0], [2.0, 0.0]]))
    capped, _ = pane_fit.fitted_facet(facet, virtual_eye, far, 1.0, inner, full)
    assert capped.half_size[0] == pytest.approx(0.2)
    # Hits inside the pane's own image on both axes: its own camera serves.
    inside = _seen_at(virtual_eye, np.array([[-0.11, -1.0], [0.11, 1.0]]))
    assert pane_fit.fitted_facet(facet, virtual_eye, inside, 4.0, inner, full) == (facet, False)


def test_hits_that_bunch_inside_the_pane_keep_its_own_camera():
    facet, virtual_eye = _pane()
    bunched = _seen_at(virtual_eye, np.array([[0.01, 0.0], [0.02, 0.1]]))
    assert pane_fit.fitted_facet(facet, virtual_eye, bunched, 4.0, np.array([0.1, 1.0]),
                                 np.array([0.12, 1.05])) == (facet, False)


def test_points_that_bound_the_rays_from_beyond_hold_the_pane_too():
    facet, virtual_eye = _pane()
    inner, full = np.array([0.1, 1.0]), np.array([0.12, 1.05])
    beyond = _seen_at(virtual_eye, np.array([[0.3, 0.0], [0.4, 0.5]]), depth=50.0)
    fitted, grew = pane_fit.fitted_facet(facet, virtual_eye, beyond, 4.0, inner, full, include_pane=True)
    assert grew and fitted.half_size[0] == pytest.approx(0.4) and fitted.half_size[1] == inner[1]


def _strip(rows, columns=1):
    """A strip 0.2 m wide and 2 m tall of rows x columns quads (two triangles each), corners per triangle."""
    z = np.linspace(-1.0, 1.0, rows + 1)
    x = np.linspace(-0.1, 0.1, columns + 1)
    positions, normals, triangles = [], [], []
    for r, c in ((r, c) for r in range(rows) for c in range(columns)):
        quad = [(x[c], z[r]), (x[c + 1], z[r]), (x[c + 1], z[r + 1]), (x[c], z[r + 1])]
        for tri in ((0, 1, 2), (0, 2, 3)):
            triangles.append([len(positions) + k for k in range(3)])
            for k in tri:
                px, pz = quad[k]
                positions.append((px, 0.0, pz))
                normals.append((px, -1.0, 0.0))  # a curve across: the normal turns with x
    return np.array(positions), np.array(normals), np.array(triangles)


def test_glass_meshed_as_one_row_is_sampled_inside_each_pane():
    facet, _ = _pane()
    positions, normals, triangles = _strip(1)
    groups = np.zeros(len(positions), dtype=np.int64)
    points, point_normals, point_groups = pane_fit.sample_points(positions, normals, triangles, groups, [facet])
    heights = np.unique(np.round(points[:, 2], 6))
    assert len(heights) >= pane_fit.SAMPLES_PER_PANE + 1, "points up the pane's height, not only its ends"
    assert np.diff(heights).max() <= 2.0 / pane_fit.SAMPLES_PER_PANE + 1e-9
    # Normals as smooth shading interpolates them along each edge.
    np.testing.assert_allclose(point_normals[:, 0], points[:, 0])
    assert (point_groups == 0).all()
    # Meshed finely already: the corners alone, each vertex once (its four triangles' corners are one cell's).
    fine = _strip(8, 8)
    points, _n, _g = pane_fit.sample_points(*fine, np.zeros(len(fine[0]), dtype=np.int64), [facet])
    assert len(np.unique(np.round(points, 9), axis=0)) == len(points) == 9 * 9


def test_densely_meshed_glass_keeps_a_few_samples_per_cell_with_the_rim():
    """Glass meshed finer than the grid casts no more than two rays a cell, and its pane's rim stays."""
    facet, _ = _pane()
    cells = pane_fit.CELLS_PER_PANE
    dense = _strip(4 * cells, 4 * cells)
    points, normals, groups = pane_fit.sample_points(*dense, np.zeros(len(dense[0]), dtype=np.int64), [facet])
    assert len(points) <= 2 * cells * cells < len(np.unique(dense[0], axis=0)) // 5
    # Every cell, none more than twice.
    u = np.floor((points[:, 0] / 0.1 + 1.0) * 0.5 * cells).clip(0, cells - 1)
    v = np.floor((points[:, 2] / 1.0 + 1.0) * 0.5 * cells).clip(0, cells - 1)
    _cells, counts = np.unique(u * cells + v, return_counts=True)
    assert len(_cells) == cells * cells and counts.max() <= 2
    # The four corners of the pane are kept: its rays reach farthest from its rim.
    for corner in ((-0.1, -1.0), (0.1, -1.0), (0.1, 1.0), (-0.1, 1.0)):
        assert np.isclose(points[:, [0, 2]], corner).all(axis=1).any(), corner
    np.testing.assert_allclose(normals[:, 0], points[:, 0])  # each point keeps its own normal
    # Corners of no group are left out.
    ungrouped = np.full(len(dense[0]), -1, dtype=np.int64)
    assert len(pane_fit.sample_points(*dense, ungrouped, [facet])[0]) == 0


def test_a_bevel_inside_a_cell_keeps_its_leaning_normal():
    """A narrow bevel (normals leaning hard) away from the cells' rims is sampled: its rays reach farthest."""
    facet, _ = _pane()
    cells = pane_fit.CELLS_PER_PANE
    positions, normals, triangles = _strip(4 * cells, 4 * cells)
    normals = np.tile([0.0, -1.0, 0.0], (len(positions), 1))  # flat glass...
    # ...with one leaning line of vertices in the middle of a column of cells (4 mesh columns a cell).
    bevel = np.isclose(positions[:, 0], -0.1 + (4 * (cells // 2 - 1) + 2) * 0.2 / (4 * cells))
    assert bevel.any()
    normals[bevel] = (0.0, -1.0, 0.8)
    points, kept_normals, _g = pane_fit.sample_points(positions, normals, triangles,
                                                      np.zeros(len(positions), dtype=np.int64), [facet])
    leaning = np.isclose(kept_normals[:, 2], 0.8)
    # Each cell the line crosses keeps a point of it.
    v = np.floor((points[leaning, 2] + 1.0) * 0.5 * cells).clip(0, cells - 1)
    assert len(np.unique(v)) == cells
