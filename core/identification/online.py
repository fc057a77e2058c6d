"""Front ends: the sliding-window OnlineIdentifier, batch identification of a whole log, and the
truth's effective coefficients (`truth_fit`)."""

from __future__ import annotations

import itertools
import math
from collections import deque
from dataclasses import dataclass, field, replace

import numpy as np

from core.identification.change import ChangeDetection, ChangePoint, locate_change, split_log_bayes_factors
from core.identification.monitor import InnovationMonitor, SequentialTest
from core.identification.posterior import (
    CarriedPrior,
    IdentificationPrior,
    map_estimate,
    structure_disagreements,
    widened_covariance,
    with_carried_prior,
)
from core.identification.processes import FIELD_INDEX, BlockStats, ProcessStats, block_stats, tail_regressors
from core.identification.trim_lift import mean_thrust_term, trimmed_polar
from core.rcam.parameters import (
    FORCE_COEFFICIENTS,
    IDENTIFIED_FORCE_COEFFICIENTS,
    MOMENT_COEFFICIENTS,
    RcamParameters,
)
from core.sensors import SAMPLE_FIELDS, SensorSample

# the lift as regressed (theta's lift part): `lift_model` of the identify payload
LIFT_MODEL = IDENTIFIED_FORCE_COEFFICIENTS[3:]


# The model-structure widening (posterior.structure_disagreements) rests on one pair of single-
# process estimates per update, whose difference scatters like a single sample (a rank-1 outer
# product, zero in expectation when the model holds): its positive part alone doubled the drag
# sigma now and then for one update (0.0058 -> 0.0118 18 s after an icing step, the high-speed
# limit 7 kt lower for 1 s, in 3 of 5 bench/impairment.py runs). The signed disagreements of the
# updates in the last this much sample time are averaged before the positive part is taken: the
# noise averages out, a persistent disagreement still widens the posterior within that time.
STRUCTURE_SMOOTHING_S = 2.0
# the window length over which a window restarted at a change has its drag widening come in past
# min_window_s (_with_drag_weight; the flight's first window widens it in full from min_window_s on)
DRAG_WIDENING_RAMP_S = 5.0


def carried_prior_weight(elapsed_s: float, window_s: float) -> float:
    """The weight of the carried prior's precision (CarriedPrior) `elapsed_s` after the restart:
    1 until the restarted window spans window_s again, then falling linearly to 0 over the next
    window_s, as fast as the sliding window forgets the data it replaces. Dropped at once instead,
    the drag sigma doubled for 4 s 30 s after every change (0.0057 -> 0.0112, the high-speed limit
    5 kt lower; the window's own data hold the drag polar's shape loosely, core.identification.
    posterior.CarriedPrior)."""
    return float(np.clip(2.0 - elapsed_s / window_s, 0.0, 1.0))


@dataclass(frozen=True)
class IdentificationResult:
    # (5,) [CD0, CDa, CDa2, CL0, CLa]: the polar of eq. 6-7 the envelope flies, its lift trimmed
    # (core.identification.trim_lift) at the last sample's stabilizer and the window's mean thrust term
    c: np.ndarray
    c_cov: np.ndarray  # (5, 5) its covariance
    # (8,) [c, CL_de, CL_q, CL_ih]: the identification's force model as regressed (lift with the tail's
    # terms); the change test, the carried prior and the innovation tests work on it
    theta: np.ndarray
    theta_cov: np.ndarray  # (8, 8) posterior covariance, widened for model-structure error
    m: np.ndarray  # (6,) [Cm0, Cma, Cmq, Cmde, Cm_ih, Cm_T]
    m_cov: np.ndarray  # (6, 6)
    log_evidence: float  # force model (state + accelerometer processes)
    m_log_evidence: float  # moment model
    n_samples: int  # sensor samples in the window
    converged: bool  # both MAP iterations converged and the window holds enough data
    S: np.ndarray = field(repr=False)  # state-process precision (2x2, diagonal by default)
    S_a: np.ndarray = field(repr=False)  # accelerometer precision (2x2)
    S_m: float = 0.0
    window_s: float = 0.0  # time span of the data used
    change_t_s: float | None = None  # the last detected change (the window starts there), None if none
    # a change was detected and the estimate has not settled since (OnlineIdentifier): settled is the
    # first update at which the window spans min_window_s again and no coefficient of c or m moved by
    # more than its 1-sigma since the previous update
    adapting: bool = False

    @property
    def c_sigma(self) -> np.ndarray:
        return np.sqrt(np.diag(self.c_cov))

    @property
    def m_sigma(self) -> np.ndarray:
        return np.sqrt(np.diag(self.m_cov))

    @property
    def theta_sigma(self) -> np.ndarray:
        return np.sqrt(np.diag(self.theta_cov))

    def as_dict(self) -> dict:
        """The `sfe/identify/v1` payload (docs/INTERFACES.md)."""
        return {
            "schema": "sfe/identify/v1",
            "c": dict(zip(FORCE_COEFFICIENTS, map(float, self.c))),
            "c_sigma": dict(zip(FORCE_COEFFICIENTS, map(float, self.c_sigma))),
            "lift_model": dict(zip(LIFT_MODEL, map(float, self.theta[3:]))),
            "lift_model_sigma": dict(zip(LIFT_MODEL, map(float, self.theta_sigma[3:]))),
            "m": dict(zip(MOMENT_COEFFICIENTS, map(float, self.m))),
            "m_sigma": dict(zip(MOMENT_COEFFICIENTS, map(float, self.m_sigma))),
            "log_evidence": float(self.log_evidence),
            "m_log_evidence": float(self.m_log_evidence),
            "n_samples": int(self.n_samples),
            "window_s": float(self.window_s),
            "converged": bool(self.converged),
        }


