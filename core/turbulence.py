"""Dryden turbulence (MIL-F-8785C form): gust velocities in body axes for the truth simulator.

Longitudinal gust: first-order shaping filter  H_u(s) = sigma sqrt(2 tau_u) / (1 + tau_u s);
lateral and vertical: H(s) = sigma sqrt(tau) (1 + sqrt(3) tau s) / (1 + tau s)^2, with tau = L / V.
Driven by unit-intensity white noise, each filter's output variance is sigma^2 (closed forms:
(1/2pi) int |H|^2 dw = sigma^2 for both), so `intensity_mps` is the rms gust velocity.
The filters are integrated with Euler-Maruyama at the simulator step (dt << tau, ~0.01 s vs seconds).
Only translational gusts are modelled (no gust rotation rates).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass
class DrydenTurbulence:
    intensity_mps: float = 0.0
    scale_length_m: float = 533.0
    vertical_scale_ratio: float = 0.5
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0), repr=False)
    _state: np.ndarray = field(default_factory=lambda: np.zeros(5), repr=False)  # u, (v, v'), (w, w')

    def set(self, intensity_mps: float, scale_length_m: float) -> None:
        self.intensity_mps, self.scale_length_m = float(intensity_mps), float(scale_length_m)
        if self.intensity_mps == 0.0:
            self._state[:] = 0.0

    def step(self, dt: float, airspeed_mps: float) -> np.ndarray:
        """Advance the filters by dt and return the gust (u, v, w) in body axes [m/s]."""
        if self.intensity_mps == 0.0:
            return np.zeros(3)
        V = max(airspeed_mps, 1.0)
        tau_u = self.scale_length_m / V
        tau_v = tau_u
        tau_w = self.vertical_scale_ratio * self.scale_length_m / V
        w = self.rng.standard_normal(3) / math.sqrt(dt)
        s = self._state
        s[0] += dt * (w[0] - s[0]) / tau_u
        for i, tau, wi in ((1, tau_v, w[1]), (3, tau_w, w[2])):
            z, zd = s[i], s[i + 1]
            s[i] = z + dt * zd
            s[i + 1] = zd + dt * (wi - z - 2.0 * tau * zd) / tau**2
        sig = self.intensity_mps
        return np.array(
            [
                sig * math.sqrt(2.0 * tau_u) * s[0],
                sig * math.sqrt(tau_v) * (s[1] + math.sqrt(3.0) * tau_v * s[2]),
                sig * math.sqrt(tau_w) * (s[3] + math.sqrt(3.0) * tau_w * s[4]),
            ]
        )
