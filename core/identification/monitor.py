"""Sequential test on the innovations of the current posterior, block by block (issue 15: the frames
between an impairment and its detection must not say `ok`).

The Bayes-factor test (core.identification.change) runs at every update of the estimate (0.5 s of
wall time, a second of simulated time at 2x) and needs a few tenths of a second of data after a
change to be decisive. Between the change and that update the envelope is built for the old
aircraft. This test watches every block (0.05 s) as it arrives instead: the normalised innovation of
each output of the three processes (eq. 11-15) against the prediction of the latest posterior,

    z_i = (y_i - H_i c) / sqrt(s (S^-1)_ii + (H C H^T)_ii)

(y, H the block-summed rows, s the block's noise scale, S the process's noise precision at the MAP of
eq. 18, C the posterior covariance: the predictive variance of the block, literature 1.3), and runs a
two-sided CUSUM per output (Page 1954): g+ <- max(0, g+ + z - k), g- <- max(0, g- - z - k), an alarm
when either exceeds h. Under the current posterior z is about N(0, 1), so the drift k sets how large
a persistent bias it ignores (the reduced model's structural residual, a slowly moving trim) and h
the false-alarm rate; a step of the lift coefficient by a third is many sigma per block and alarms
in one or two blocks, a 10 s ramp once its accumulated bias exceeds k (about 1 s).

`SampleScreen` (below) does the same for single samples of the accelerometer process where the
samples are made, so that the frames of the first block after an abrupt change are flagged too.

An alarm only says "the data no longer fit the estimate": the frame turns `degraded` at once
(`identification adapting`) and the next update runs the Bayes-factor test with the lower
`ChangeDetection.screened_log_bf_threshold` to place the change and restart the window; if that
finds none, the alarm clears with the update (the CUSUMs restart), unless it is too recent for the
Bayes factor to have seen data after it (then it stays pending to the next update). The test runs
only against a posterior of a window of at least MIN_WINDOW_S (a shorter one says adapting anyway).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# the processes' order in BlockStats.rows and the sub-model each belongs to
PROCESS_MODELS = ("force", "force", "moment")


@dataclass(frozen=True)
class SequentialTest:
    # on the product configuration (30 s window, 0.05 s blocks) the largest CUSUM over 4 minutes of
    # nominal flight (2 seeds) was 6.8 at k = 1; an icing step crosses h = 8 in the first block after
    # it, the 10 s icing ramp 0.6-0.9 s after its start (tests/core/test_ident_change.py)
    drift: float = 1.0  # k: ignore a persistent innovation bias below k sigma
    threshold: float = 8.0  # h: alarm when the CUSUM of (z - k) or (-z - k) exceeds this

    def __post_init__(self):
        if self.drift < 0.0 or self.threshold <= 0.0:
            raise ValueError(f"drift = {self.drift:g} must be >= 0 and threshold = {self.threshold:g} positive")


@dataclass(frozen=True)
class Alarm:
    t_s: float  # end time of the block that raised it
    onset_t_s: float  # where the alarming CUSUM last left zero (Page's change-time estimate)
    model: str  # "force" or "moment"


class InnovationMonitor:
    """The CUSUMs of every process output against one posterior (`compare_with`), fed block rows."""

    def __init__(self, test: SequentialTest = SequentialTest()):
        self.test = test
        self._reference: list[tuple[np.ndarray, np.ndarray, np.ndarray]] | None = None
        self.alarm: Alarm | None = None
        self._g: list[np.ndarray] = []
        self._since: list[np.ndarray] = []

    def compare_with(self, c: np.ndarray, c_cov: np.ndarray, m: np.ndarray, m_cov: np.ndarray, noise) -> None:
        """The posterior the next blocks are compared with: coefficients, covariances and the noise
        variance per unit scale of each process (state, accel, moment: the diagonal of S^-1). The
        CUSUMs carry on (a slow ramp accumulates over several updates of a long window)."""
        if self._reference is None:
            self.restart(len(noise[0]), len(noise[1]), len(noise[2]))
        self._reference = [(c, c_cov, noise[0]), (c, c_cov, noise[1]), (m, m_cov, noise[2])]

    def restart(self, *outputs: int) -> None:
        """Zero the CUSUMs (outputs per process) and clear any alarm: after the alarm was handled."""
        self._g = [np.zeros((2, d)) for d in outputs]
        self._since = [np.full((2, d), np.nan) for d in outputs]
        self.alarm = None

    def pause(self) -> None:
        """No posterior to compare with (a window too short to predict from): no test until the next
        compare_with, which starts from zero."""
        self._reference = None
        self.alarm = None

    def push(self, t_end: np.ndarray, rows: tuple) -> None:
        """Blocks of BlockStats (t_end, rows); raises `alarm` at the first block that crosses h."""
        if self._reference is None or self.alarm is not None or t_end.size == 0:
            return
        k, h = self.test.drift, self.test.threshold
        z = [_innovations(r, ref) for r, ref in zip(rows, self._reference)]
        for b in range(t_end.size):
            for p, (g, since) in enumerate(zip(self._g, self._since)):
                zb = z[p][b]
                fresh = g == 0.0
                g[0] = np.maximum(0.0, g[0] + zb - k)
                g[1] = np.maximum(0.0, g[1] - zb - k)
                started = fresh & (g > 0.0)
                since[started] = t_end[b - 1] if b > 0 else t_end[b] - _block_length(t_end)
                if np.any(g > h):
                    side, out = np.argwhere(g > h)[0]
                    self.alarm = Alarm(float(t_end[b]), float(since[side, out]), PROCESS_MODELS[p])
                    return


def _block_length(t_end: np.ndarray) -> float:
    return float(t_end[1] - t_end[0]) if t_end.size > 1 else 0.05


def _innovations(rows: tuple, reference: tuple) -> np.ndarray:
    """z (B, d) of the blocks' rows y (B, d), H (B, d, P), scale (B,) against (theta, C, noise)."""
    y, H, scale = rows
    theta, cov, noise = reference
    e = y - H @ theta
    var = scale[:, None] * noise[None, :] + np.einsum("bip,pq,biq->bi", H, cov, H)
    return e / np.sqrt(var)


