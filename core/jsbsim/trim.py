"""JSBSim's own trim of a wings-level flight condition (V, gamma, altitude), with a Newton fallback.

JSBSim's full trim (`do_trim(1)`) is fragile: on the 737 it fails at 80-100 m/s although the
aircraft holds those states (/work/shared/research/jsbsim.md, section 2). Where it fails, Newton's
method (scipy.optimize.fsolve) solves udot = wdot = qdot = 0 over (alpha, throttle, pitch trim), each
evaluation an initial condition run with the trim status set (JSBSim then puts the engines at their
steady state). Where both fail, or the solution leaves the throttle, elevator or the aircraft file's
alpha range, the condition is not trimmable: the data points of the trim envelope's edge.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.optimize import fsolve

from core.jsbsim.definition import jsbsim_module
from core.jsbsim.forces import FT, engine_count, thrust_N

RESIDUAL_TOL = 1e-6  # m/s^2 and rad/s^2: max |udot, wdot, qdot| of an accepted Newton solution
TrimMethod = Literal["jsbsim", "newton"]


@dataclass(frozen=True)
class TrimPoint:
    """A trimmed condition; `method` None where neither trim found one (the other fields NaN)."""

    tas_mps: float
    gamma_rad: float
    altitude_m: float
    method: TrimMethod | None
    alpha_rad: float = math.nan
    throttle: float = math.nan  # every engine's command, 0-1
    pitch_trim: float = math.nan  # fcs/pitch-trim-cmd-norm, -1..1 (the elevator command is 0)
    elevator_rad: float = math.nan
    thrust_N: float = math.nan

    @property
    def found(self) -> bool:
        return self.method is not None

    def within(self, alpha_min_rad: float, alpha_max_rad: float) -> bool:
        """Trimmed with the controls inside their travel and alpha inside [alpha_min, alpha_max]."""
        return (
            self.found
            and 0.0 <= self.throttle <= 1.0
            and abs(self.pitch_trim) <= 1.0
            and alpha_min_rad <= self.alpha_rad <= alpha_max_rad
        )


def set_condition(fdm, tas_mps: float, gamma_rad: float, altitude_m: float) -> None:
    """Initial condition: wings level, clean (flaps and gear up, positions set too: trim does not
    wait for their transit), at (V, gamma, h)."""
    for key, value in (
        ("ic/h-sl-ft", altitude_m / FT),
        ("ic/vt-fps", tas_mps / FT),
        ("ic/gamma-rad", gamma_rad),
        ("ic/phi-rad", 0.0),
        ("ic/beta-rad", 0.0),
        ("gear/gear-cmd-norm", 0.0),
        ("gear/gear-pos-norm", 0.0),
        ("fcs/flap-cmd-norm", 0.0),
        ("fcs/flap-pos-norm", 0.0),
    ):
        fdm[key] = value


def _throttles(fdm, engines: int, value: float) -> None:
    for e in range(engines):
        fdm[f"fcs/throttle-cmd-norm[{e}]"] = value


def _residual(fdm, engines: int, tas_mps: float, gamma_rad: float, altitude_m: float, z) -> list[float]:
    alpha, throttle, pitch_trim = map(float, z)
    set_condition(fdm, tas_mps, gamma_rad, altitude_m)
    fdm["ic/alpha-rad"] = alpha
    _throttles(fdm, engines, throttle)
    fdm["fcs/elevator-cmd-norm"] = 0.0
    fdm["fcs/pitch-trim-cmd-norm"] = pitch_trim
    fdm.set_trim_status(True)
    try:
        fdm.run_ic()
    finally:
        fdm.set_trim_status(False)
    return [
        fdm["accelerations/udot-ft_sec2"] * FT,
        fdm["accelerations/wdot-ft_sec2"] * FT,
        fdm["accelerations/qdot-rad_sec2"],
    ]


def _point(fdm, engines: int, tas_mps: float, gamma_rad: float, altitude_m: float, method: TrimMethod) -> TrimPoint:
    return TrimPoint(
        tas_mps=tas_mps,
        gamma_rad=gamma_rad,
        altitude_m=altitude_m,
        method=method,
        alpha_rad=fdm["aero/alpha-rad"],
        throttle=fdm["fcs/throttle-cmd-norm[0]"],
        pitch_trim=fdm["fcs/pitch-trim-cmd-norm"] + fdm["fcs/elevator-cmd-norm"],
        elevator_rad=fdm["fcs/elevator-pos-rad"],
        thrust_N=thrust_N(fdm, engines),
    )


def newton_trim(fdm, tas_mps: float, gamma_rad: float, altitude_m: float) -> TrimPoint:
    """Newton's method on udot = wdot = qdot = 0 over (alpha, throttle, pitch trim) from a
    mid-envelope guess (module docstring); engines running."""
    engines = engine_count(fdm)
    fdm["propulsion/set-running"] = -1
    z, _, ier, _ = fsolve(
        lambda z: _residual(fdm, engines, tas_mps, gamma_rad, altitude_m, z), [0.05, 0.5, -0.2], full_output=True
    )
    residual = _residual(fdm, engines, tas_mps, gamma_rad, altitude_m, z)
    if ier == 1 and max(map(abs, residual)) < RESIDUAL_TOL and 0.0 <= z[1] <= 1.0:
        return _point(fdm, engines, tas_mps, gamma_rad, altitude_m, "newton")
    return TrimPoint(tas_mps=tas_mps, gamma_rad=gamma_rad, altitude_m=altitude_m, method=None)


def trim(fdm, tas_mps: float, gamma_rad: float, altitude_m: float) -> TrimPoint:
    """Trim the loaded model at (V, gamma, h), engines running: JSBSim's full trim, else
    `newton_trim`. The model is left at the trimmed state (or at the last Newton iterate)."""
    jsbsim = jsbsim_module()
    fdm["propulsion/set-running"] = -1
    set_condition(fdm, tas_mps, gamma_rad, altitude_m)
    fdm["fcs/elevator-cmd-norm"] = 0.0
    fdm.run_ic()
    try:
        fdm.do_trim(1)
        point = _point(fdm, engine_count(fdm), tas_mps, gamma_rad, altitude_m, "jsbsim")
        if np.isfinite([point.alpha_rad, point.throttle, point.pitch_trim]).all():
            return point
    except jsbsim.TrimFailureError:
        pass
    return newton_trim(fdm, tas_mps, gamma_rad, altitude_m)
