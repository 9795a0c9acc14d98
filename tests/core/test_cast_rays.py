"""Exact's cast rays (core.cast_rays): their directions, and what shading needs at their hits (numpy only)."""

import numpy as np

from curved_glass_reflections.core import cast_rays, correction, exact, projection
from curved_glass_reflections.core.cast_rays import TriangleSurface

RNG = np.random.default_rng(17)


def _placement(scale):
    """A 4x4 object-to-world matrix: rotated about an oblique axis, scaled unevenly, moved."""
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    angle = 0.7
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    rotation = np.identity(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)
    matrix = np.identity(4)
    matrix[:3, :3] = rotation @ np.diag(scale)
    matrix[:3, 3] = (1.0, -2.0, 0.5)
    return matrix


def test_hit_attributes_interpolate_the_hit_triangles_corners():
    """Texture coordinates are the corners' blended by the hit's weights; normals stay normal to the placed surface."""
    triangles = RNG.normal(size=(5, 3, 3))
    face_normals = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    surface = TriangleSurface(np.arange(5) % 2, np.repeat(face_normals[:, None], 3, axis=1), RNG.random((5, 3, 2)))
    matrix = _placement((1.0, 3.0, 0.5))  # uneven scale: normals need the inverse transpose
    which = np.array([4, 0, 2, 2])
    weights = RNG.dirichlet(np.ones(3), size=len(which))
    local = np.einsum("ij,ijk->ik", weights, triangles[which])
    world = local @ matrix[:3, :3].T + matrix[:3, 3]
    normals, uv, slots = cast_rays.hit_attributes(surface, triangles, matrix, which, world)
    assert np.allclose(uv, np.einsum("ij,ijk->ik", weights, surface.uv[which]))
    assert slots.tolist() == [0, 0, 0, 0]
    edges = (triangles[which, 1] - triangles[which, 0]) @ matrix[:3, :3].T
    others = (triangles[which, 2] - triangles[which, 0]) @ matrix[:3, :3].T
    unit = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    assert np.abs(np.einsum("ij,ij->i", unit, edges)).max() < 1e-9
    assert np.abs(np.einsum("ij,ij->i", unit, others)).max() < 1e-9
    # Naively rotated and scaled, the normals would lean off the surface.
    naive = np.einsum("ij,ijk->ik", weights, surface.normals[which]) @ matrix[:3, :3].T
    naive /= np.linalg.norm(naive, axis=1, keepdims=True)
    assert np.abs(np.einsum("ij,ij->i", naive, edges)).max() > 1e-3


def test_cast_rays_are_the_eyes_rays_mirrored_about_normals_of_any_length():
    """Exact casts along correction.reflect_rays, fed the surface image's normals, which need not be unit."""
    points = RNG.normal(size=(6, 3))
    normals = RNG.normal(size=(6, 3)) * 3.0  # not unit: the rays must not care
    eye = np.array([0.5, -4.0, 1.0])
    directions, valid = correction.reflect_rays(eye, points, normals)
    unit = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    incoming = (points - eye) / np.linalg.norm(points - eye, axis=1, keepdims=True)
    assert valid.all()
    assert np.allclose(np.linalg.norm(directions, axis=1), 1.0)
    assert np.allclose(directions, incoming - 2.0 * np.einsum("ij,ij->i", incoming, unit)[:, None] * unit)
    assert np.allclose(directions, exact.reflect(-incoming, unit))


def test_affine_inverse_is_the_inverse():
    matrix = _placement((1.0, 3.0, 0.5))
    matrix[:3, 1] += 0.4 * matrix[:3, 0]  # sheared too
    assert np.allclose(projection.affine_inverse(matrix) @ matrix, np.identity(4))
    flattened = _placement((1.0, 0.0, 2.0))
    assert projection.affine_inverse(flattened) is None
    assert cast_rays.hit_attributes(TriangleSurface(np.zeros(1, int), np.ones((1, 3, 3)), np.zeros((1, 3, 2))),
                                    np.eye(3)[None], flattened, np.array([0]), np.zeros((1, 3))) is None


def test_the_texel_list_looked_at_only_where_rewritten_is_the_list_of_a_whole_scan():
    """While the rays stand, the unseen texels change only where the search rewrote them: the list worked out
    from those texels alone (ascending, each with its index in the last list or -1) is the whole image's."""
    rng = np.random.default_rng(5)
    height, width = 60, 80
    before_mask = rng.random((height, width)) < 0.2
    texels = np.flatnonzero(before_mask)
    count = len(texels)
    before = cast_rays.TexelCasts(texels, np.zeros((count, 3)), np.zeros((count, 3)), None, np.zeros((count, 3)),
                                  "rays", "looks", {})
    for rewritten_share in (0.0, 0.01, 0.1, 1.0):
        rewritten = np.flatnonzero(rng.random(height * width) < rewritten_share)
        mask = before_mask.copy().ravel()
        mask[rewritten] = rng.random(len(rewritten)) < 0.5
        mask = mask.reshape(height, width)
        flat, at = cast_rays.texel_list(mask, before, "rays", rewritten)
        assert np.array_equal(flat, np.flatnonzero(mask))
        expected = np.searchsorted(texels, flat)
        expected = np.where((expected < count) & (texels[np.minimum(expected, count - 1)] == flat), expected, -1)
        assert np.array_equal(at, expected)
        scanned_flat, scanned_at = cast_rays.texel_list(mask, before, "rays")
        assert np.array_equal(scanned_flat, flat) and np.array_equal(scanned_at, at)
    flat, at = cast_rays.texel_list(before_mask, before, "other rays", np.zeros(0, dtype=np.int64))
    assert np.array_equal(flat, texels) and (at == -1).all(), "new rays: nothing carried over"
