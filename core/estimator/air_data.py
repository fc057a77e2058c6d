"""The sensed state: what an air-data / attitude computer shows from the sensor samples.

In `identified` mode the frame's `state` is this, not the simulator's truth (issue 15, "Sensed state
on the PFD"), so that a sensor fault (core.sensors: bias, noise, dropout) reaches the tapes and the
bands are placed against the sensed V, gamma and phi, as in a cockpit.

Each channel is a first-order low-pass x <- x + dt / (tau + dt) (z - x) with the time constant
below: long enough to cut the white noise of core/data/rcam_6dof.toml [sensors] by a factor
sqrt(dt / (2 tau)) (100 Hz: 0.5 m/s airspeed noise -> 0.08 m/s at tau = 0.2 s), short enough to
follow a manoeuvre (lag tau). Through a dropout (NaN samples) a channel holds its last value and is
reported in `held`. Vertical speed is V sin(gamma) of the filtered airspeed (less its estimated bias, below) and GPS
flight path.

The computer also monitors its air data as a cockpit's does (issue 15: no `ok` frame while the
envelope is optimistic): an airspeed sample that leaves its filtered value by more than
`airspeed_step_mps` is a step no airframe flies (at 100 Hz it would take some 300 m/s^2), so the
airspeed is suspect from that sample on, and a held channel is suspect while it is held (`alerts`:
the frame's degraded reasons). Because the true airspeed cannot step, the step's size is the
sensor's fault. The computer follows the airspeed inertially too, V-dot = f_x,wind - g sin(gamma)
(the accelerometers' specific force along the air velocity, whose direction alpha and beta give), so
the reading minus the inertial speed moves only with the sensor's error (and the wind's, which is
steady here): its mean over `step_window_s` after the step minus its mean over as long before it,
each without the samples more than the threshold from its median (a spike is no bias), is the
estimated bias, `airspeed_bias_mps` (0.5 s at 100 Hz: 0.1 m/s of the 0.5 m/s noise; without the
inertial term an aircraft accelerating at 0.4 m/s^2, as the autopilot does after the step, adds
0.2 m/s to it). From then on the airspeed the identification and the envelope
use is the reading minus that bias (`update` releases each sample corrected, holding the samples of
an open step window until its size is known), the state keeps the reading (the pointer shows what
the sensor says) with the bias beside it, so that core.estimator.pipeline places the bands at the
reading the aircraft's true limits will show, and the frame stays degraded, naming the bias, for as
long as it lasts. A step whose means differ by less than half the threshold was a spike: the
alert is held `suspect_hold_s` after it and nothing is corrected.

In identified mode the truth's autopilot reads the same computer (`autopilot_state`, wired by the
server as `Simulator.autopilot_input`): an airspeed bias makes it fly the wrong speed, as in a
cockpit, and the truth stays in `truth_state` for evaluation. The body rates come from the gyros
with a short filter (0.02 s: the pitch-rate damper must not see a lag).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, replace

import numpy as np

from core.atmosphere import density_fast
from core.estimator.pipeline import FlightState
from core.sensors import CHANNEL_FIELDS, SAMPLE_FIELDS

_INDEX = {f: i for i, f in enumerate(SAMPLE_FIELDS)}
_AIRSPEED = _INDEX["tas_mps"]
_INERTIAL = np.array([_INDEX[f] for f in ("ax_mps2", "ay_mps2", "az_mps2", "alpha_rad", "beta_rad", "gamma_rad")])
AIRSPEED_SUSPECT = "airspeed suspect: a step no airframe flies"
SENSORS_HELD = "sensor dropout, last value held"


@dataclass(frozen=True)
class AirDataSettings:
    """Low-pass time constants per sensor channel, s."""

    # 6 sigma of the airspeed noise (core/data/rcam_6dof.toml [sensors]: 0.5 m/s per sample), so a
    # false alarm is a 1e-9 event per sample; a +5 m/s bias step (scenarios/airspeed_bias.toml) trips
    # it in its first sample
    airspeed_step_mps: float = 3.0
    suspect_hold_s: float = 1.0  # a spike's alert outlasts it by this long (the identification's screen takes over)
    step_window_s: float = 0.5  # raw samples either side of a step whose means size it (module docstring)
    g_mps2: float = 9.80665  # standard gravity, for the inertial airspeed
    tau_s: dict[str, float] = field(
        default_factory=lambda: {
            "airspeed": 0.2,
            "alpha": 0.1,
            "beta": 0.1,
            "attitude": 0.05,
            "gps": 0.2,
            "baro": 0.5,
            "gyro": 0.02,
        }
    )


def _level(readings, spread: float) -> float:
    """The mean of the readings within `spread` of their median: a spike does not move it."""
    z = np.asarray(readings, dtype=float)
    return float(z[np.abs(z - np.median(z)) <= spread].mean())


@dataclass
class _Step:
    """An airspeed step being sized: when it came, the level of the reading minus the inertial speed
    before it, and that difference's samples since."""

    t_s: float
    before_mps: float
    after: list[float]

    def size_mps(self, spread: float) -> float:
        return _level(self.after, spread) - self.before_mps if self.after else 0.0


