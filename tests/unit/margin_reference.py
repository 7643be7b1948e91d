"""The bake margin written out with loops, to test ``shading.margin`` against (pure numpy:
the unit tests and the integration tests both use it)."""

import numpy as np


def hand_margin(rgba: np.ndarray, rings: int) -> np.ndarray:
    """Blender's "Extend" margin written out with loops: ring by ring, every empty texel next
    to a filled one (8-neighbours, inside the image) takes the mean colour of the neighbours
    filled before this ring, and alpha 1."""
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
                if around:
                    ring.append((j, i, np.mean([out[a][:3] for a in around], axis=0)))
        for j, i, colour in ring:
            out[j, i, :3], out[j, i, 3] = colour, 1.0
    return out
