"""RCAM parameters as data: `core/data/rcam.toml` (each value with its source) -> dataclasses."""
from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

DATA_DIR = Path(__file__).resolve().parents[1] / "data"

# Order of the force-coefficient vector c of seed 000 Sec. 2.1.2.
FORCE_COEFFICIENTS = ("CD0", "CDa", "CDa2", "CL0", "CLa")
DRAG_INDICES = (0, 1, 2)
LIFT_INDICES = (3, 4)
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
    c: np.ndarray = field(repr=False)          # [CD0, CDa, CDa2, CL0, CLa]
    CYb: float
    m: np.ndarray = field(repr=False)          # [Cm0, Cma, Cmq, Cmde, Cm_ih, Cm_T]
    d_eng: float
    T_min: float
    T_max: float
    alpha_min: float
    alpha_max: float
    elevator_min: float
    elevator_max: float
    bank_amber: float
    inertia: np.ndarray = field(repr=False)    # 3x3 body-axis tensor

    @property
    def weight(self) -> float:
        return self.mass * self.g

    def coefficient_dict(self) -> dict[str, float]:
        return dict(zip(FORCE_COEFFICIENTS, map(float, self.c)))


@lru_cache(maxsize=4)
def load_rcam(path: str | None = None) -> RcamParameters:
    """Read the RCAM parameter file (default: the shipped `core/data/rcam.toml`)."""
    raw = tomllib.loads(Path(path or DATA_DIR / "rcam.toml").read_text())
    k, f, mo, b, j = raw["constants"], raw["force"], raw["moment"], raw["bounds"], raw["inertia"]
    inertia = np.array([[j["Ixx"], 0.0, j["Ixz_tensor"]],
                        [0.0, j["Iyy"], 0.0],
                        [j["Ixz_tensor"], 0.0, j["Izz"]]])
    return RcamParameters(
        S=k["S_m2"], mass=k["mass_kg"], g=k["g_mps2"], rho0=k["rho_kgpm3"],
        chord=k["chord_m"], span=k["span_m"],
        c=np.array([f[n] for n in FORCE_COEFFICIENTS]), CYb=f["CYb"],
        m=np.array([mo[n] for n in MOMENT_COEFFICIENTS]), d_eng=mo["d_eng_m"],
        T_min=b["T_min_N"], T_max=b["T_max_N"],
        alpha_min=np.radians(b["alpha_min_deg"]), alpha_max=np.radians(b["alpha_max_deg"]),
        elevator_min=np.radians(b["elevator_min_deg"]), elevator_max=np.radians(b["elevator_max_deg"]),
        bank_amber=np.radians(b["bank_amber_deg"]), inertia=inertia,
    )
