"""Flight control of the truth simulator: an inner loop that tracks alpha / bank / sideslip commands
with the real surfaces and thrust, an outer loop that flies the pilot programme as a crew's
autopilot would (speed by thrust; altitude hold `ALT` or a flight-path angle `FPA` by pitch;
bank), and the identification excitation (multisines, on by default) on top.

Altitude hold turns the altitude error into a flight-path command, (h_sel - h) / (V tau_h), capped
at +-`altitude_gamma_max_deg`. The alpha feed-forward is eq. 9's lift with Table 1's coefficients
plus a learned offset: the low-passed angle by which the flown alpha exceeds what the nominal lift
curve needs for the lift actually produced (lift from the flight-path dynamics, m V gamma' =
(L + T sin alpha) cos phi - W cos gamma). A lift loss (icing) is thus taken up in seconds by pitch,
as a crew would, while the excitation, which moves alpha along the lift curve, barely moves the
offset: only the difference between the truth's lift slope and Table 1's feeds it back. The alpha
command stays `alpha_protection_margin_deg` below the stall angle the crew knows (the condition's
alpha_max, as the stall warning is set); while it sits there the speed target is raised to the speed
at which that angle carries the weight, as a crew accelerates rather than sinks when the wing
cannot hold the altitude at the selected speed.

Surfaces and thrust saturate at their physical limits and the integrators stop winding up there;
nothing else is done about it: if a misaligned stabilizer needs more elevator than exists, the
aircraft does what the physics says. Feedback uses the true state (the flight-control computer's
own state estimate is not modelled); feed-forward terms use the nominal database (rcam.toml,
Table 1), not the truth, so the integrators carry the difference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from core.rcam.parameters import RcamParameters


def schroeder_phases(k: int) -> np.ndarray:
    """Schroeder phases for a flat-spectrum multisine with a low crest factor."""
    i = np.arange(1, k + 1)
    return -np.pi * i * (i - 1) / k


@dataclass(frozen=True)
class Multisine:
    amplitude: float  # per component
    frequencies_hz: tuple[float, ...]

    def __post_init__(self):
        object.__setattr__(self, "_phases", tuple(schroeder_phases(len(self.frequencies_hz)).tolist()))

    def __call__(self, t_s: float) -> float:
        w = 2.0 * math.pi * t_s
        total = 0.0
        for f, ph in zip(self.frequencies_hz, self._phases, strict=True):
            total += math.sin(w * f + ph)
        return self.amplitude * total

    def peak(self) -> float:
        """Largest |value| over one period of the lowest frequency (sampled at 200 points per period
        of the highest: within 0.02 % of the true peak)."""
        f_lo, f_hi = min(self.frequencies_hz), max(self.frequencies_hz)
        t = np.linspace(0.0, 1.0 / f_lo, int(200 * f_hi / f_lo) + 1)
        w = 2.0 * np.pi * np.outer(t, self.frequencies_hz) + np.array(self._phases)
        return float(self.amplitude * np.abs(np.sin(w).sum(axis=1)).max())


@dataclass(frozen=True)
class Excitation:
    alpha: Multisine
    elevator: Multisine
    thrust: Multisine

    @classmethod
    def from_config(cls, cfg: dict) -> Excitation:
        return cls(
            alpha=Multisine(math.radians(cfg["alpha_amplitude_deg"]), tuple(cfg["alpha_frequencies_hz"])),
            elevator=Multisine(math.radians(cfg["elevator_amplitude_deg"]), tuple(cfg["elevator_frequencies_hz"])),
            thrust=Multisine(cfg["thrust_amplitude_N"], tuple(cfg["thrust_frequencies_hz"])),
        )


# The flight-mode annunciator's vocabulary (AutopilotModes; the `modes` of the limits frame).
SpeedMode = Literal["SPD", "SPD PROT"]
VerticalMode = Literal["ALT", "FPA"]
LateralMode = Literal["ROLL"]


@dataclass
class PilotCommands:
    tas_mps: float
    gamma_rad: float
    phi_rad: float = 0.0
    beta_rad: float = 0.0
    excitation: bool = True
    altitude_m: float | None = None  # selected altitude, held while set (ALT); None: fly gamma_rad (FPA)

    @property
    def vertical_mode(self) -> VerticalMode:
        return "FPA" if self.altitude_m is None else "ALT"

    def apply_event(self, ev) -> None:
        if ev.tas_mps is not None:
            self.tas_mps = ev.tas_mps
        if ev.gamma_deg is not None:
            self.gamma_rad, self.altitude_m = math.radians(ev.gamma_deg), None
        if ev.altitude_m is not None:
            self.altitude_m = ev.altitude_m
        if ev.phi_deg is not None:
            self.phi_rad = math.radians(ev.phi_deg)
        if ev.excitation is not None:
            self.excitation = ev.excitation


@dataclass(frozen=True)
class AutopilotModes:
    """What the flight-mode annunciator shows of the outer loop: the speed mode (`SPD`: thrust holds
    the selected speed; `SPD PROT`: the alpha protection has raised the speed target above it), the
    vertical mode (`ALT`/`FPA`), the lateral mode (`ROLL`: the commanded bank is held; no heading
    hold is modelled) and the selected altitude (None in FPA)."""

    speed: SpeedMode
    vertical: VerticalMode
    lateral: LateralMode
    selected_altitude_m: float | None


@dataclass(frozen=True)
class ControlLimits:
    aileron: tuple[float, float]
    elevator: tuple[float, float]
    rudder: tuple[float, float]
    thrust_min: float
    thrust_max: float  # already scaled by the available fraction
    alpha_max: float  # stall angle the crew knows (stall-warning setting) [rad]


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
    altitude_m: float


def _clip(x: float, lo: float, hi: float) -> tuple[float, bool]:
    y = min(max(x, lo), hi)
    return y, y != x


class Autopilot:
    def __init__(self, params: RcamParameters, gains: dict, excitation: Excitation):
        self.p = params
        self.k = gains
        self.excitation = excitation
        self.alpha_limits = (math.radians(gains["alpha_command_min_deg"]), math.radians(gains["alpha_command_max_deg"]))
        self.alpha_margin = math.radians(gains["alpha_protection_margin_deg"])
        self.gamma_capture = math.radians(gains["altitude_gamma_max_deg"])
        self.alpha_excitation_peak = excitation.alpha.peak()
        self.protected_tas = 0.0  # speed floor latched by the alpha protection [m/s]
        Cma, Cmde = params.m[1], params.m[3]
        self.elevator_per_alpha = -Cma / Cmde  # nominal-database feed-forward (Table 1)
        self.i_elevator = self.i_gamma = self.i_thrust = self.i_aileron = self.i_rudder = 0.0
        self.lift_offset = 0.0  # learned alpha above Table 1's lift curve [rad]
        self._gamma_prev = self._thrust_prev = 0.0

    def gamma_command(self, s: FlightState, cmd: PilotCommands) -> float:
        """The flight path to fly: the selected one (FPA), or the altitude capture/hold law (ALT)."""
        if cmd.altitude_m is None:
            return cmd.gamma_rad
        gamma = (cmd.altitude_m - s.altitude_m) / (s.tas_mps * self.k["altitude_time_constant_s"])
        return min(max(gamma, -self.gamma_capture), self.gamma_capture)

    # nominal-database feed-forward of the outer loop (eq. 9 trimmed with Table 1) plus the learned offset
    def _alpha_ff(self, s: FlightState, gamma: float, phi: float) -> float:
        qS = 0.5 * s.rho * s.tas_mps**2 * self.p.S
        cl = self.p.weight * math.cos(gamma) / (qS * math.cos(phi))
        return (cl - self.p.c[3]) / self.p.c[4] + self.lift_offset

    def _lift_offset_now(self, s: FlightState, gamma_dot: float, thrust: float) -> float:
        """alpha minus the Table 1 angle for the lift flown now (flight-path dynamics, wind axes)."""
        qS = 0.5 * s.rho * s.tas_mps**2 * self.p.S
        lift = (self.p.mass * s.tas_mps * gamma_dot + self.p.weight * math.cos(s.gamma_rad)) / math.cos(
            s.phi_rad
        ) - thrust * math.sin(s.alpha_rad)
        return s.alpha_rad - (lift / qS - self.p.c[3]) / self.p.c[4]

    def _thrust_ff(self, s: FlightState, gamma: float, alpha: float) -> float:
        qS = 0.5 * s.rho * s.tas_mps**2 * self.p.S
        c = self.p.c
        return qS * (c[0] + c[1] * alpha + c[2] * alpha**2) + self.p.weight * math.sin(gamma)

    def protected_speed(self, s: FlightState, gamma: float, phi: float, alpha_cap: float) -> float:
        """The speed at which alpha_cap carries the weight: eq. 9 lift of the feed-forward, with the
        learned offset (the truth's lift deficit in alpha)."""
        cl = self.p.c[3] + self.p.c[4] * (alpha_cap - self.lift_offset)
        if cl <= 0.0:
            return math.inf
        return math.sqrt(2.0 * self.p.weight * math.cos(gamma) / (s.rho * self.p.S * cl * math.cos(phi)))

    def modes(self, cmd: PilotCommands) -> AutopilotModes:
        speed: SpeedMode = "SPD PROT" if self.protected_tas > cmd.tas_mps else "SPD"
        return AutopilotModes(
            speed=speed, vertical=cmd.vertical_mode, lateral="ROLL", selected_altitude_m=cmd.altitude_m
        )

    def initialise(self, s: FlightState, cmd: PilotCommands, controls: np.ndarray) -> None:
        """Set the integrators so that the trimmed state (controls = [aileron, elevator, rudder,
        thrust]) is the loops' equilibrium."""
        gamma = self.gamma_command(s, cmd)
        self._gamma_prev, self._thrust_prev = s.gamma_rad, controls[3]
        self.lift_offset = self._lift_offset_now(s, 0.0, controls[3])
        self.i_gamma = s.alpha_rad - self._alpha_ff(s, gamma, cmd.phi_rad)
        self.i_elevator = controls[1] - self.elevator_per_alpha * s.alpha_rad
        self.i_thrust = controls[3] - self._thrust_ff(s, gamma, s.alpha_rad)
        self.i_aileron, self.i_rudder = controls[0], controls[2]

    def control(self, t_s: float, dt: float, s: FlightState, cmd: PilotCommands, lim: ControlLimits) -> np.ndarray:
        """[aileron, elevator, rudder, thrust_N] for this step."""
        k = self.k
        exc = cmd.excitation
        # outer loop: altitude -> flight path -> alpha command (protected), speed -> thrust
        offset = self._lift_offset_now(s, (s.gamma_rad - self._gamma_prev) / dt, self._thrust_prev)
        self.lift_offset += (offset - self.lift_offset) * dt / k["lift_offset_time_constant_s"]
        self._gamma_prev = s.gamma_rad
        gamma_cmd = self.gamma_command(s, cmd)
        e_gamma = gamma_cmd - s.gamma_rad
        # the excitation rides on the command, so the command leaves room for its peak below the cap
        alpha_cap = min(self.alpha_limits[1], lim.alpha_max - self.alpha_margin) - (
            self.alpha_excitation_peak if exc else 0.0
        )
        alpha_cmd = self._alpha_ff(s, gamma_cmd, cmd.phi_rad) + k["gamma_gain"] * e_gamma + self.i_gamma
        alpha_cmd, alpha_sat = _clip(alpha_cmd, self.alpha_limits[0], alpha_cap)
        if not alpha_sat:
            self.i_gamma += k["gamma_integral"] * e_gamma * dt
        if alpha_cmd >= alpha_cap:  # latched: a crew keeps the higher speed rather than chase it
            self.protected_tas = max(self.protected_tas, self.protected_speed(s, gamma_cmd, cmd.phi_rad, alpha_cap))
        if exc:
            alpha_cmd += self.excitation.alpha(t_s)
        e_v = max(cmd.tas_mps, self.protected_tas) - s.tas_mps
        thrust = (
            self._thrust_ff(s, gamma_cmd, alpha_cmd)
            + k["speed_gain"] * self.p.mass * e_v
            + self.i_thrust
            + (self.excitation.thrust(t_s) if exc else 0.0)
        )
        thrust, thrust_sat = _clip(thrust, lim.thrust_min, lim.thrust_max)
        if not thrust_sat:
            self.i_thrust += k["speed_integral"] * self.p.mass * e_v * dt
        # inner loop: alpha by elevator (positive = nose down), with pitch-rate damping
        e_alpha = alpha_cmd - s.alpha_rad
        elevator = (
            self.i_elevator
            + self.elevator_per_alpha * alpha_cmd
            - k["alpha_gain"] * e_alpha
            + k["pitch_rate_gain"] * s.q_radps
            + (self.excitation.elevator(t_s) if exc else 0.0)
        )
        elevator, elev_sat = _clip(elevator, *lim.elevator)
        if not elev_sat:
            self.i_elevator -= k["alpha_integral"] * e_alpha * dt
        # bank by aileron (positive aileron rolls left, Cl_da < 0), sideslip and yaw damping by rudder
        e_phi = s.phi_rad - cmd.phi_rad
        aileron, ail_sat = _clip(
            self.i_aileron + k["bank_gain"] * e_phi + k["roll_rate_gain"] * s.p_radps, *lim.aileron
        )
        if not ail_sat:
            self.i_aileron += k["bank_integral"] * e_phi * dt
        r_turn = self.p.g * math.sin(s.phi_rad) * math.cos(s.theta_rad) / s.tas_mps
        e_beta = cmd.beta_rad - s.beta_rad
        rudder, rud_sat = _clip(
            self.i_rudder + k["sideslip_gain"] * e_beta + k["yaw_rate_gain"] * (s.r_radps - r_turn), *lim.rudder
        )
        if not rud_sat:
            self.i_rudder += k["sideslip_integral"] * e_beta * dt
        self._thrust_prev = thrust
        return np.array([aileron, elevator, rudder, thrust])