@dataclass(frozen=True)
class SampleTest:
    # one sample's normalised accelerometer innovation; on the product configuration the largest
    # |z| over 6 minutes of nominal RCAM flight (3 seeds) was 4.2-4.4, over 2 minutes of JSBSim's 737
    # 3.8; an icing step's first sample 16.5, a +5 m/s airspeed bias's 10 (tests/core/test_ident_change.py)
    threshold: float = 8.0
    hold_s: float = 0.5  # the alarm holds this long after its last sample (the block test takes over)

    def __post_init__(self):
        if self.threshold <= 0.0 or self.hold_s < 0.0:
            raise ValueError(f"threshold = {self.threshold:g} must be positive and hold_s = {self.hold_s:g} >= 0")


class SampleScreen:
    """The accelerometer process (eq. 11-13) of every sample against the latest posterior, where the
    samples are made (the simulator's thread, before the next frame is computed).

    The block test above needs a whole 0.05 s block and the identification thread's next screen
    (up to 0.05 s of wall time, 0.1 s of simulated time at 2x): one or two frames after an abrupt
    change still show the old aircraft's envelope as `ok`. An abrupt change of the aerodynamics
    moves the measured force coefficients of the very next sample by many sigma (the accelerometer
    noise is 0.03 m/s^2), so a single sample with |z| above `threshold`, z = (x_a - A c) /
    sqrt(s_a + A C A^T) (the block test's innovation for a block of one sample), flags the frame.
    Only the frame: the identification's own tests still decide whether and where the window
    restarts."""

    def __init__(self, params, test: SampleTest = SampleTest()):
        self.params, self.test = params, test
        self._reference: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self.alarm_t_s = -np.inf

    def compare_with(self, c: np.ndarray, c_cov: np.ndarray, accel_noise: np.ndarray) -> None:
        """The posterior the next samples are compared with (accel_noise: diag(S_a^-1))."""
        self._reference = (np.asarray(c, float), np.asarray(c_cov, float), np.asarray(accel_noise, float))

    def pause(self) -> None:
        """No posterior to compare with (no result yet, a short window, or adapting already)."""
        self._reference = None

    def innovations(self, rows: np.ndarray) -> np.ndarray:
        """z (n, 2) of sample rows (n, len(SAMPLE_FIELDS)); NaN where a sample is incomplete."""
        from core.identification.processes import accelerometer_rows

        assert self._reference is not None
        with np.errstate(all="ignore"):
            y, A = accelerometer_rows(self.params, rows)
            return _innovations((y, A, np.ones(rows.shape[0])), self._reference)  # blocks of one sample

    def push(self, rows: np.ndarray) -> None:
        """Screen sample rows (n, len(SAMPLE_FIELDS)); an alarm holds from its last alarming sample."""
        if self._reference is None or rows.shape[0] == 0:
            return
        hits = np.flatnonzero(np.nan_to_num(np.abs(self.innovations(rows)), nan=0.0).max(axis=1) > self.test.threshold)
        if hits.size:
            self.alarm_t_s = float(rows[hits[-1], 0])

    def alarmed(self, t_s: float) -> bool:
        return t_s - self.alarm_t_s <= self.test.hold_s
