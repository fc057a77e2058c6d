"""Batched bounded linear least squares for a few variables: min ||A x - b||^2, lo <= x <= hi,
for N independent problems at once (the trim costs of eq. 19 and 26 are of this form).

Every variable is either free or at one of its bounds at the optimum; with n variables there are
3^n such patterns. For each pattern the free variables solve the reduced unconstrained problem
(pseudo-inverse, so a variable that has no effect is set to zero); the pattern is admissible when
its free values lie inside their bounds. The problem is convex, so the cheapest admissible pattern
is the global minimum. Exact and loop-free over N; meant for n <= 3 (27 patterns)."""

from __future__ import annotations

import itertools

import numpy as np


def box_least_squares(A, b, lo, hi, slack: float = 1e-12):
    """A: (N, m, n), b: (N, m), lo/hi: broadcastable to (N, n). Returns (x (N, n), cost (N,))."""
    A, b = np.asarray(A, dtype=float), np.asarray(b, dtype=float)
    N, _, n = A.shape
    lo = np.broadcast_to(np.asarray(lo, dtype=float), (N, n))
    hi = np.broadcast_to(np.asarray(hi, dtype=float), (N, n))
    best_x = np.zeros((N, n))
    best_cost = np.full(N, np.inf)
    for pattern in itertools.product((0, 1, 2), repeat=n):  # 0 free, 1 at lo, 2 at hi
        free = np.array([s == 0 for s in pattern])
        x = np.where(np.array(pattern) == 1, lo, hi).copy()
        x[:, free] = 0.0
        rhs = b - np.einsum("nij,nj->ni", A, x)
        if free.any():
            x_free = np.einsum("nji,ni->nj", np.linalg.pinv(A[:, :, free]), rhs)
            x[:, free] = x_free
            span = np.maximum(hi[:, free] - lo[:, free], 1.0)
            ok = np.all((x_free >= lo[:, free] - slack * span) & (x_free <= hi[:, free] + slack * span), axis=1)
        else:
            ok = np.ones(N, dtype=bool)
        x = np.clip(x, lo, hi)
        cost = np.sum((np.einsum("nij,nj->ni", A, x) - b) ** 2, axis=1)
        better = ok & (cost < best_cost)
        best_x[better], best_cost[better] = x[better], cost[better]
    return best_x, best_cost
