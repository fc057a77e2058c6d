"""The sensed state: what an air-data / attitude computer shows from the sensor samples.

In `identified` mode the frame's `state` is this, not the simulator's truth (issue 15, "Sensed state
on the PFD"), so that a sensor fault (core.sensors: bias, noise, dropout) reaches the tapes and the
bands are placed against the sensed V, gamma and phi, as in a cockpit.

Each channel is a first-order low-pass x <- x + dt / (tau + dt) (z - x) with the time constant
below: long enough to cut the white noise of core/data/rcam_6dof.toml [sensors] by a factor
sqrt(dt / (2 tau)) (100 Hz: 0.5 m/s airspeed noise -> 0.08 m/s at tau = 0.2 s), short enough to
follow a manoeuvre (lag tau). Through a dropout (NaN samples) a channel holds its last value and is
reported in `held`. Vertical speed is V sin(gamma) of the filtered airspeed and GPS flight path.

The computer also monitors its air data as a cockpit's does (issue 15: no `ok` frame while the
envelope is optimistic): an airspeed sample that leaves its filtered value by more than
`airspeed_step_mps` is a step no airframe flies (at 100 Hz it would take some 300 m/s^2), so the
airspeed is suspect from that sample on for `suspect_hold_s`, and a held channel is suspect while it
is held (`alerts`: the frame's degraded reasons). The identification's own tests (core.identification
.monitor) then see the fault in the force fit within a few blocks and take over.

In identified mode the truth's autopilot reads the same computer (`autopilot_state`, wired by the
server as `Simulator.autopilot_input`): an airspeed bias makes it fly the wrong speed, as in a
cockpit, and the truth stays in `truth_state` for evaluation. The body rates come from the gyros
with a short filter (0.02 s: the pitch-rate damper must not see a lag).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from core.atmosphere import density_fast
from core.estimator.pipeline import FlightState
from core.sensors import CHANNEL_FIELDS, SAMPLE_FIELDS

_INDEX = {f: i for i, f in enumerate(SAMPLE_FIELDS)}
_AIRSPEED = _INDEX["tas_mps"]
AIRSPEED_SUSPECT = "airspeed suspect: a step no airframe flies"
SENSORS_HELD = "sensor dropout, last value held"


@dataclass(frozen=True)
class AirDataSettings:
    """Low-pass time constants per sensor channel, s."""

    # 6 sigma of the airspeed noise (core/data/rcam_6dof.toml [sensors]: 0.5 m/s per sample), so a
    # false alarm is a 1e-9 event per sample; a +5 m/s bias step (scenarios/airspeed_bias.toml) trips
    # it in its first sample
    airspeed_step_mps: float = 3.0
    suspect_hold_s: float = 1.0  # the alert outlasts the step by this long (the identification's screen takes over)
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


class AirData:
    """Filtered sensor values; `update` once per sample, `state` for the frame."""

    def __init__(self, settings: AirDataSettings = AirDataSettings()):
        self.settings = settings
        self._cols = {ch: np.array([_INDEX[f] for f in CHANNEL_FIELDS[ch]]) for ch in settings.tau_s}
        self._x = np.full(len(SAMPLE_FIELDS), np.nan)
        self._t_s: float | None = None
        self.held: tuple[str, ...] = ()
        self._airspeed_step_t_s = -math.inf

    def update(self, sample: np.ndarray) -> None:
        """One sensor sample (SAMPLE_FIELDS order, NaN where a channel is dropped out)."""
        t = float(sample[0])
        dt = 0.0 if self._t_s is None else max(t - self._t_s, 0.0)
        self._t_s = t
        z, x = sample[_AIRSPEED], self._x[_AIRSPEED]
        if abs(z - x) > self.settings.airspeed_step_mps:  # False while either is NaN
            self._airspeed_step_t_s = t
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
        if self._t_s is not None and self._t_s - self._airspeed_step_t_s <= self.settings.suspect_hold_s:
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
        v, gamma = self.value("tas_mps"), self.value("gamma_rad")
        return FlightState(
            tas_mps=v,
            altitude_m=self.value("altitude_m"),
            gamma_rad=gamma,
            phi_rad=self.value("phi_rad"),
            beta_rad=self.value("beta_rad"),
            theta_rad=self.value("theta_rad"),
            alpha_rad=self.value("alpha_rad"),
            vs_mps=v * math.sin(gamma),
            psi_rad=self.value("psi_rad"),
            ground_contact=truth.ground_contact,
            modes=truth.modes,
            held=self.held,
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
