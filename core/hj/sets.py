"""Implicit target functions l(x), negative inside the set (hj_reachability convention).

Distances are measured in *normalised* coordinates, each axis divided by its domain span, so that
axes with different units (m/s against rad) weigh alike. Only the zero level set matters for the
reachable sets; the scale of l sets how fast |grad v| is and therefore nothing but round-off.
"""

from __future__ import annotations

import numba as nb
import numpy as np
from scipy import ndimage

from core.hj.grid import Grid


def _normalised(grid: Grid, states=None):
    states = grid.states() if states is None else states
    return [(x - lo) / span for x, lo, span in zip(states, grid.lo, grid.span)]


def ball(grid: Grid, center, radius: float) -> np.ndarray:
    """Signed distance to a ball in *physical* coordinates (for known-answer tests)."""
    states = grid.states()
    return np.sqrt(sum((x - c) ** 2 for x, c in zip(states, center))) - radius


def rectangle(grid: Grid, lo, hi) -> np.ndarray:
    """Exact signed distance to the box [lo, hi] in normalised coordinates."""
    z = _normalised(grid)
    span = grid.span
    lo_n = [(a - g) / s for a, g, s in zip(lo, grid.lo, span)]
    hi_n = [(b - g) / s for b, g, s in zip(hi, grid.lo, span)]
    # per-axis signed distance to the slab, then the box formula
    q = np.stack([np.maximum(l - x, x - h) for x, l, h in zip(z, lo_n, hi_n)])
    outside = np.sqrt(np.sum(np.maximum(q, 0.0) ** 2, axis=0))
    inside = np.minimum(q.max(axis=0), 0.0)
    return outside + inside


def from_mask(grid: Grid, mask: np.ndarray) -> np.ndarray:
    """Signed Euclidean distance of a boolean node mask, zero halfway between in/out nodes."""
    mask = np.asarray(mask, dtype=bool)
    if mask.shape != grid.shape:
        raise ValueError(f"mask: shape {mask.shape} does not match the grid {grid.shape}")
    if not mask.any():
        raise ValueError("mask: the target set is empty")
    sampling = grid.spacing / grid.span
    outside = ndimage.distance_transform_edt(~mask, sampling=sampling)
    inside = ndimage.distance_transform_edt(mask, sampling=sampling)
    return np.where(mask, -inside, outside) + np.where(mask, 0.5, -0.5) * sampling.min()


def iou(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over union of two boolean masks (1 when both are empty)."""
    union = int(np.count_nonzero(a | b))
    return float(np.count_nonzero(a & b) / union) if union else 1.0


def largest_rectangle(mask: np.ndarray) -> tuple[slice, ...]:
    """Index slices of the largest-area axis-aligned rectangle of True cells in a 2-D mask.

    Histogram-stack algorithm, O(rows * cols): for every row the heights of True runs above it form
    a histogram whose largest rectangle is found with a monotone stack. Ties keep the first found.
    """
    mask = np.asarray(mask, dtype=bool)
    if mask.ndim != 2 or not mask.any():
        raise ValueError("largest_rectangle: needs a 2-D mask with at least one True cell")
    # Small masks (the server's coarse first envelope) in Python: a few ms, where numba's first
    # compile on a fresh machine takes seconds; the same code either way.
    find = _largest_rectangle.py_func if mask.size <= PYTHON_RECTANGLE_CELLS else _largest_rectangle
    r0, r1, c0, c1 = find(mask)
    return slice(r0, r1), slice(c0, c1)


PYTHON_RECTANGLE_CELLS = 48 * 48


@nb.njit(cache=True)
def _largest_rectangle(mask):
    # compiled: in Python the stack loop would cost a large part of an exact envelope's time
    rows, cols = mask.shape
    heights = np.zeros(cols + 1, dtype=np.int64)  # heights[cols] = 0 closes every row
    stack = np.empty(cols + 1, dtype=np.int64)
    best, out = 0, (0, 0, 0, 0)
    for r in range(rows):
        for c in range(cols):
            heights[c] = heights[c] + 1 if mask[r, c] else 0
        depth = 0
        for c in range(cols + 1):
            h = heights[c]
            while depth > 0 and heights[stack[depth - 1]] >= h:
                depth -= 1
                top = stack[depth]
                left = stack[depth - 1] + 1 if depth > 0 else 0
                area = heights[top] * (c - left)
                if area > best:
                    best, out = area, (r - heights[top] + 1, r + 1, left, c)
            stack[depth] = c
            depth += 1
    return out
