"""Narrow band for the level-set solver: which cells a Runge-Kutta step updates.

Only the zero level set of a reach tube is wanted, and it moves at most `cfl` cells per step
(sum_i a_i dt / dx_i <= cfl bounds the speed of every characteristic). Cells far from it can be
frozen (research/solver_speed.md §3b; Adalsteinsson & Sethian 1995's narrow band): the band is
every cell within `width` cells (per axis, a box) of a cell whose value changes sign against an
axis neighbour, and it is rebuilt every `rebuild_every(width, cfl)` steps, before the front can
leave it. The time step is then limited by the band's own CFL bound, not by the fastest cell of the
whole grid (on the V-gamma grids that cell, at high speed and steep climb, lies far from any front).

Frozen cells keep their value, so outside the band the value function is not the viscosity
solution's: its sign is (the front never reaches a frozen cell), its magnitude is stale. The band
is stored as spans along the last axis, per line of the padded array: spans[line, 2j:2j+2] =
[lo, hi) in interior indices, `nspans[line]` of them, aligned to ALIGN cells so the vectorised
inner loop of the stage kernel runs whole vectors (a 3-cell remainder costs as much as 12 cells).

Functions take 3-D views (before, axis, after) of the padded N-d arrays, as the generated kernel
module's `fill_ghosts` does, so one compiled version serves every dimension.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

ALIGN = 8  # cells: one AVX-512 vector of float64, half of one of float32


def rebuild_every(width: int, cfl: float, stencil: int) -> int:
    """Steps between band rebuilds: the front (at most cfl cells per step) plus the derivative
    stencil around it must stay inside the band until the next rebuild."""
    return max(1, int(math.floor((width - stencil) / cfl)))


@nb.njit(cache=True)
def max_spans(n_last: int) -> int:
    """Upper bound on the aligned spans of one line (spans are >= ALIGN cells and disjoint)."""
    return n_last // ALIGN + 2


@nb.njit(cache=True, nogil=True)
def mark_sign_changes(v, mask):
    """mask |= cells whose value and an axis-1 neighbour's differ in sign (v <= 0 vs v > 0).
    Branch-free, each cell written once: the innermost loop (over axis 2, or over axis 1 when
    axis 2 has length 1, the grid's last axis) vectorises."""
    n = v.shape[1]
    if v.shape[2] == 1:
        for a in range(v.shape[0]):
            for i in range(1, n - 1):
                inside = v[a, i, 0] <= 0
                mask[a, i, 0] |= (inside != (v[a, i - 1, 0] <= 0)) | (inside != (v[a, i + 1, 0] <= 0))
        return
    for a in range(v.shape[0]):
        for i in range(1, n - 1):
            for b in range(v.shape[2]):
                inside = v[a, i, b] <= 0
                mask[a, i, b] |= (inside != (v[a, i - 1, b] <= 0)) | (inside != (v[a, i + 1, b] <= 0))


@nb.njit(cache=True, nogil=True)
def copy_all(src, dst):
    """dst := src (same shape, C-contiguous). A flat loop, which LLVM turns into a memcpy: numba's
    dst[:] = src on an N-d array computes the index of every element."""
    flat_src, flat_dst = src.reshape(-1), dst.reshape(-1)
    for i in range(flat_src.size):
        flat_dst[i] = flat_src[i]


@nb.njit(cache=True, nogil=True)
def dilate_axis(mask, width, scratch):
    """mask := cells within `width` cells of a marked cell along axis 1 (scratch: same shape).
    A running count of the marked cells in the window [i - width, i + width], vectorised over
    axis 2: two updates per cell instead of an OR over 2 width + 1 of them, whatever the width.
    The last axis of the grid (axis 2 of length 1) is cheaper in `line_spans`, which widens the
    runs it finds."""
    n = mask.shape[1]
    count = np.zeros(mask.shape[2], dtype=np.int32)
    for a in range(mask.shape[0]):
        count[:] = 0
        for j in range(min(width, n)):
            for b in range(mask.shape[2]):
                count[b] += mask[a, j, b]
        for i in range(n):
            # cell i + width enters the window, i - width - 1 leaves it; as 0/1 factors on
            # clamped rows, so the loop over axis 2 is one branch-free vector loop
            enters, leaves = i + width < n, i > width
            row_in, row_out = min(i + width, n - 1), max(i - width - 1, 0)
            for b in range(mask.shape[2]):
                c = count[b] + enters * mask[a, row_in, b] - leaves * mask[a, row_out, b]
                count[b] = c
                scratch[a, i, b] = c > 0
    copy_all(scratch, mask)


@nb.njit(cache=True, nogil=True)
def line_spans(mask, rate, ghost, width, spans, nspans):
    """Spans of the interior cells within `width` of a marked cell along every line (mask, rate:
    (lines, padded last axis)), aligned to ALIGN cells; returns the largest rate among the cells
    they cover (the band's CFL bound)."""
    n = mask.shape[1] - 2 * ghost
    top = 0.0
    for line in range(mask.shape[0]):
        count = 0
        i = 0
        while i < n:
            if not mask[line, i + ghost]:
                i += 1
                continue
            j = i
            while j < n and mask[line, j + ghost]:
                j += 1
            lo = (max(i - width, 0) // ALIGN) * ALIGN
            hi = min(((j + width + ALIGN - 1) // ALIGN) * ALIGN, n)
            if count > 0 and lo <= spans[line, 2 * count - 1]:
                spans[line, 2 * count - 1] = hi  # touches the previous span: merge
            else:
                spans[line, 2 * count] = lo
                spans[line, 2 * count + 1] = hi
                count += 1
            i = j
        nspans[line] = count
        for s in range(count):
            for k in range(spans[line, 2 * s], spans[line, 2 * s + 1]):
                top = max(top, rate[line, k + ghost])
    return top


@nb.njit(cache=True, nogil=True)
def full_spans(n_last, spans, nspans):
    """One span over the whole line: the band switched off."""
    for line in range(spans.shape[0]):
        spans[line, 0] = 0
        spans[line, 1] = n_last
        nspans[line] = 1
