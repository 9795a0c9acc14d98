"""The virtual viewpoint: the real eye mirrored across a facet's plane."""

import numpy as np


def mirror_point(point, plane_point, plane_normal):
    """E' = E - 2((E - c)·n) n, for one point or an (N, 3) array of points."""
    point = np.asarray(point, dtype=np.float64)
    n = np.asarray(plane_normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    distance = (point - np.asarray(plane_point, dtype=np.float64)) @ n
    return point - 2.0 * np.multiply.outer(distance, n)


def mirror_matrix(plane_point, plane_normal):
    """4x4 Householder reflection across the plane (c, n); det = -1."""
    n = np.asarray(plane_normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    c = np.asarray(plane_point, dtype=np.float64)
    m = np.eye(4)
    m[:3, :3] -= 2.0 * np.outer(n, n)
    m[:3, 3] = 2.0 * (c @ n) * n
    return m


def reflect_direction(direction, plane_normal):
    """Reflect a direction vector about a plane with normal n."""
    d = np.asarray(direction, dtype=np.float64)
    n = np.asarray(plane_normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    return d - 2.0 * np.multiply.outer(d @ n, n)
