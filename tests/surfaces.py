"""Analytic test surfaces built with numpy only."""

import numpy as np


def rotation_to(axis):
    """A rotation matrix taking +Z to the given axis."""
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    z = np.array((0.0, 0.0, 1.0))
    v = np.cross(z, axis)
    s, c = np.linalg.norm(v), z @ axis
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag((1.0, -1.0, -1.0))
    vx = np.array(((0, -v[2], v[1]), (v[2], 0, -v[0]), (-v[1], v[0], 0)))
    return np.eye(3) + vx + vx @ vx * ((1 - c) / s**2)


def cylinder_panel(radius, chord=1.2, height=1.0, segments=96, axis=(0, 0, 1), centre=(0, 0, 0), concave=True):
    """A cylindrical glass panel of quads, as (positions, quads).

    The arc spans `chord` between its ends; normals face the side the eye is
    on: the inside of the cylinder when concave, the outside otherwise.
    """
    half_angle = np.arcsin(min(chord / (2 * radius), 1.0))
    angles = np.linspace(-half_angle, half_angle, segments + 1)
    # Local frame: cylinder axis along Z, glass bulging towards +Y.
    xs = radius * np.sin(angles)
    ys = radius * np.cos(angles) - radius * np.cos(half_angle)
    bottom = np.stack((xs, ys, np.full_like(xs, -height / 2)), axis=1)
    top = bottom + (0, 0, height)
    positions = np.concatenate((bottom, top))
    quads = [(i, i + 1, segments + 2 + i, segments + 1 + i) for i in range(segments)]
    quads = np.array(quads)
    if not concave:
        quads = quads[:, ::-1]
    # Faces as built have normals towards -Y... orient: concave faces look at the axis.
    rot = rotation_to(axis)
    positions = positions @ rot.T + np.asarray(centre, dtype=np.float64)
    return positions, quads


def triangulate(quads):
    quads = np.asarray(quads)
    tris = np.concatenate((quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]))
    face = np.concatenate((np.arange(len(quads)), np.arange(len(quads))))
    return tris, face


def flat_panel(width=1.2, height=1.0, nx=4, ny=3, centre=(0, 0, 0), normal=(0, -1, 0)):
    xs = np.linspace(-width / 2, width / 2, nx + 1)
    zs = np.linspace(-height / 2, height / 2, ny + 1)
    grid = np.array([(x, 0.0, z) for z in zs for x in xs])
    quads = []
    for j in range(ny):
        for i in range(nx):
            a = j * (nx + 1) + i
            quads.append((a, a + 1, a + nx + 2, a + nx + 1))
    rot = rotation_to(normal) @ rotation_to((0, -1, 0)).T
    return grid @ rot.T + np.asarray(centre, dtype=np.float64), np.array(quads)