# the shortest window (and log) whose estimate counts as converged: below it a few blocks carry 5
# coefficients and two 2x2 noise precisions, the residual scatter is overfitted and the posterior
# is far too narrow (a 0.4 s log gave CD0 = -242 with a tiny sigma)
MIN_WINDOW_S = 5.0
# after a change the estimate has settled once no coefficient moved by more than its sigma over this long
SETTLE_LOOKBACK_S = 2.0
# the server's RuntimeConfig.identification_period_s: how often the estimate (and the change test) runs
UPDATE_PERIOD_S = 0.5


def _is_diagonal(name: str, kind: str) -> bool:
    if kind not in ("diagonal", "full"):
        raise ValueError(f"{name} = {kind!r} (allowed: 'diagonal', 'full')")
    return kind == "diagonal"


class OnlineIdentifier:
    """Sliding-window identification of theta (c) and m from a stream of sensor samples; with `detection`
    (the default, what the server runs) the window restarts after a detected change
    (core.identification.change) and grows back to window_s while nothing changes."""

    def __init__(
        self,
        params: RcamParameters,
        window_s: float = 30.0,
        block_s: float = 0.05,
        prior: IdentificationPrior = IdentificationPrior(),
        min_window_s: float = MIN_WINDOW_S,
        c_free=None,
        rate_hz: float = 100.0,
        accel_precision: str = "diagonal",
        detection: ChangeDetection | None = ChangeDetection(),
        state_precision: str = "diagonal",
        structure_error: bool = True,
        sequential: SequentialTest | None = SequentialTest(),
        carry: CarriedPrior | None = CarriedPrior(),
    ):
        self.state_diagonal = _is_diagonal("state_precision", state_precision)
        self.accel_diagonal = _is_diagonal("accel_precision", accel_precision)
        if not 1.0 <= window_s <= 86400.0:
            raise ValueError(f"window_s = {window_s:g} is outside the allowed range [1, 86400] s")
        if not 0.0 < block_s <= min(window_s, 5.0):
            raise ValueError(f"block_s = {block_s:g} must lie in (0, min(window_s, 5)] s")
        self.params, self.window_s, self.prior = params, window_s, prior
        self.min_window_s, self.detection = min_window_s, detection
        self.structure_error, self.sequential, self.carry = structure_error, sequential, carry
        self.per_block = max(1, int(round(block_s * rate_hz)))
        self.c_free = None if c_free is None else np.asarray(c_free, bool)
        self._c0, self._Lc = prior.gaussian(params.theta)
        self._m0, self._Lm = prior.gaussian(params.m)
        self.reset()

    def add(self, sample: SensorSample | np.ndarray) -> None:
        """Queue one sample; complete blocks are turned into statistics in batches of ~0.5 s
        (vectorised) and at every update()."""
        row = sample.as_array() if isinstance(sample, SensorSample) else np.asarray(sample, dtype=float)
        self._pending.append(row)
        if len(self._pending) > 10 * self.per_block:
            self._flush()

    def add_many(self, samples: np.ndarray) -> None:
        """Add samples (n, len(SAMPLE_FIELDS)) in one vectorised pass (same blocks as repeated add)."""
        self._pending.extend(np.asarray(samples, dtype=float).reshape(-1, len(SAMPLE_FIELDS)))
        self._flush()

    def _flush(self) -> None:
        nb = (len(self._pending) - 1) // self.per_block
        if nb <= 0:
            return
        rows = np.array(self._pending[: nb * self.per_block + 1])
        self._push(block_stats(self.params, rows, self.per_block))
        i_h = rows[-1, FIELD_INDEX["i_h_rad"]]
        self._i_h = float(i_h) if np.isfinite(i_h) else self._i_h
        self._pending = self._pending[nb * self.per_block :]

    def _push(self, b: BlockStats) -> None:
        """Append blocks and drop those older than the window, keeping running sums of the sufficient
        statistics (re-summed from scratch every 1000 blocks so rounding cannot accumulate)."""
        for k in range(b.t_end.size):
            block = (
                b.t_end[k],
                b.n_samples[k],
                tuple(x[k] for x in b.state),
                tuple(x[k] for x in b.accel),
                tuple(x[k] for x in b.moment),
            )
            self._blocks.append(block)
            self._accumulate(block, +1.0)
            self._pushes += 1
        if self._monitor is not None:
            self._monitor.push(b.t_end, b.rows)
        if b.t_end.size:
            self._t_last = float(b.t_end[-1])
        while self._blocks and self._blocks[0][0] <= self._t_last - self.window_s + 1e-9:
            self._accumulate(self._blocks.popleft(), -1.0)
        if self._pushes >= 1000:
            self._resum()

    def _accumulate(self, block, sign: float) -> None:
        if self._sums is None:
            self._sums = [[np.zeros_like(a) for a in block[j]] for j in (2, 3, 4)]
            self._n = 0
        for acc, parts in zip(self._sums, block[2:]):
            for a, x in zip(acc, parts):
                a += sign * x
        self._n += int(sign)

    def _resum(self) -> None:
        self._sums, self._pushes = None, 0
        for block in self._blocks:
            self._accumulate(block, +1.0)

    def reset(self) -> None:
        self._pending, self._blocks, self._t_last = [], deque(), -math.inf
        self._i_h = 0.0  # the stabilizer of the last sample: the trimmed polar's (trim_lift)
        self._sums, self._n, self._pushes = None, 0, 0
        self.change: ChangePoint | None = None  # the last detected change
        self._adapting = False
        self._previous: IdentificationResult | None = None
        self._recent: deque = deque()  # (t, result) of the updates since SETTLE_LOOKBACK_S ago
        self._monitor = (
            None if self.sequential is None or self.detection is None else InnovationMonitor(self.sequential)
        )
        self._screened = False  # screen() has reported the monitor's current alarm
        # the force prior of a window restarted at a change (CarriedPrior): (mean, precision), None
        # for the aircraft prior; faded out over the second window after the restart (carried_prior_weight)
        self._carried: tuple[np.ndarray, np.ndarray] | None = None
        # (sample time, structure disagreements) of the updates of the last STRUCTURE_SMOOTHING_S (a
        # restarted window shorter than min_window_s with its drag part zeroed; the flight's first
        # window from min_window_s on), and of the last estimate (committed by update())
        self._disagreements: deque[tuple[float, list[np.ndarray]]] = deque()
        self._disagreements_next: tuple[float, list[np.ndarray]] | None = None

    def screen(self) -> IdentificationResult | None:
        """Between updates (cheap: the pending samples' blocks only): the last result flagged
        `adapting` once the sequential test (core.identification.monitor) alarms, else None. The
        alarm holds until the next update() confirms the change (and restarts the window) or not."""
        self._flush()
        alarm = None if self._monitor is None else self._monitor.alarm
        if alarm is None or self._previous is None or self._screened:
            return None
        self._screened = True
        return self._result(self._previous, adapting=True)

    def _result(self, result: IdentificationResult, adapting: bool) -> IdentificationResult:
        return replace(result, change_t_s=None if self.change is None else self.change.t_s, adapting=adapting)

    def update(self) -> IdentificationResult:
        """MAP, covariance and evidence over the current window. With `detection`, a change found in
        the window's last seconds drops the blocks before it first (the estimate restarts from the
        data after the change, with the wider posterior of fewer data)."""
        self._flush()
        result = self._estimate()
        alarm = None if self._monitor is None else self._monitor.alarm
        screened = alarm is not None
        change = self._detect(self.detection, result, screened) if self.detection is not None else None
        # an alarm too recent for the Bayes factor to see data after it (min_after_s past its onset,
        # twice for the rows to come in) stays pending: still adapting, tested again at the next update
        pending = (
            alarm is not None
            and change is None
            and self.detection is not None
            and self._t_last < alarm.onset_t_s + 2.0 * self.detection.min_after_s
        )
        if change is not None:
            while self._blocks and self._blocks[0][0] <= change.t_s + 1e-9:
                self._blocks.popleft()
            self._resum()  # a few blocks left: re-sum instead of subtracting the rest
            if self.carry is not None and not self._adapting:
                # from the last settled estimate: a restart while adapting (a ramp's progress) keeps
                # it, as the posterior of a restarted window would carry one step per restart and
                # its inflation compound
                before = self._previous or result
                self._carried = self.carry.step(before.theta, before.theta_cov)
            self.change, self._adapting = change, True
            self._recent.clear()
            result = self._estimate()
        self._recent.append((self._t_last, result))
        # keep the newest update at least SETTLE_LOOKBACK_S old (updates come at any sim-time spacing)
        while len(self._recent) > 1 and self._recent[1][0] <= self._t_last - SETTLE_LOOKBACK_S + 1e-9:
            self._recent.popleft()
        if change is None and self._adapting and self._settled(result):
            self._adapting = False
        self._previous = result
        if self._disagreements_next is not None:
            self._disagreements.append(self._disagreements_next)
        if self._monitor is not None:
            self._screen_against(result, handled=(screened and not pending) or change is not None)
        return self._result(result, self._adapting or pending)

    def _screen_against(self, result: IdentificationResult, handled: bool) -> None:
        """The sequential test compares the next blocks with this result's posterior, once its window
        spans min_window_s (a shorter one predicts too loosely to test, and adapting is said anyway);
        an alarm or a change this update handled starts it from zero."""
        monitor = self._monitor
        assert monitor is not None
        if result.window_s < self.min_window_s:
            monitor.pause()
        else:
            noise = _noise_variances(result)
            if handled:
                monitor.restart(*(v.size for v in noise))
            monitor.compare_with(result.theta, result.theta_cov, result.m, result.m_cov, noise)
        self._screened = False

    def settled_reference(self, result: IdentificationResult) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """(theta, theta_cov, accelerometer noise variances) of a result that single samples can be tested
        against (core.identification.monitor.SampleScreen): a settled estimate on a window of at
        least min_window_s, as for the block test; None otherwise (the frame says adapting or not
        converged then anyway)."""
        if result.adapting or result.window_s < self.min_window_s:
            return None
        return result.theta, result.theta_cov, _noise_variances(result)[1]

    def _settled(self, result: IdentificationResult) -> bool:
        """Settled after a change: the window again spans min_window_s and no coefficient moved by
        more than its 1-sigma over the last SETTLE_LOOKBACK_S (a slow drift, as after an airspeed
        bias while the aircraft slows down, moves less than that between two updates)."""
        first_t = self._recent[0][0]
        return (
            result.window_s >= self.min_window_s
            and first_t <= self._t_last - SETTLE_LOOKBACK_S + 1e-9
            and all(
                bool(np.all(np.abs(result.c - r.c) <= result.c_sigma))
                and bool(np.all(np.abs(result.m - r.m) <= result.m_sigma))
                for _, r in self._recent
            )
        )

    def _estimate(self) -> IdentificationResult:
        if len(self._blocks) < 3:
            raise ValueError(
                f"too few samples for identification: {len(self._blocks)} blocks of "
                f"{self.per_block} samples in the window (need at least 3)"
            )
        blocks = self._blocks
        state, accel, moment = (
            ProcessStats(HtH=a[0], Hty=a[1], yy=a[2], n=self._n, sum_log_s=float(a[3])) for a in self._sums
        )
        w0 = self.prior.w0_inv
        force = map_estimate(
            [state, accel],
            self._c0,
            self._Lc,
            free=self.c_free,
            w0_inv=w0,
            diagonal=[self.state_diagonal, self.accel_diagonal],
        )
        mom = map_estimate([moment], self._m0, self._Lm, w0_inv=w0)
        span = blocks[-1][0] - blocks[0][0] + self._block_duration()
        c_cov = force.cov
        self._disagreements_next = None
        if self.structure_error:
            disagreements = structure_disagreements(
                [state, accel], force.precisions, force.theta, force.cov, self._c0, self._Lc, self.c_free
            )
            # a restarted window's drag part comes in as it grows past min_window_s; the flight's
            # first window (the aircraft prior, nothing carried) widens it in full from then on
            weight = (
                min(max((span - self.min_window_s) / DRAG_WIDENING_RAMP_S, 0.0), 1.0)
                if self.change is not None
                else float(span >= self.min_window_s)
            )
            disagreements = [_with_drag_weight(d, self.c_free, weight) for d in disagreements]
            if span >= self.min_window_s:
                disagreements = self._smoothed(disagreements)
            elif self.change is not None:
                # kept for the average of the restarted window's first updates that span min_window_s
                self._disagreements_next = (self._t_last, disagreements)
            c_cov = widened_covariance(force.cov, disagreements, self.c_free)
        theta = force.theta
        if self._carried is not None and self.change is not None:
            weight = carried_prior_weight(self._t_last - self.change.t_s, self.window_s)
            if weight <= 0.0:
                self._carried = None
            else:
                mean, precision = self._carried
                theta, c_cov = with_carried_prior(
                    theta, c_cov, self._c0, self._Lc, (mean, weight * precision), self.c_free
                )
        c, trimmed_cov = trimmed_polar(theta, c_cov, mom.theta, mom.cov, self._i_h, mean_thrust_term(moment))
        return IdentificationResult(
            c=c,
            c_cov=trimmed_cov,
            theta=theta,
            theta_cov=c_cov,
            m=mom.theta,
            m_cov=mom.cov,
            log_evidence=force.log_evidence,
            m_log_evidence=mom.log_evidence,
            n_samples=int(sum(b[1] for b in blocks)),
            converged=force.converged and mom.converged and span >= self.min_window_s,
            S=force.precisions[0],
            S_a=force.precisions[1],
            S_m=float(mom.precisions[0][0, 0]),
            window_s=float(span),
        )

    def _smoothed(self, disagreements: list[np.ndarray]) -> list[np.ndarray]:
        """The processes' structure disagreements (posterior.structure_disagreements) averaged over
        the updates of the last STRUCTURE_SMOOTHING_S of sample time (those of restarted windows
        shorter than min_window_s without their drag part, _with_drag_weight), this one included,
        before their positive part is taken; what update() commits when its estimate is final."""
        self._disagreements_next = (self._t_last, disagreements)
        while self._disagreements and self._disagreements[0][0] <= self._t_last - STRUCTURE_SMOOTHING_S + 1e-9:
            self._disagreements.popleft()
        recent = [d for _, d in self._disagreements] + [disagreements]
        return [sum(parts) / len(recent) for parts in zip(*recent, strict=True)]

    def _block_duration(self) -> float:
        return self._blocks[1][0] - self._blocks[0][0]

    def _detect(self, cfg: ChangeDetection, result: IdentificationResult, screened: bool) -> ChangePoint | None:
        """A change in the window's last `search_s` seconds (the whole window while adapting and
        shorter than min_window_s) whose
        marginal log Bayes factor (core.identification.change) exceeds the threshold (a lower one
        after an alarm of the sequential test, `screened`), for the force or the moment model; None
        if there is none."""
        blocks = self._blocks
        t = np.array([b[0] for b in blocks])
        if self._adapting and result.window_s < self.min_window_s:
            search_s, threshold = math.inf, cfg.adapting_log_bf_threshold
        else:
            search_s = cfg.search_s
            threshold = cfg.screened_log_bf_threshold if screened else cfg.log_bf_threshold
        # candidate tau = end of block j: min_after_s of data after it, min_before_s before it
        j = np.flatnonzero(
            (t >= t[-1] - search_s)
            & (t <= t[-1] - cfg.min_after_s + 1e-9)
            & (t - (t[0] - self._block_duration()) >= cfg.min_before_s - 1e-9)
        )
        if j.size == 0:
            return None
        recent = list(itertools.islice(blocks, int(j[0]) + 1, None))
        best = None
        for model, part, precisions, mean0, Lambda0, free in (
            ("force", (2, 3), [result.S, result.S_a], self._c0, self._Lc, self.c_free),
            ("moment", (4,), [np.array([[result.S_m]])], self._m0, self._Lm, None),
        ):
            window = [tuple(self._sums[p - 2][:2]) for p in part]
            after = [_suffix_sums(recent, p, j - j[0]) for p in part]
            log_b, k = locate_change(
                split_log_bayes_factors(window, after, precisions, mean0, Lambda0, free), cfg.start_quantile
            )
            if log_b > threshold and (best is None or log_b > best.log_bayes_factor):
                best = ChangePoint(t_s=float(t[j[k]]), log_bayes_factor=log_b, model=model)
        return best


