"""Reduced-model parameters as data: an aircraft file (core.aircraft; the RCAM's is `core/data/rcam.toml`,
each value with its source) -> dataclasses."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from core.aircraft import DATA_DIR, RCAM_FILE, Aircraft, aircraft_path, load_aircraft_file

__all__ = [
    "DATA_DIR",
    "FORCE_COEFFICIENTS",
    "IDENTIFIED_FORCE_COEFFICIENTS",
    "LIFT_TAIL_COEFFICIENTS",
    "MOMENT_COEFFICIENTS",
    "RcamParameters",
    "load_aircraft",
    "load_rcam",
    "parameters_of",
]

# Order of the force-coefficient vector c of seed 000 Sec. 2.1.2.
FORCE_COEFFICIENTS = ("CD0", "CDa", "CDa2", "CL0", "CLa")
DRAG_INDICES = (0, 1, 2)
LIFT_INDICES = (3, 4)
# The tail's lift, which the identification regresses beside eq. 7 (core.identification.trim_lift):
# per rad of elevator, per q c-bar / V, per rad of stabilizer incidence.
LIFT_TAIL_COEFFICIENTS = ("CL_de", "CL_q", "CL_ih")
# The identification's force vector theta = [c, CL_de, CL_q, CL_ih], and the lift's part of it.
IDENTIFIED_FORCE_COEFFICIENTS = FORCE_COEFFICIENTS + LIFT_TAIL_COEFFICIENTS
IDENTIFIED_LIFT_INDICES = (3, 4, 5, 6, 7)
# Order of the moment-coefficient vector m (eq. 10).
MOMENT_COEFFICIENTS = ("Cm0", "Cma", "Cmq", "Cmde", "Cm_ih", "Cm_T")


@dataclass(frozen=True)
class RcamParameters:
    S: float
    mass: float
    g: float
    rho0: float
    chord: float
    span: float
    c: np.ndarray = field(repr=False)  # [CD0, CDa, CDa2, CL0, CLa]
    lift_tail: np.ndarray = field(repr=False)  # [CL_de, CL_q, CL_ih]: the identification's prior means
    CYb: float
    m: np.ndarray = field(repr=False)  # [Cm0, Cma, Cmq, Cmde, Cm_ih, Cm_T]
    d_eng: float
    T_min: float
    T_max: float
    alpha_min: float
    alpha_max: float
    elevator_min: float
    elevator_max: float
    bank_amber: float
    inertia: np.ndarray = field(repr=False)  # 3x3 body-axis tensor
    name: str = "rcam"  # the aircraft file's name

    @property
    def weight(self) -> float:
        return self.mass * self.g

    @property
    def theta(self) -> np.ndarray:
        """The identification's force prior means [c, CL_de, CL_q, CL_ih]."""
        return np.concatenate([self.c, self.lift_tail])

    def coefficient_dict(self) -> dict[str, float]:
        return dict(zip(FORCE_COEFFICIENTS, map(float, self.c)))


def parameters_of(aircraft: Aircraft) -> RcamParameters:
    """The reduced model's parameters of a validated aircraft file (core.aircraft)."""
    a, e, lim, env = aircraft.airframe, aircraft.engines, aircraft.limits, aircraft.environment
    Ixz = -a.Ixz_kgm2
    Ixx = a.Iyy_kgm2 if a.Ixx_kgm2 is None else a.Ixx_kgm2  # not given: the coupling term drops out
    Izz = Ixx if a.Izz_kgm2 is None else a.Izz_kgm2
    inertia = np.array([[Ixx, 0.0, Ixz], [0.0, a.Iyy_kgm2, 0.0], [Ixz, 0.0, Izz]])
    force, moment = aircraft.force_priors(), aircraft.moment_priors()
    return RcamParameters(
        S=a.wing_area_m2,
        mass=a.mass_kg,
        g=env.g_mps2,
        rho0=env.rho_kgpm3,
        chord=a.mean_chord_m,
        span=a.span_m,
        c=np.array([force[n] for n in FORCE_COEFFICIENTS]),
        lift_tail=np.array([force[n] for n in LIFT_TAIL_COEFFICIENTS]),
        CYb=aircraft.force.CYb,
        m=np.array([moment[n] for n in MOMENT_COEFFICIENTS]),
        d_eng=aircraft.d_eng_m,
        T_min=e.thrust_min_N,
        T_max=aircraft.thrust_max_N,
        alpha_min=np.radians(lim.alpha_min_deg),
        alpha_max=np.radians(lim.alpha_max_deg),
        elevator_min=np.radians(lim.elevator_min_deg),
        elevator_max=np.radians(lim.elevator_max_deg),
        bank_amber=np.radians(lim.bank_amber_deg),
        inertia=inertia,
        name=aircraft.name,
    )


@lru_cache(maxsize=4)
def load_rcam(path: str | None = None) -> RcamParameters:
    """Read the RCAM parameter file (default: the shipped `core/data/rcam.toml`)."""
    return parameters_of(load_aircraft_file(path or RCAM_FILE))


@lru_cache(maxsize=8)
def load_aircraft(spec: str = "rcam") -> RcamParameters:
    """A shipped aircraft by name or an aircraft file by path (core.aircraft.aircraft_path)."""
    return load_rcam() if spec == "rcam" else parameters_of(load_aircraft_file(aircraft_path(spec)))
