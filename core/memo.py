"""Results of pure functions of arrays and facets, remembered by their arguments' bytes."""

import numpy as np


class Memo:
    """The last results of a pure function of arrays, by the bytes of its arguments.

    While the eye and the glass stand still (most frames of an animation),
    the widening of every pane is the same as the frame before: it is kept.
    """

    def __init__(self, function, size):
        self.function, self.size, self.results = function, size, {}

    def __call__(self, *args):
        # Hashes of the bytes, not the bytes: a large glass's corners would be kept twice.
        key = tuple((a.shape, hash(a.tobytes())) if isinstance(a, np.ndarray)
                    else hash(_facet_key(a)) if hasattr(a, "half_size") else a for a in args)
        found = self.results.get(key)
        if found is None:
            if len(self.results) >= self.size:
                self.results.clear()
            found = self.results[key] = self.function(*args)
        return found


def _facet_key(facet):
    return b"".join(np.asarray(v, dtype=np.float64).tobytes()
                    for v in (facet.centre, facet.normal, facet.axis_u, facet.axis_v, facet.half_size, facet.faces))