def _with_drag_weight(disagreement: np.ndarray, free: np.ndarray | None, weight: float) -> np.ndarray:
    """The disagreement with its drag polar's (CD0, CDa, CDa2: the free coefficients' first) rows
    and columns scaled by sqrt(weight), so that the drag block is weight times its own (a
    congruence: the widening's directions keep their signs); weight 0 leaves the lift alone.

    A window shorter than min_window_s widens its lift, not its drag polar: in a few seconds of
    data both processes' drag estimates are poorly determined and their disagreement is their noise
    and the transient after a change. Widened by it, the drag posterior of the 1-3 s window
    restarted at an icing ramp's end rested on the carried prior alone and lay beyond 2 sigma of the
    truth's fit in 22-33 % of the updates (rms z 1.7, 6 seeds); without it in none (rms z 0.4), with
    sigma 0.0066 instead of 0.0087 (after a step 0.0062 instead of 0.0091). The tail's lift terms
    keep theirs (unwidened, CL_q lay 3.4 sigma off 2 s after the ramp). The single processes' drag
    noise falls as the window grows, so in a window restarted at a change the weight rises from 0
    at min_window_s to 1 over DRAG_WIDENING_RAMP_S: cut in at once, one 5 s window's disagreement
    widened the drag sigma 1.7-3.4x for a second in all seven bench/impairment.py runs of the icing
    ramp. The flight's first window keeps the full widening from min_window_s on: the posterior it
    hands on to a change's carried prior (CarriedPrior) stays as wide as its disagreements say (with
    the ramp there too, icing injected 5.4 s into a flight left CL0 at 0.86-0.88 of its value
    against the step's 0.8 in 2 of 16 server runs)."""
    n_drag = 3 if free is None else int(np.count_nonzero(np.asarray(free, bool)[:3]))
    scale = np.ones(disagreement.shape[0])
    scale[:n_drag] = math.sqrt(weight)
    return disagreement * np.outer(scale, scale)


