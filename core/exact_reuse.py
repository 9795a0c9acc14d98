"""Which texels of the glass's image the Exact search must run again after a pane image changed.

While the glass, the eye and a pane's row (its camera, tile and tau) stand
still, a texel's search reads only the pane image's texels along the image
of its reflected ray: in front of the pane's camera all along, that image
runs monotonically from the ray's start to its vanishing point, and each
lookup is clamped into the tile, so every lookup lies in the box of those
two points, grown by the lookups' reach. The boxes are worked out once per
texel (ray_boxes); after a change, only the texels whose boxes meet the
changed texels are searched again (stale). The GPU pass makes the same test
per texel (render/exact_shader.py, REUSE_MARGIN); these boxes are a little
larger, so the texels drawn include every texel that pass would search.
"""

import numpy as np

from .correction import reflect_rays

# Texels: the pass's reach (3: the Catmull-Rom colour's 2.5 and the depth's texel) and one more for
# float64 here against float32 there.
MARGIN = 4.0
# The pass searches every ray whose direction's view depth is at most 1e-6; here a little more.
PARALLEL = 2e-6
EVERY_TEXEL = (-np.inf, -np.inf, np.inf, np.inf)


def ray_boxes(row, points, normals, eye):
    """(N, 4) boxes (x0, y0, x1, y1), in atlas texels, of the pane image's texels each ray may read.

    row: the pane's (ROW_TEXELS, 4) (core.exact's layout); points, normals:
    (N, 3) where each texel's ray leaves the glass and the normal it is
    reflected about; eye: the eye's location. A ray that reaches the plane
    of the pane's camera, or has no normal, may read any texel: its box is
    EVERY_TEXEL.
    """
    row = np.asarray(row, dtype=np.float64)
    m, offset = row[0:3, :3], row[5, :3]
    rect, size = row[4], row[6, :2]
    points = np.asarray(points, dtype=np.float64)
    directions, reflected = reflect_rays(eye, points, normals)
    # Homogeneous image coordinates as three long rows: numpy's operations over an axis of 3 cost more.
    h_start = m @ points.T + offset[:, None]
    h_dir = m @ directions.T
    # A ray with no normal to reflect about (the pass's would be NaN) may read anything too.
    valid = reflected & (h_start[2] > 0.0) & (h_dir[2] > PARALLEL)
    ends = []
    with np.errstate(divide="ignore", invalid="ignore"):
        for h in (h_start, h_dir):
            ends.append([np.minimum(np.maximum(h[axis] / h[2], rect[axis]), rect[axis + 2]) * size[axis]
                         for axis in (0, 1)])
    boxes = np.empty((len(points), 4))
    for axis in (0, 1):
        boxes[:, axis] = np.minimum(ends[0][axis], ends[1][axis]) - MARGIN
        boxes[:, axis + 2] = np.maximum(ends[0][axis], ends[1][axis]) + MARGIN
    finite = np.isfinite(boxes[:, 0] + boxes[:, 1] + boxes[:, 2] + boxes[:, 3])
    boxes[~(valid & finite)] = EVERY_TEXEL
    return boxes


def stale(boxes, rect):
    """Which boxes meet the rectangle of changed texels (x0, y0, x1, y1, ends exclusive)."""
    return ~((boxes[:, 2] < rect[0]) | (boxes[:, 0] > rect[2]) | (boxes[:, 3] < rect[1]) | (boxes[:, 1] > rect[3]))
