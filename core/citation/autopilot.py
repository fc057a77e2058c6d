"""Flight control of the Citation II truth simulator (core/citation/simulator.py).

Outer loops as a crew's autopilot flies them: thrust holds the selected true airspeed; the elevator
holds the selected altitude (ALT: altitude -> flight path -> pitch attitude -> pitch rate) or flies a
selected flight path (FPA); the aileron holds the commanded bank with roll damping; the rudder is a
yaw damper that also drives the sideslip to zero.

Gains are placed on the aircraft flown now: every loop's gain is the closed-loop pole placement on
the dimensional control power of the current CitationModel at the current dynamic pressure (so it is
scheduled on qbar and on the damage; the flight-control computer is assumed to know the damage, the
best case for the question "can what is left still fly it"). No surface is driven past its Table 2/5
bound, and an integrator stops winding up while its surface sits on a bound.

With the whole tail gone (model.has_elevator False, rudder derivatives zero) there is no elevator and
no rudder. The autopilot then flies what is left and does not pretend otherwise: thrust, whose line
lies above the CG (qdot has -T r_z), becomes the pitch-attitude control; the flap (lift only) flies
the flight path; the speed is left to the physics; the aileron still holds the bank and the rudder
stays at zero.

Lateral excitation (`PilotCommands.excitation`, off by default for the Citation's truth; a `pilot` event's `excitation`
switches it): RUDDER_EXCITATION, a Schroeder-phased multisine (core/rcam/truth/autopilot.py's
Multisine, as the RCAM's identification excitation) added to the yaw damper's rudder command, so
that the yaw-moment equation can be identified from the sensors (core/citation/damage_estimate.py).
Its components are the harmonics 3, 5, 7, 9, 12 and 16 of 1/20 Hz (0.15-0.8 Hz, one whole period in
the estimator's 20 s window), across the closed-loop dutch roll the damper places at 2 rad/s (0.32
Hz): below it the damper's sideslip stiffness answers with beta, above it the airframe's yaw inertia
with r, so both beta and r carry excitation uncorrelated with the feedback. 0.3 deg per component,
a peak of RUDDER_EXCITATION.peak() = 1.48 deg (Schroeder phases: a low crest factor), 7 % of the
rudder's +-22 deg, so the damper keeps its authority. Measured at Mach 0.38, 5000 m over 20 s: peak
|beta| 0.73 / 0.64 / 0.47 / 0.25 deg and |r| 1.6 / 1.3 / 0.9 / 0.5 deg/s at 0 / 25 / 50 / 75 % loss
(smaller with the loss: the rudder's power falls as 1 - x and the damper stiffens the damaged
aircraft's sideslip), the rudder (damper and excitation) at most 0.9-1.7 deg, the altitude within
5 m (tests/citation/test_citation_damage_estimate.py). The excitation rides on the command; the
sideslip integrator does not see it. No rudder (a 100 % loss): no excitation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from core.citation.model import CitationModel
from core.rcam.truth.autopilot import (
    FlightState,  # what a flight-control computer reads (the true state, SI)
    Multisine,
    PilotCommands,  # the pilot's selections, changed by `pilot` events
)

DEG = math.pi / 180.0

# Closed-loop targets (rad/s, dimensionless damping ratios, s): not tuned per case.
PITCH_OMEGA = 2.5  # pitch attitude loop by elevator
PITCH_ZETA = 0.7
PITCH_INTEGRAL = 0.3  # elevator trim integrator, per s, on the pitch loop's gain
THRUST_PITCH_OMEGA = 1.0  # pitch attitude loop by thrust (no elevator)
GAMMA_GAIN = 1.5  # pitch command per flight-path error [rad/rad]
GAMMA_INTEGRAL = 0.5  # per s
ALTITUDE_TIME_CONSTANT_S = 4.0
GAMMA_CAPTURE_MAX = 6.0 * DEG
THETA_COMMAND_MAX = 20.0 * DEG
SPEED_GAIN = 0.25  # thrust per (mass x speed error) [1/s]
SPEED_INTEGRAL = 0.03  # [1/s^2]
FLAP_GAIN = 2.0  # flap per flight-path error, no-elevator mode [rad/rad]
FLAP_INTEGRAL = 0.5
ROLL_POLE = 1.0  # bank response pole [rad/s]
ROLL_POLE_FAST = 4.0  # the other pole of the bank loop, at least
BANK_INTEGRAL = 0.2  # per s, on the bank gain
DUTCH_ROLL_OMEGA = 2.0
DUTCH_ROLL_ZETA = 0.7
SIDESLIP_INTEGRAL = 0.3  # per s, on the sideslip gain
RUDDER_GAIN_MAX = (10.0, 5.0)  # caps on the sideslip [rad/rad] and yaw-rate [rad/(rad/s)] gains
# the lateral identification excitation on the rudder (module docstring)
RUDDER_EXCITATION = Multisine(0.3 * DEG, (0.15, 0.25, 0.35, 0.45, 0.6, 0.8))


# what set_model takes from the model
POWERS = ("mass", "g", "S", "c", "b", "m_de", "m_alpha", "m_thrust", "l_da", "l_p", "n_beta", "n_r", "n_dr", "y_beta")


@dataclass(frozen=True)
class SurfaceLimits:
    elevator: tuple[float, float]
    flap: tuple[float, float]
    aileron: tuple[float, float]
    rudder: tuple[float, float]
    thrust: tuple[float, float]  # upper bound already scaled by the available fraction

    @classmethod
    def of(cls, **bounds: tuple[float, float]) -> SurfaceLimits:
        """From any real pairs, kept as Python floats (the loops' arithmetic is scalar)."""
        return cls(**{k: (float(lo), float(hi)) for k, (lo, hi) in bounds.items()})


def _clip(x: float, lim: tuple[float, float]) -> tuple[float, bool]:
    y = min(max(x, lim[0]), lim[1])
    return y, y != x


class CitationAutopilot:
    def __init__(self, model: CitationModel):
        self.set_model(model)
        self.i_alpha = 0.0  # flight-path integrator: the alpha the pitch command carries [rad]
        self.i_elevator = self.i_thrust = self.i_aileron = self.i_rudder = self.i_flap = 0.0
        # whether the last control() wanted more than a bound of (elevator, flap, aileron, rudder, thrust)
        self.saturated: tuple[bool, ...] = (False,) * 5

    def set_model(self, model: CitationModel) -> None:
        """Take the aircraft now flown (at a rebuild or a tail loss): its control powers per qbar."""
        d, mp, geo = model.derivatives, model.mass, model.params.geometry
        self.has_elevator = model.has_elevator
        self.mass, self.g = mp.mass, geo.g
        self.S, self.c, self.b = geo.S, geo.chord, geo.span
        gam = mp.J_xx * mp.J_zz - mp.J_zx**2
        Sb = geo.S * geo.span
        # dimensional powers per unit qbar (rad/s^2 per rad or per rad/s divided by qbar)
        self.m_de = geo.S * geo.chord * d.Cmde / mp.J_yy
        self.m_alpha = geo.S * geo.chord * d.Cma / mp.J_yy
        self.m_thrust = -mp.thrust_arm / mp.J_yy  # per N, not per qbar
        self.l_da = Sb * (mp.J_zz * d.Clda + mp.J_zx * d.Cnda) / gam
        self.l_p = Sb * (mp.J_zz * d.Clp + mp.J_zx * d.Cnp) / gam  # per (qbar b/2V)
        self.n_beta = Sb * (mp.J_zx * d.Clb + mp.J_xx * d.Cnb) / gam
        self.n_r = Sb * (mp.J_zx * d.Clr + mp.J_xx * d.Cnr) / gam  # per (qbar b/2V)
        self.n_dr = Sb * (mp.J_zx * d.Cldr + mp.J_xx * d.Cndr) / gam
        self.y_beta = geo.S * d.CYb / mp.mass  # per (qbar / V)
        for name in POWERS:  # Python floats: the loops' arithmetic is scalar
            setattr(self, name, float(getattr(self, name)))

    def initialise(self, s: FlightState, elevator: float, flap: float, thrust: float) -> None:
        """Integrators at the trimmed controls, so that the trim is the loops' equilibrium."""
        self.i_alpha = s.theta_rad - s.gamma_rad
        self.i_elevator, self.i_thrust, self.i_flap = elevator, thrust, flap
        self.i_aileron = self.i_rudder = 0.0

    def gamma_command(self, s: FlightState, cmd: PilotCommands) -> float:
        if cmd.altitude_m is None:
            return cmd.gamma_rad
        gamma = (cmd.altitude_m - s.altitude_m) / (max(s.tas_mps, 1.0) * ALTITUDE_TIME_CONSTANT_S)
        return min(max(gamma, -GAMMA_CAPTURE_MAX), GAMMA_CAPTURE_MAX)

    def control(
        self, dt: float, s: FlightState, cmd: PilotCommands, lim: SurfaceLimits, t_s: float = 0.0
    ) -> tuple[float, float, float, float, float]:
        """(elevator, flap, aileron, rudder, thrust) commands for this step; t_s: the time the
        excitation (cmd.excitation) is evaluated at."""
        V = max(s.tas_mps, 1.0)
        qbar = 0.5 * s.rho * V * V
        # -- longitudinal: altitude -> flight path -> pitch -> pitch rate
        gamma_cmd = self.gamma_command(s, cmd)
        e_gamma = gamma_cmd - s.gamma_rad
        phi_ff = max(min(s.phi_rad, 70 * DEG), -70 * DEG)
        q_turn = self.g * math.sin(phi_ff) * math.tan(phi_ff) / V  # pitch rate of a level turn
        theta_cmd = gamma_cmd + self.i_alpha + GAMMA_GAIN * e_gamma
        theta_cmd, theta_sat = _clip(theta_cmd, (-THETA_COMMAND_MAX, THETA_COMMAND_MAX))
        e_theta = s.theta_rad - theta_cmd
        e_q = s.q_radps - q_turn
        if self.has_elevator:
            power = -self.m_de * qbar  # > 0: nose-down acceleration per rad of elevator
            k_theta = PITCH_OMEGA**2 / power
            k_q = 2.0 * PITCH_ZETA * PITCH_OMEGA / power
            elevator, elev_sat = _clip(self.i_elevator + k_theta * e_theta + k_q * e_q, lim.elevator)
            if not elev_sat:
                self.i_elevator += PITCH_INTEGRAL * k_theta * e_theta * dt
            if not (theta_sat or elev_sat):
                self.i_alpha += GAMMA_INTEGRAL * e_gamma * dt
            e_v = cmd.tas_mps - s.tas_mps
            thrust, thrust_sat = _clip(self.i_thrust + SPEED_GAIN * self.mass * e_v, lim.thrust)
            if not thrust_sat:
                self.i_thrust += SPEED_INTEGRAL * self.mass * e_v * dt
            flap, flap_sat = lim.flap[0], False
        else:
            elevator, elev_sat = 0.0, False
            # thrust pitches the nose down (-T r_z): a pitch-attitude loop on thrust, stiff enough
            # to overcome the tailless airframe's static instability (Cm_alpha > 0) where it can
            omega2 = THRUST_PITCH_OMEGA**2 + max(self.m_alpha * qbar, 0.0)
            power = -self.m_thrust  # > 0 per N
            k_theta = omega2 / power
            k_q = 2.0 * PITCH_ZETA * math.sqrt(omega2) / power
            thrust, thrust_sat = _clip(self.i_thrust + k_theta * e_theta + k_q * e_q, lim.thrust)
            if not thrust_sat:
                self.i_thrust += PITCH_INTEGRAL * k_theta * e_theta * dt
            flap, flap_sat = _clip(self.i_flap + FLAP_GAIN * e_gamma, lim.flap)
            if not flap_sat:
                self.i_flap += FLAP_INTEGRAL * e_gamma * dt
            if not theta_sat:
                self.i_alpha += GAMMA_INTEGRAL * e_gamma * dt
        # -- bank by aileron (Cl_da < 0: positive aileron rolls left); poles at -ROLL_POLE and
        # -max(|Lp| - ROLL_POLE, ROLL_POLE_FAST) of the first-order roll mode with the bank loop
        l_da = abs(self.l_da) * qbar
        l_p = -self.l_p * qbar * self.b / (2.0 * V)  # > 0 damping of the airframe
        fast = max(l_p - ROLL_POLE, ROLL_POLE_FAST)
        k_phi = ROLL_POLE * fast / l_da
        k_p = max(ROLL_POLE + fast - l_p, 0.0) / l_da
        e_phi = s.phi_rad - cmd.phi_rad
        aileron, ail_sat = _clip(self.i_aileron + k_phi * e_phi + k_p * s.p_radps, lim.aileron)
        if not ail_sat:
            self.i_aileron += BANK_INTEGRAL * k_phi * e_phi * dt
        # -- rudder: sideslip stiffness and yaw damping placed on the dutch roll (beta-r) approximation
        n_dr = abs(self.n_dr) * qbar
        if n_dr > 0.0:
            n_beta = self.n_beta * qbar
            n_r = self.n_r * qbar * self.b / (2.0 * V)
            y_beta = self.y_beta * qbar / V
            k_beta = min(max(DUTCH_ROLL_OMEGA**2 - n_beta, 0.0) / n_dr, RUDDER_GAIN_MAX[0])
            k_r = min(max(2.0 * DUTCH_ROLL_ZETA * DUTCH_ROLL_OMEGA + y_beta + n_r, 0.0) / n_dr, RUDDER_GAIN_MAX[1])
            r_turn = self.g * math.sin(s.phi_rad) * math.cos(s.theta_rad) / V
            # Cn_dr < 0: positive rudder yaws left; beta > 0 is cured by yawing right
            k_i = SIDESLIP_INTEGRAL * max(k_beta, 0.5)
            excitation = RUDDER_EXCITATION(t_s) if cmd.excitation else 0.0
            rudder, rud_sat = _clip(
                self.i_rudder - k_beta * s.beta_rad + k_r * (s.r_radps - r_turn) + excitation, lim.rudder
            )
            if not rud_sat:
                self.i_rudder -= k_i * s.beta_rad * dt
        else:
            rudder, rud_sat = 0.0, False
        self.saturated = (elev_sat, flap_sat, ail_sat, rud_sat, thrust_sat)
        return elevator, flap, aileron, rudder, thrust