def _noise_variances(result: IdentificationResult) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The noise variance per unit scale of each output (state, accel, moment): diag(S^-1)."""
    return (np.diag(np.linalg.inv(result.S)), np.diag(np.linalg.inv(result.S_a)), np.array([1.0 / result.S_m]))


def _suffix_sums(blocks: list, part: int, starts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(HtH, Hty) of process `part` summed over blocks[s:] for every s in starts."""
    return tuple(np.cumsum(np.stack([b[part][f] for b in blocks])[::-1], axis=0)[::-1][starts] for f in (0, 1))


def truth_fit(params: RcamParameters, truth: np.ndarray, CL: np.ndarray, CD: np.ndarray) -> np.ndarray:
    """The effective coefficients theta = [c, CL_de, CL_q, CL_ih]: the noise-free least-squares fit of
    the identification's force model (eq. 6-7 with the tail's lift, core.identification.trim_lift) to
    the truth's own CL, CD at its own noise-free samples `truth` (n, len(SAMPLE_FIELDS)): what the
    identification converges to without noise. A tail regressor the samples hold constant (i_h,
    unless the stabilizer moves) is held at the aircraft's prior value, as the posterior holds it
    where the data say nothing, and CL0 takes the rest."""
    truth = np.asarray(truth, dtype=float)
    alpha = truth[:, FIELD_INDEX["alpha_rad"]]
    one = np.ones_like(alpha)
    cd = np.linalg.lstsq(np.stack([one, alpha, alpha**2], 1), CD, rcond=None)[0]
    tail = tail_regressors(params, truth)
    varies = np.ptp(tail, axis=0) > 1e-9
    cl_tail = params.lift_tail.astype(float)
    lift = CL - tail[:, ~varies] @ cl_tail[~varies]
    cl = np.linalg.lstsq(np.column_stack([one, alpha, tail[:, varies]]), lift, rcond=None)[0]
    cl_tail[varies] = cl[2:]
    return np.concatenate([cd, cl[:2], cl_tail])


