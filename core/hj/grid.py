"""Cartesian node grid for the level-set solver (any number of dimensions).

Nodes include both ends of every axis, as in the `LO:HI:N` grids of docs/INTERFACES.md. Axis order is
the array order: a 2-D problem whose arrays are "rows indexed by gamma, columns by V" puts gamma on
axis 0 and V on axis 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Grid:
    lo: tuple[float, ...]
    hi: tuple[float, ...]
    shape: tuple[int, ...]

    def __post_init__(self):
        if not (len(self.lo) == len(self.hi) == len(self.shape)):
            raise ValueError("Grid: lo, hi and shape need one entry per dimension")
        for axis, (a, b, n) in enumerate(zip(self.lo, self.hi, self.shape)):
            if not b > a:
                raise ValueError(f"Grid axis {axis}: hi ({b}) must exceed lo ({a})")
            if n < 7:
                raise ValueError(f"Grid axis {axis}: needs at least 7 nodes for the WENO5 stencil, got {n}")

    @classmethod
    def from_axes(cls, *axes) -> Grid:
        """A grid from 1-D node arrays, which must be uniformly spaced."""
        lo, hi, shape = [], [], []
        for k, a in enumerate(axes):
            a = np.asarray(a, dtype=float)
            if a.ndim != 1 or a.size < 2:
                raise ValueError(f"Grid axis {k}: expected a 1-D array of nodes")
            d = np.diff(a)
            if not np.allclose(d, d[0], rtol=1e-6, atol=0.0) or d[0] <= 0:
                raise ValueError(f"Grid axis {k}: nodes must be increasing and uniformly spaced")
            lo.append(float(a[0]))
            hi.append(float(a[-1]))
            shape.append(a.size)
        return cls(tuple(lo), tuple(hi), tuple(shape))

    @property
    def ndim(self) -> int:
        return len(self.shape)

    @property
    def axes(self) -> tuple[np.ndarray, ...]:
        return tuple(np.linspace(a, b, n) for a, b, n in zip(self.lo, self.hi, self.shape))

    @property
    def spacing(self) -> np.ndarray:
        return np.array([(b - a) / (n - 1) for a, b, n in zip(self.lo, self.hi, self.shape)])

    @property
    def span(self) -> np.ndarray:
        return np.array(self.hi) - np.array(self.lo)

    def states(self) -> tuple[np.ndarray, ...]:
        """Coordinate arrays of every node, each of `shape` (meshgrid, matrix indexing)."""
        return tuple(np.meshgrid(*self.axes, indexing="ij"))

    def fractional_index(self, point) -> np.ndarray:
        """Continuous node index of a point along each axis (0 at lo, n-1 at hi)."""
        p = np.asarray(point, dtype=float)
        return (p - np.array(self.lo).reshape((-1,) + (1,) * (p.ndim - 1))) / self.spacing.reshape(
            (-1,) + (1,) * (p.ndim - 1)
        )

    def interpolate(self, values: np.ndarray, points) -> np.ndarray:
        """Multilinear interpolation of node fields at points of shape (ndim, ...): values of shape
        (*lead, *self.shape) give (*lead, ...), every field with the same corner weights (a
        reach tube's snapshots at once).

        Points outside the grid get NaN (as hj_reachability does since its issue #9): a value
        outside the computed domain is unknown, not the edge value.
        """
        pts = np.asarray(points, dtype=float)
        idx = self.fractional_index(pts)
        inside = np.all((idx >= 0.0) & (idx <= np.array(self.shape).reshape((-1,) + (1,) * (pts.ndim - 1)) - 1), axis=0)
        base = np.empty_like(idx, dtype=np.intp)
        frac = np.empty_like(idx)
        for k, n in enumerate(self.shape):
            i0 = np.clip(np.floor(idx[k]), 0, n - 2)
            base[k], frac[k] = i0, np.clip(idx[k] - i0, 0.0, 1.0)
        out = np.zeros(values.shape[: values.ndim - self.ndim] + pts.shape[1:])
        for corner in np.ndindex(*(2,) * self.ndim):
            w = np.ones(pts.shape[1:])
            index = []
            for k, c in enumerate(corner):
                w = w * (frac[k] if c else 1.0 - frac[k])
                index.append(base[k] + c)
            out = out + w * values[(Ellipsis, *index)]
        return np.where(inside, out, np.nan)

    def gradient_fields(self, values: np.ndarray) -> np.ndarray:
        """Central-difference gradient of a node field: (ndim, *self.shape); its multilinear
        interpolant (interpolate) is the gradient between nodes."""
        return np.stack(np.gradient(values, *self.spacing))