class AirData:
    """Filtered sensor values; `update` once per sample, `state` for the frame."""

    def __init__(self, settings: AirDataSettings = AirDataSettings()):
        self.settings = settings
        self._cols = {ch: np.array([_INDEX[f] for f in CHANNEL_FIELDS[ch]]) for ch in settings.tau_s}
        self._x = np.full(len(SAMPLE_FIELDS), np.nan)
        self._t_s: float | None = None
        self.held: tuple[str, ...] = ()
        self._airspeed_step_t_s = -math.inf
        self._inertial_mps = 0.0  # the integral of V-dot from the accelerometers (module docstring)
        self._recent: deque[tuple[float, float]] = deque()  # (t, reading - inertial) over the last step window
        self._step: _Step | None = None
        self._unreleased: list[np.ndarray] = []  # samples of the open step window
        self.bias_mps = 0.0  # the sized airspeed bias (module docstring)
        self.bias_since_s: float | None = None

    @property
    def airspeed_bias_mps(self) -> float:
        """The estimated airspeed bias, the open step's provisional size included."""
        step = self._step
        return self.bias_mps + (0.0 if step is None else step.size_mps(self.settings.airspeed_step_mps))

    def update(self, sample: np.ndarray) -> list[np.ndarray]:
        """One sensor sample (SAMPLE_FIELDS order, NaN where a channel is dropped out). Returns the
        samples whose airspeed correction is now known, corrected (the identification's data): this
        one, or none while a step is being sized and then all of its window's at once."""
        t = float(sample[0])
        dt = 0.0 if self._t_s is None else max(t - self._t_s, 0.0)
        self._t_s = t
        self._inertial_mps += dt * self._airspeed_rate(sample)
        self._size_airspeed_steps(t, sample[_AIRSPEED], sample[_AIRSPEED] - self._inertial_mps)
        self._filter(sample, dt)
        self._unreleased.append(sample)
        if self._step is not None:
            return []
        released = [self._corrected(s) for s in self._unreleased]
        self._unreleased = []
        return released

    def _corrected(self, sample: np.ndarray) -> np.ndarray:
        if self.bias_mps == 0.0:
            return sample
        out = sample.copy()
        out[_AIRSPEED] -= self.bias_mps
        return out

    def _airspeed_rate(self, sample: np.ndarray) -> float:
        """V-dot = f_x,wind - g sin(gamma) of one sample; 0 while a channel it needs is dropped out."""
        ax, ay, az, alpha, beta, gamma = sample[_INERTIAL]
        rate = (
            math.cos(alpha) * math.cos(beta) * ax
            + math.sin(beta) * ay
            + math.sin(alpha) * math.cos(beta) * az
            - self.settings.g_mps2 * math.sin(gamma)
        )
        return 0.0 if math.isnan(rate) else rate

    def _size_airspeed_steps(self, t: float, z: float, residual: float) -> None:
        """The step test on the reading `z`, the sizing on the reading minus the inertial speed."""
        window, threshold = self.settings.step_window_s, self.settings.airspeed_step_mps
        if self._step is not None:
            if not math.isnan(residual):
                self._step.after.append(residual)
            if t - self._step.t_s >= window - 1e-9:  # float sums of the sample period
                size = self._step.size_mps(threshold)
                if abs(size) >= threshold / 2:
                    # a bias smaller than half the threshold no step test finds: what is left is noise
                    self.bias_mps = self.bias_mps + size if abs(self.bias_mps + size) >= threshold / 2 else 0.0
                    self.bias_since_s = self._step.t_s if self.bias_mps else None
                self._step = None
        elif abs(z - self._x[_AIRSPEED]) > threshold:  # False while either is NaN
            self._airspeed_step_t_s = t
            before = [v for _, v in self._recent]
            level = _level(before, threshold) if before else float(self._x[_AIRSPEED]) - self._inertial_mps
            self._step = _Step(t, level, [residual])
        if not math.isnan(residual):
            self._recent.append((t, residual))
        while self._recent and self._recent[0][0] <= t - window:
            self._recent.popleft()

    def _filter(self, sample: np.ndarray, dt: float) -> None:
        held = []
        for ch, cols in self._cols.items():
            z = sample[cols]
            if np.isnan(z).any():
                held.append(ch)  # hold the last value through the dropout
                continue
            x = self._x[cols]
            gain = dt / (self.settings.tau_s[ch] + dt)
            self._x[cols] = np.where(np.isnan(x), z, x + gain * (z - x))
        self.held = tuple(held)

    def alerts(self) -> list[str]:
        """Degraded reasons of the air-data monitor (module docstring) at the last sample."""
        out = []
        if self.bias_mps:
            out.append(
                f"{AIRSPEED_SUSPECT}: it reads {self.bias_mps:+.1f} m/s off since {self.bias_since_s:.1f} s, "
                "the limits are placed against the reading"
            )
        elif self._t_s is not None and (
            self._step is not None or self._t_s - self._airspeed_step_t_s <= self.settings.suspect_hold_s
        ):
            out.append(AIRSPEED_SUSPECT)
        if self.held:
            out.append(f"{SENSORS_HELD}: {', '.join(self.held)}")
        return out

    @property
    def ready(self) -> bool:
        """Every channel the state needs has had a sample."""
        return not any(np.isnan(self._x[cols]).any() for cols in self._cols.values())

    def value(self, name: str) -> float:
        return float(self._x[_INDEX[name]])

    def state(self, truth) -> FlightState:
        """The sensed state; the autopilot's modes and the ground contact come from `truth`
        (core.rcam.truth.simulator.TruthState): they are no sensor's."""
        v, gamma, bias = self.value("tas_mps"), self.value("gamma_rad"), self.airspeed_bias_mps
        return FlightState(
            tas_mps=v,
            altitude_m=self.value("altitude_m"),
            gamma_rad=gamma,
            phi_rad=self.value("phi_rad"),
            beta_rad=self.value("beta_rad"),
            theta_rad=self.value("theta_rad"),
            alpha_rad=self.value("alpha_rad"),
            vs_mps=(v - bias) * math.sin(gamma),
            psi_rad=self.value("psi_rad"),
            ground_contact=truth.ground_contact,
            modes=truth.modes,
            held=self.held,
            airspeed_bias_mps=bias,
            r_radps=self.value("r_radps"),
        )

    def autopilot_state(self, truth):
        """The autopilot's input (core.rcam.truth.autopilot.FlightState) from the filtered sensors:
        `truth` (the same type, from the simulator) until every channel has had a sample; the
        density is the ISA one of the baro altitude, as an air-data computer derives it."""
        if not self.ready:
            return truth
        alt = self.value("altitude_m")
        return replace(
            truth,
            **{f: self.value(f) for f in _AUTOPILOT_FIELDS},
            altitude_m=alt,
            rho=float(density_fast(alt)),
        )


# what the autopilot reads from the sensors besides the altitude (air-data, attitude, gyro, GPS)
_AUTOPILOT_FIELDS = (
    "tas_mps",
    "alpha_rad",
    "beta_rad",
    "phi_rad",
    "theta_rad",
    "gamma_rad",
    "p_radps",
    "q_radps",
    "r_radps",
)