def identify_samples(
    params: RcamParameters,
    samples: np.ndarray,
    block_s: float = 0.05,
    prior: IdentificationPrior = IdentificationPrior(),
    c_free=None,
    accel_precision: str = "diagonal",
    state_precision: str = "diagonal",
    structure_error: bool = True,
) -> IdentificationResult:
    """Identification over all of `samples` (n, len(SAMPLE_FIELDS)), e.g. a whole sensor log."""
    samples = np.asarray(samples, dtype=float)
    t = samples[:, FIELD_INDEX["t_s"]]
    dt = _sample_interval(t)
    ident = OnlineIdentifier(
        params,
        window_s=max(1.0, t[-1] - t[0] + 10.0 * dt),
        block_s=block_s,
        prior=prior,
        min_window_s=0.0,
        c_free=c_free,
        rate_hz=1.0 / dt,
        accel_precision=accel_precision,
        detection=None,
        state_precision=state_precision,
        structure_error=structure_error,
    )
    ident.add_many(samples)
    return ident.update()


@dataclass(frozen=True)
class Segment:
    """A stretch of a log between detected changes, identified on its own."""

    t_start_s: float
    t_end_s: float
    result: IdentificationResult
    transition: bool  # shorter than MIN_WINDOW_S: the aircraft was changing (a ramp gives a run of these)

    def as_dict(self) -> dict:
        out = {"t_start_s": self.t_start_s, "t_end_s": self.t_end_s, "transition": self.transition}
        out.update({k: v for k, v in self.result.as_dict().items() if k != "schema"})
        return out


