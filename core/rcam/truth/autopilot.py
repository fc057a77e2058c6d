"""Flight control of the truth simulator: an inner loop that tracks alpha / bank / sideslip commands
with the real surfaces and thrust, an outer loop that flies the pilot programme (TAS, flight-path
angle, bank), and the identification excitation (multisines, on by default).

Surfaces and thrust saturate at their physical limits and the integrators stop winding up there;
nothing else is done about it: if a misaligned stabilizer needs more elevator than exists, the
aircraft does what the physics says. Feedback uses the true state (the flight-control computer's
own state estimate is not modelled); feed-forward terms use the nominal database (rcam.toml,
Table 1), not the truth, so the integrators carry the difference.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from core.rcam.parameters import RcamParameters


def schroeder_phases(k: int) -> np.ndarray:
    """Schroeder phases for a flat-spectrum multisine with a low crest factor."""
    i = np.arange(1, k + 1)
    return -np.pi * i * (i - 1) / k


@dataclass(frozen=True)
class Multisine:
    amplitude: float                  # per component
    frequencies_hz: tuple[float, ...]

    def __post_init__(self):
        object.__setattr__(self, "_phases", tuple(schroeder_phases(len(self.frequencies_hz)).tolist()))

    def __call__(self, t_s: float) -> float:
        w = 2.0 * math.pi * t_s
        total = 0.0
        for f, ph in zip(self.frequencies_hz, self._phases):
            total += math.sin(w * f + ph)
        return self.amplitude * total


@dataclass(frozen=True)
class Excitation:
    alpha: Multisine
    elevator: Multisine
    thrust: Multisine

    @classmethod
    def from_config(cls, cfg: dict) -> "Excitation":
        return cls(alpha=Multisine(math.radians(cfg["alpha_amplitude_deg"]), tuple(cfg["alpha_frequencies_hz"])),
                   elevator=Multisine(math.radians(cfg["elevator_amplitude_deg"]), tuple(cfg["elevator_frequencies_hz"])),
                   thrust=Multisine(cfg["thrust_amplitude_N"], tuple(cfg["thrust_frequencies_hz"])))


@dataclass
class PilotCommands:
    tas_mps: float
    gamma_rad: float
    phi_rad: float = 0.0
    beta_rad: float = 0.0
    excitation: bool = True

    def apply_event(self, ev) -> None:
        if ev.tas_mps is not None:
            self.tas_mps = ev.tas_mps
        if ev.gamma_deg is not None:
            self.gamma_rad = math.radians(ev.gamma_deg)
        if ev.phi_deg is not None:
            self.phi_rad = math.radians(ev.phi_deg)
        if ev.excitation is not None:
            self.excitation = ev.excitation


@dataclass(frozen=True)
class ControlLimits:
    aileron: tuple[float, float]
    elevator: tuple[float, float]
    rudder: tuple[float, float]
    thrust_min: float
    thrust_max: float          # already scaled by the available fraction


@dataclass(slots=True)
class FlightState:
    """What the flight-control computer reads (SI)."""
    tas_mps: float
    alpha_rad: float
    beta_rad: float
    phi_rad: float
    theta_rad: float
    gamma_rad: float
    p_radps: float
    q_radps: float
    r_radps: float
    rho: float


def _clip(x: float, lo: float, hi: float) -> tuple[float, bool]:
    y = min(max(x, lo), hi)
    return y, y != x


class Autopilot:
    def __init__(self, params: RcamParameters, gains: dict, excitation: Excitation):
        self.p = params
        self.k = gains
        self.excitation = excitation
        self.alpha_limits = (math.radians(gains["alpha_command_min_deg"]), math.radians(gains["alpha_command_max_deg"]))
        Cma, Cmde = params.m[1], params.m[3]
        self.elevator_per_alpha = -Cma / Cmde       # nominal-database feed-forward (Table 1)
        self.i_elevator = self.i_gamma = self.i_thrust = self.i_aileron = self.i_rudder = 0.0

    # nominal-database feed-forward of the outer loop (eq. 9 trimmed with Table 1)
    def _alpha_ff(self, s: FlightState, cmd: PilotCommands) -> float:
        qS = 0.5 * s.rho * s.tas_mps**2 * self.p.S
        cl = self.p.weight * math.cos(cmd.gamma_rad) / (qS * math.cos(cmd.phi_rad))
        return (cl - self.p.c[3]) / self.p.c[4]

    def _thrust_ff(self, s: FlightState, cmd: PilotCommands, alpha: float) -> float:
        qS = 0.5 * s.rho * s.tas_mps**2 * self.p.S
        c = self.p.c
        return qS * (c[0] + c[1] * alpha + c[2] * alpha**2) + self.p.weight * math.sin(cmd.gamma_rad)

    def initialise(self, s: FlightState, cmd: PilotCommands, controls: np.ndarray) -> None:
        """Set the integrators so that the trimmed state (controls = [aileron, elevator, rudder,
        thrust]) is the loops' equilibrium."""
        self.i_gamma = s.alpha_rad - self._alpha_ff(s, cmd)
        self.i_elevator = controls[1] - self.elevator_per_alpha * s.alpha_rad
        self.i_thrust = controls[3] - self._thrust_ff(s, cmd, s.alpha_rad)
        self.i_aileron, self.i_rudder = controls[0], controls[2]

    def control(self, t_s: float, dt: float, s: FlightState, cmd: PilotCommands,
                lim: ControlLimits) -> np.ndarray:
        """[aileron, elevator, rudder, thrust_N] for this step."""
        k = self.k
        exc = cmd.excitation
        # outer loop: flight path -> alpha command, speed -> thrust
        e_gamma = cmd.gamma_rad - s.gamma_rad
        alpha_cmd = self._alpha_ff(s, cmd) + k["gamma_gain"] * e_gamma + self.i_gamma
        alpha_cmd, alpha_sat = _clip(alpha_cmd, *self.alpha_limits)
        if not alpha_sat:
            self.i_gamma += k["gamma_integral"] * e_gamma * dt
        if exc:
            alpha_cmd += self.excitation.alpha(t_s)
        e_v = cmd.tas_mps - s.tas_mps
        thrust = (self._thrust_ff(s, cmd, alpha_cmd) + k["speed_gain"] * self.p.mass * e_v + self.i_thrust
                  + (self.excitation.thrust(t_s) if exc else 0.0))
        thrust, thrust_sat = _clip(thrust, lim.thrust_min, lim.thrust_max)
        if not thrust_sat:
            self.i_thrust += k["speed_integral"] * self.p.mass * e_v * dt
        # inner loop: alpha by elevator (positive = nose down), with pitch-rate damping
        e_alpha = alpha_cmd - s.alpha_rad
        elevator = (self.i_elevator + self.elevator_per_alpha * alpha_cmd - k["alpha_gain"] * e_alpha
                    + k["pitch_rate_gain"] * s.q_radps + (self.excitation.elevator(t_s) if exc else 0.0))
        elevator, elev_sat = _clip(elevator, *lim.elevator)
        if not elev_sat:
            self.i_elevator -= k["alpha_integral"] * e_alpha * dt
        # bank by aileron (positive aileron rolls left, Cl_da < 0), sideslip and yaw damping by rudder
        e_phi = s.phi_rad - cmd.phi_rad
        aileron, ail_sat = _clip(self.i_aileron + k["bank_gain"] * e_phi + k["roll_rate_gain"] * s.p_radps,
                                 *lim.aileron)
        if not ail_sat:
            self.i_aileron += k["bank_integral"] * e_phi * dt
        r_turn = self.p.g * math.sin(s.phi_rad) * math.cos(s.theta_rad) / s.tas_mps
        e_beta = cmd.beta_rad - s.beta_rad
        rudder, rud_sat = _clip(self.i_rudder + k["sideslip_gain"] * e_beta
                                + k["yaw_rate_gain"] * (s.r_radps - r_turn), *lim.rudder)
        if not rud_sat:
            self.i_rudder += k["sideslip_integral"] * e_beta * dt
        return np.array([aileron, elevator, rudder, thrust])
