"""Monte Carlo validation of the displayed beta-r set with the damaged 6-DOF truth (issue 20; as
seed 001 Fig. 20 validates its sets by simulation).

From states sampled inside the safe beta-r set (forward and backward reachable sets of the trim set
at T, what the PFD's sideslip and yaw-rate limits are read from), the truth (core/citation/simulator.py,
the full 6-DOF, not the reduced model the sets were solved on) is flown under the feedback law the
backward tube implies. Its snapshots every 0.25 s nest, target = B_0 within B_0.25 within ... within
B_T: from a state in B_k but not in B_(k-1) the rudder is the one that shrinks the signed distance to
B_(k-1) fastest, bang-bang between its Table 5 bounds (eq. 30: the sign of that distance's gradient
times the rudder's gain). The final snapshot alone would not do: the solver's tube values are frozen
inside the set, so their gradient vanishes there; snapshots every 0.25 s were too coarse a law (55-90 %
of the runs of the reduced model itself reached the target, 99.5-100 % with 0.05 s). The aileron holds the roll rate at zero (the
reduced model's p = 0 plane, eq. 29), elevator, flap and thrust stay at the level trim. A run counts
when the truth's (beta, r) reaches the target within the horizon: beta inside the trim interval and
r inside its thickness at a step or crossing it during one (the target is 0.02 rad/s thin).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from core.citation.dynamics import lateral_affine
from core.citation.model import CitationModel
from core.citation.online import SafeSets
from core.citation.simulator import CitationTrim, air_data, pack, rates, rk4, state_vector
from core.envdb.store import CaseResult, set_distance

ROLL_RATE_TIME_CONSTANT_S = 0.1  # the aileron brings p to zero this fast (the reduced model's p = 0)


@dataclass(frozen=True)
class FeedbackRuns:
    starts: np.ndarray  # (n, 2) beta, r
    reached: np.ndarray  # (n,) bool
    hit_time_s: np.ndarray  # (n,) s, inf where not reached

    @property
    def fraction_reached(self) -> float:
        return float(np.mean(self.reached))


def sample_inside(sets: SafeSets, n: int, rng: np.random.Generator) -> np.ndarray:
    """n (beta, r) states drawn uniformly from the safe set (rejection within the bounding box of
    its grid nodes)."""
    states = np.stack([x.ravel() for x in sets.grid.states()])
    inside = sets.at(states) <= 0.0
    if not inside.any():
        raise ValueError("the safe set is empty")
    lo, hi = states[:, inside].min(axis=1), states[:, inside].max(axis=1)
    out: list[np.ndarray] = []
    while sum(len(o) for o in out) < n:
        pts = lo[:, None] + (hi - lo)[:, None] * rng.random((2, 4 * n))
        out.append(pts[:, sets.at(pts) <= 0.0].T)
    return np.concatenate(out)[:n]


def lateral_feedback_runs(
    model: CitationModel,
    displayed: SafeSets,
    tube: CaseResult,
    trim: CitationTrim,
    rho: float,
    n: int = 200,
    step_s: float = 0.005,
    seed: int = 0,
) -> FeedbackRuns:
    """Fly the truth from `n` states inside the `displayed` safe set towards the target of `tube`
    (the lateral case at the flight condition with snapshots every 0.05 s, core/citation/cases.py,
    whose nested sets give the feedback law: module docstring); `trim` is the truth's level trim at
    the flight condition (its V and density `rho`)."""
    rng = np.random.default_rng(seed)
    tube = tube.with_distances()
    grid = tube.grid
    assert tube.forward_distance is not None and tube.backward_distance is not None
    starts = sample_inside(displayed, n, rng)
    # the nested sets from the target out, as signed distances, and their gradients
    layers = np.concatenate([set_distance(grid, tube.target <= 0.0)[None], tube.backward_distance])
    grads = np.stack([np.stack(np.gradient(d.astype(float), *grid.spacing)) for d in layers])
    horizon_s = float(tube.horizons_s[-1])
    (b_lo, b_hi), (r_lo, r_hi) = tube.metadata["trim_box"]
    b = model.params.bounds
    k = pack(model)
    _, gain = lateral_affine(model, trim.alpha_rad, trim.theta_rad, 0.0, 0.0)
    reached = np.zeros(n, dtype=bool)
    hit = np.full(n, np.inf)
    steps = int(round(horizon_s / step_s))
    for i, (beta0, r0) in enumerate(starts):
        x = state_vector(model.condition.V, trim.alpha_rad, beta0, 0.0, 0.0, r0, 0.0, trim.theta_rad, 0.0, 1000.0)
        r_prev = r0
        for step in range(steps):
            _, _, beta = air_data(x)
            point = np.array([beta, x[5]])
            level = grid.interpolate(layers, point)
            inner = max(1, int(np.argmax(level <= 0.0)) if np.any(level <= 0.0) else layers.shape[0] - 1)
            c = float(np.dot(grid.interpolate(grads[inner - 1], point), gain))  # eq. 30, towards B_(k-1)
            rudder = b.rudder_min if c > 0.0 else b.rudder_max
            aileron = _roll_holding_aileron(x, rudder, trim, k, rho, b)
            x = rk4(x, (trim.elevator_rad, trim.flap_rad, aileron, rudder, trim.thrust_N), k, rho, step_s)
            _, _, beta = air_data(x)
            r = x[5]
            # inside, or through the thin band during the step: [r_prev, r] overlaps [r_lo, r_hi]
            if b_lo <= beta <= b_hi and min(r_prev, r) <= r_hi and max(r_prev, r) >= r_lo:
                reached[i], hit[i] = True, (step + 1) * step_s
                break
            r_prev = r
    return FeedbackRuns(starts, reached, hit)


def _roll_holding_aileron(x, rudder: float, trim: CitationTrim, k, rho: float, bounds) -> float:
    """The aileron that makes pdot = -p / tau (the truth's pdot is affine in the aileron), clipped."""
    u0 = (trim.elevator_rad, trim.flap_rad, 0.0, rudder, trim.thrust_N)
    u1 = (trim.elevator_rad, trim.flap_rad, 1.0, rudder, trim.thrust_N)
    p0, p1 = rates(x, u0, k, rho)[3], rates(x, u1, k, rho)[3]
    want = -x[3] / ROLL_RATE_TIME_CONSTANT_S
    aileron = (want - p0) / (p1 - p0) if p1 != p0 else 0.0
    return min(max(aileron, bounds.aileron_min), bounds.aileron_max) if math.isfinite(aileron) else 0.0