def change_times(
    params: RcamParameters,
    samples: np.ndarray,
    block_s: float = 0.05,
    update_period_s: float = UPDATE_PERIOD_S,
    **identifier,
) -> list[float]:
    """Where the on-line identifier (product defaults, updated every update_period_s as the server
    does) restarts its window while the log streams past: each detected change, and while adapting
    each later restart (a ramp's progress and its end)."""
    t = samples[:, FIELD_INDEX["t_s"]]
    ident = OnlineIdentifier(params, block_s=block_s, rate_hz=1.0 / _sample_interval(t), **identifier)
    out: list[float] = []
    for chunk in np.split(samples, np.searchsorted(t, np.arange(t[0], t[-1], update_period_s)[1:], "right")):
        ident.add_many(chunk)
        try:
            ident.update()
        except ValueError:  # the first blocks: too few to identify yet
            continue
        if ident.change is not None and (not out or ident.change.t_s != out[-1]):
            out.append(ident.change.t_s)
    return out


def identify_segments(
    params: RcamParameters,
    samples: np.ndarray,
    block_s: float = 0.05,
    prior: IdentificationPrior = IdentificationPrior(),
) -> list[Segment]:
    """Split a log where the on-line identifier restarted its window and identify every segment;
    a segment shorter than MIN_WINDOW_S is a transition and never counts as converged (see
    MIN_WINDOW_S)."""
    samples = np.asarray(samples, dtype=float)
    t = samples[:, FIELD_INDEX["t_s"]]
    bounds = [float(t[0]), *change_times(params, samples, block_s, prior=prior), float(t[-1])]
    out = []
    for a, b in zip(bounds[:-1], bounds[1:]):
        result = identify_samples(params, samples[(t >= a) & (t <= b)], block_s, prior)
        short = b - a < MIN_WINDOW_S
        out.append(Segment(a, b, replace(result, converged=result.converged and not short), short))
    return out


def _sample_interval(t: np.ndarray) -> float:
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    if not dt > 0.0:
        raise ValueError("sample times must increase")
    return dt
