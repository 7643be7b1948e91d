"""The bake margin written out with loops, to test ``shading.margin`` against (pure numpy:
the unit tests and the integration tests both use it)."""

import numpy as np


def hand_margin(rgba: np.ndarray, rings: int) -> np.ndarray:
    """Blender's "Extend" margin (``IMB_filter_extend``) written out with loops: ring by
    ring, every empty texel with a filled 4-neighbour (inside the image) takes the weighted
    mean colour of its 8-neighbours filled before this ring, those beside it weighing 2 and
    the diagonal ones 1, and alpha 1."""
    out = rgba.astype(np.float64).copy()
    height, width = out.shape[:2]
    for _ in range(rings):
        filled = out[..., 3] > 0
        ring = []
        for j in range(height):
            for i in range(width):
                if filled[j, i]:
                    continue
                around = [(j + dj, i + di) for dj in (-1, 0, 1) for di in (-1, 0, 1) if (dj or di)
                          and 0 <= j + dj < height and 0 <= i + di < width and filled[j + dj, i + di]]
                weights = [2.0 if a[0] == j or a[1] == i else 1.0 for a in around]
                if any(w == 2.0 for w in weights):  # a filled texel beside it, not only diagonal
                    ring.append((j, i, np.average([out[a][:3] for a in around], axis=0, weights=weights)))
        for j, i, colour in ring:
            out[j, i, :3], out[j, i, 3] = colour, 1.0
    return out
