"""A heat map as a numpy RGB image (for ``gui.add_image``): no matplotlib, one block of pixels per cell.

Row 0 of the value grid is drawn at the bottom (y grows upwards as on a plot), NaN cells are grey,
and the selected cell gets a red frame.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

# viridis at 0, 0.25, 0.5, 0.75, 1
ANCHORS = np.array([(68, 1, 84), (59, 82, 139), (33, 145, 140), (94, 201, 98), (253, 231, 37)], dtype=float)
NAN_RGB = (205, 205, 205)
MARK_RGB = (220, 20, 40)


def colors(Z: NDArray[np.float64]) -> tuple[NDArray[np.uint8], float, float]:
    """(rgb (b, a, 3), lo, hi): each finite cell coloured by its value within [lo, hi]."""
    Z = np.asarray(Z, dtype=float)
    finite = np.isfinite(Z)
    lo = float(np.min(Z[finite])) if finite.any() else 0.0
    hi = float(np.max(Z[finite])) if finite.any() else 1.0
    u = np.where(finite, (Z - lo) / (hi - lo) if hi > lo else 0.5, 0.0)
    pos = u * (len(ANCHORS) - 1)
    k = np.clip(np.floor(pos).astype(int), 0, len(ANCHORS) - 2)
    f = (pos - k)[..., None]
    rgb = ANCHORS[k] * (1 - f) + ANCHORS[k + 1] * f
    rgb[~finite] = NAN_RGB
    return np.round(rgb).astype(np.uint8), lo, hi


def render(Z: NDArray[np.float64], selected: tuple[int, int] | None = None, *, size: int = 240) -> NDArray[np.uint8]:
    """The image (H, W, 3) of Z (b rows of y, a columns of x); ``selected`` = (column, row)."""
    rgb, _, _ = colors(Z)
    b, a = rgb.shape[:2]
    cell = max(4, size // max(a, b))
    img = np.repeat(np.repeat(rgb[::-1], cell, axis=0), cell, axis=1)
    if selected is not None:
        i, j = selected
        r0, c0 = (b - 1 - j) * cell, i * cell
        w = max(1, cell // 8)
        img[r0:r0 + cell, c0:c0 + w] = MARK_RGB
        img[r0:r0 + cell, c0 + cell - w:c0 + cell] = MARK_RGB
        img[r0:r0 + w, c0:c0 + cell] = MARK_RGB
        img[r0 + cell - w:r0 + cell, c0:c0 + cell] = MARK_RGB
    return np.ascontiguousarray(img)
