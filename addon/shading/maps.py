"""Maps that teach: luminance, the Mach-band map and heat-map colours (pure numpy).

docs/theory.md, "Where each model is evaluated": Gouraud's intensity is continuous across
edges but its slope is not; the eye's lateral inhibition exaggerates those slope jumps
into Mach bands. :func:`mach_bands` shows where they are.
"""

from __future__ import annotations

import numpy as np

# "magma"-like control points for the heat maps: dark, purple, orange, light yellow.
# How the colour bars are scaled, in words (the sheet and the reports say it).
SCALE_TEXT = "99.5th percentile"
HEAT = np.array([[0.0, 0.0, 0.02], [0.23, 0.06, 0.44], [0.72, 0.21, 0.47], [0.99, 0.56, 0.36], [0.99, 0.99, 0.75]])


def luminance(rgb: np.ndarray) -> np.ndarray:
    """Rec. 709 luminance of linear RGB."""
    return np.einsum("...i,i->...", rgb, np.array([0.2126, 0.7152, 0.0722], np.float32))


def mach_bands(tile: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """|∇²I|: the discrete Laplacian of luminance, where the intensity's gradient jumps.

    Inside a Gouraud triangle intensity is linear, so its Laplacian is zero; across an
    edge the gradient changes abruptly and the Laplacian spikes — the lines the eye
    exaggerates into Mach bands. Only pixels whose four neighbours are covered count.
    """
    intensity, alpha = luminance(tile[..., :3]), tile[..., 3]
    laplacian = np.zeros_like(intensity)
    inner = np.zeros_like(alpha)
    laplacian[1:-1, 1:-1] = (
        intensity[:-2, 1:-1] + intensity[2:, 1:-1] + intensity[1:-1, :-2] + intensity[1:-1, 2:] - 4 * intensity[1:-1, 1:-1]
    )
    inner[1:-1, 1:-1] = alpha[:-2, 1:-1] * alpha[2:, 1:-1] * alpha[1:-1, :-2] * alpha[1:-1, 2:] * alpha[1:-1, 1:-1]
    return np.abs(laplacian) * inner, alpha


def heat(values: np.ndarray) -> np.ndarray:
    """Values in 0–1 → RGB along the heat-map control points."""
    position = np.clip(values, 0.0, 1.0) * (len(HEAT) - 1)
    stops = np.arange(len(HEAT))
    return np.stack([np.interp(position, stops, HEAT[:, k]) for k in range(3)], axis=-1).astype(np.float32)


def heat_scale(values: np.ndarray, alpha: np.ndarray) -> float:
    """The colour bar's top: the 99.5th percentile of the covered values, so a few
    outliers (silhouettes, a highlight on one big triangle) do not darken the whole map;
    values above it show at the top colour."""
    covered = values[alpha > 0]
    return float(np.percentile(covered, 99.5)) if len(covered) else 0.0


def object_scales(values: np.ndarray, alpha: np.ndarray, owner: np.ndarray, count: int) -> list[float]:
    """:func:`heat_scale` of each object's own pixels (``owner`` (H, W): the object index
    of each pixel, −1 for none), so one object's large values do not darken another's map."""
    return [heat_scale(values[owner == k], alpha[owner == k]) for k in range(count)]


def heat_tile(values: np.ndarray, alpha: np.ndarray, top: float) -> np.ndarray:
    rgb = heat(values / top if top > 0 else values)
    return np.concatenate([rgb, alpha[..., None].astype(np.float32)], axis=-1)
