"""Simulated sensor package: air data, accelerometers, rate gyros, attitude, GPS flight path, baro
altitude, plus the known inputs (thrust, elevator, stabilizer) the identification needs.

Each channel adds white Gaussian noise (defaults in core/data/rcam_6dof.toml [sensors]) and a bias.
`sensor` scenario events scale the noise, set the bias (in the channel's SI unit, added to every
component of the channel) and drop the channel out for a while (its values are NaN meanwhile).
The field names are the sensor-log CSV columns (README.md, section Sensor logs).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

NOISE_BLOCK = 1024  # samples of sensor noise drawn per generator call

SAMPLE_FIELDS = (
    "t_s",
    "tas_mps",
    "alpha_rad",
    "beta_rad",
    "ax_mps2",
    "ay_mps2",
    "az_mps2",
    "p_radps",
    "q_radps",
    "r_radps",
    "phi_rad",
    "theta_rad",
    "psi_rad",
    "gamma_rad",
    "altitude_m",
    "thrust_N",
    "elevator_rad",
    "i_h_rad",
)

# sensor channel -> the sample fields it produces
CHANNEL_FIELDS = {
    "airspeed": ("tas_mps",),
    "alpha": ("alpha_rad",),
    "beta": ("beta_rad",),
    "accel": ("ax_mps2", "ay_mps2", "az_mps2"),
    "gyro": ("p_radps", "q_radps", "r_radps"),
    "attitude": ("phi_rad", "theta_rad", "psi_rad"),
    "gps": ("gamma_rad",),
    "baro": ("altitude_m",),
}
# default 1-sigma noise: rcam_6dof.toml key and the factor to SI
_NOISE_KEYS = {
    "airspeed": ("airspeed_mps", 1.0),
    "alpha": ("alpha_deg", math.pi / 180),
    "beta": ("beta_deg", math.pi / 180),
    "accel": ("accel_mps2", 1.0),
    "gyro": ("gyro_degps", math.pi / 180),
    "attitude": ("attitude_deg", math.pi / 180),
    "gps": ("gps_gamma_deg", math.pi / 180),
    "baro": ("baro_altitude_m", 1.0),
}


@dataclass(frozen=True)
class SensorSample:
    t_s: float
    tas_mps: float
    alpha_rad: float
    beta_rad: float
    ax_mps2: float  # specific force, body x (forward)
    ay_mps2: float  # body y (right)
    az_mps2: float  # body z (down); about -g in level flight
    p_radps: float
    q_radps: float
    r_radps: float
    phi_rad: float
    theta_rad: float
    psi_rad: float
    gamma_rad: float  # inertial flight-path angle (GPS)
    altitude_m: float
    thrust_N: float  # total engine thrust (engine model), a known input
    elevator_rad: float  # surface position, positive trailing edge down
    i_h_rad: float  # stabilizer position

    def as_array(self) -> np.ndarray:
        return np.array([getattr(self, f) for f in SAMPLE_FIELDS])

    @classmethod
    def from_array(cls, a) -> SensorSample:
        return cls(*map(float, a))


assert tuple(f.name for f in fields(SensorSample)) == SAMPLE_FIELDS


def default_noise(config: dict) -> dict[str, float]:
    """Channel -> 1-sigma noise in SI from the [sensors] table of rcam_6dof.toml."""
    return {ch: config[key] * factor for ch, (key, factor) in _NOISE_KEYS.items()}


class SensorSuite:
    """Noise, bias and dropout state of every channel; `measure` turns truth values into a sample."""

    def __init__(self, config: dict, rng: np.random.Generator):
        self.rng = rng
        self.base_noise = default_noise(config)
        self.noise_scale = {ch: 1.0 for ch in CHANNEL_FIELDS}
        self.bias = {ch: 0.0 for ch in CHANNEL_FIELDS}
        self.dropout_until = {ch: -math.inf for ch in CHANNEL_FIELDS}
        index = {f: i for i, f in enumerate(SAMPLE_FIELDS)}
        self._columns = {ch: np.array([index[f] for f in fs]) for ch, fs in CHANNEL_FIELDS.items()}
        self._noise, self._noise_row = np.empty((0, 0)), 0
        self._refresh()

    def _refresh(self) -> None:
        """Per-field noise, bias and dropout-end vectors (fields of no channel: exact, never dropped)."""
        n = len(SAMPLE_FIELDS)
        self._sigma, self._bias, self._until = np.zeros(n), np.zeros(n), np.full(n, -math.inf)
        for ch, cols in self._columns.items():
            self._sigma[cols] = self.base_noise[ch] * self.noise_scale[ch]
            self._bias[cols] = self.bias[ch]
            self._until[cols] = self.dropout_until[ch]
        self._until_max = float(self._until.max())

    def apply_event(self, ev, t_s: float) -> None:
        if ev.noise_scale is not None:
            self.noise_scale[ev.channel] = ev.noise_scale
        if ev.bias is not None:
            self.bias[ev.channel] = ev.bias
        if ev.dropout_s is not None:
            self.dropout_until[ev.channel] = t_s + ev.dropout_s
        self._refresh()

    def dropped(self, t_s: float) -> list[str]:
        return [ch for ch, until in self.dropout_until.items() if t_s < until]

    def _next_noise(self, size: int) -> np.ndarray:
        """The next `size` standard normals of the stream, drawn NOISE_BLOCK samples at a time (the
        generator fills row after row, so the numbers are those of one draw per sample; one call
        per sample cost more than the rest of `measure`)."""
        if self._noise_row == len(self._noise) or self._noise.shape[1] != size:
            self._noise, self._noise_row = self.rng.standard_normal((NOISE_BLOCK, size)), 0
        self._noise_row += 1
        return self._noise[self._noise_row - 1]

    def measure(self, truth: np.ndarray) -> np.ndarray:
        """Truth values in SAMPLE_FIELDS order -> measured values (same order), NaN where dropped."""
        out = truth + self._bias + self._sigma * self._next_noise(truth.size)
        if truth[0] < self._until_max:
            out[truth[0] < self._until] = np.nan
        return out
