"""Citation II parameters as data: `core/data/citation.toml` (each value with its source) -> dataclasses.

Angles are converted to radians here; everything downstream is SI."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, fields
from functools import lru_cache
from pathlib import Path

import numpy as np

DATA_FILE = Path(__file__).resolve().parent.parent / "data" / "citation.toml"


@dataclass(frozen=True)
class Geometry:
    S: float
    chord: float
    span: float
    g: float
    oswald: float
    wing_quarter_chord_sweep: float
    wing_root_height_over_body_depth: float

    @property
    def aspect_ratio(self) -> float:
        return self.span**2 / self.S


@dataclass(frozen=True)
class NominalMass:
    """Table 1, 0 % column, plus the component masses of the Sec. IV.A assumptions."""

    mass: float
    J_xx: float
    J_yy: float
    J_zz: float
    J_zx: float
    x_cg: float
    z_cg: float
    thrust_arm: float
    tail_mass_fraction: float
    dorsal_fin_mass_fraction: float
    empty_mass: float

    @property
    def vertical_tail_mass(self) -> float:
        return self.tail_mass_fraction * self.empty_mass

    @property
    def horizontal_tail_mass(self) -> float:
        return self.tail_mass_fraction * self.empty_mass

    @property
    def dorsal_fin_mass(self) -> float:
        return self.dorsal_fin_mass_fraction * self.empty_mass


@dataclass(frozen=True)
class VerticalTail:
    tip_chord: float
    root_chord: float
    span: float
    tip_height: float
    thickness: float
    centroid_x: float
    leading_edge_sweep: float
    effective_aspect_ratio_factor: float
    body_depth_at_fin: float
    section_lift_slope: float


@dataclass(frozen=True)
class HorizontalTail:
    area: float
    span: float
    arm: float
    incidence: float
    lost_centroid_x: float
    lost_centroid_z: float

    @property
    def aspect_ratio(self) -> float:
        return self.span**2 / self.area

    @property
    def mean_chord(self) -> float:
        return self.area / self.span


@dataclass(frozen=True)
class LongitudinalDerivatives:
    """Eq. 15 coefficients; CLq, Cmq per (q c-bar / 2V)."""

    CL0: float
    CLa: float
    CLq: float
    CLdf: float
    CLde: float
    CD0: float
    CDa: float
    CDa2: float
    Cm0: float
    Cma: float
    Cmq: float
    Cmde: float


@dataclass(frozen=True)
class LateralDerivatives:
    """Data-set values (alpha = 0) of eq. 16; rates per (p b / 2V), (r b / 2V)."""

    CYb: float
    CYp: float
    CYr: float
    CYdr: float
    Clb: float
    Clp: float
    Clr: float
    Clda: float
    Cldr: float
    Cnb: float
    Cnp: float
    Cnr: float
    Cnda: float
    Cndr: float


@dataclass(frozen=True)
class Bounds:
    thrust_min: float
    thrust_max: float
    flap_min: float
    flap_max: float
    elevator_min: float
    elevator_max: float
    alpha_min: float
    alpha_max: float
    theta_min: float
    theta_max: float
    aileron_min: float
    aileron_max: float
    rudder_min: float
    rudder_max: float
    beta_min: float
    beta_max: float


@dataclass(frozen=True)
class TrimSettings:
    alpha_res: float
    theta_res: float
    beta_res: float
    W_V: float
    W_V_pseudo: float
    W_alpha: float
    W_q: float
    W_theta: float
    W_lateral: float
    tol_Vdot: float
    tol_alphadot: float
    tol_qdot: float
    tol_thetadot: float
    pseudo_tol_Vdot: float
    pseudo_tol_alphadot: float
    pseudo_tol_qdot: float
    pseudo_tol_thetadot: float
    lat_tol_Vdot: float
    lat_tol_betadot: float
    lat_tol_pdot: float
    lat_tol_rdot: float
    lat_tol_phidot: float


@dataclass(frozen=True)
class CitationParameters:
    geometry: Geometry
    mass: NominalMass
    vertical_tail: VerticalTail
    horizontal_tail: HorizontalTail
    longitudinal: LongitudinalDerivatives
    lateral: LateralDerivatives
    bounds: Bounds
    trim: TrimSettings


def _section(cls, raw: dict):
    """Fill dataclass `cls` from a TOML table: keys ending in _deg become radians and lose the
    suffix, unit suffixes (_m, _m2, _kg, _kgm2, _N, _mps2, _rad, _per_rad) are dropped."""
    values = {}
    for key, value in raw.items():
        name = key
        if key.endswith("_deg"):
            name, value = key[:-4], np.radians(value)
        else:
            for suffix in ("_per_rad", "_kgm2", "_mps2", "_m2", "_kg", "_rad", "_m", "_N"):
                if key.endswith(suffix):
                    name = key[: -len(suffix)]
                    break
        values[name] = float(value)
    expected = {f.name for f in fields(cls)}
    if set(values) != expected:
        raise ValueError(f"{cls.__name__}: keys {sorted(set(values) ^ expected)} missing or unknown")
    return cls(**values)


@lru_cache(maxsize=4)
def load_citation(path: str | None = None) -> CitationParameters:
    """Read the Citation II parameter file (default: the shipped `core/data/citation.toml`)."""
    raw = tomllib.loads(Path(path or DATA_FILE).read_text())
    return CitationParameters(
        geometry=_section(Geometry, raw["geometry"]),
        mass=_section(NominalMass, raw["mass"]),
        vertical_tail=_section(VerticalTail, raw["vertical_tail"]),
        horizontal_tail=_section(HorizontalTail, raw["horizontal_tail"]),
        longitudinal=_section(LongitudinalDerivatives, raw["longitudinal"]),
        lateral=_section(LateralDerivatives, raw["lateral"]),
        bounds=_section(Bounds, raw["bounds"]),
        trim=_section(TrimSettings, raw["trim"]),
    )
