"""numpy arrays and mathutils matrices, one way each."""

import mathutils
import numpy as np


def to_matrix(array):
    """A 4x4 (or 3x3) array as a mathutils Matrix."""
    return mathutils.Matrix(np.asarray(array, dtype=np.float64).tolist())


def to_array(matrix):
    """A mathutils 4x4 Matrix as a float64 array, row by row (np.array(matrix) is five times slower)."""
    return np.array((matrix[0][:], matrix[1][:], matrix[2][:], matrix[3][:]), dtype=np.float64)
