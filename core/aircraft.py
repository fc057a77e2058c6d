"""Aircraft files: one TOML per aircraft (airframe, engines, limits, coefficient priors), validated by
pydantic; README.md "How to add an aircraft" documents the format.

`sfe ... --aircraft NAME|FILE` resolves NAME to `core/data/aircraft/NAME.toml`, except `rcam`, whose
file is `core/data/rcam.toml` in its own layout ([constants], [force], [moment], [bounds], [inertia]),
read here into the same model: that file stays the single source of the RCAM's values (the value
database's fingerprint hashes it).

Only [airframe]'s mass, wing area, chord, span and Iyy are required. What is not given gets a broad,
generic transport-aircraft default (each named in `Aircraft.defaulted`): identification starts from
the coefficient priors with a 1-sigma of max(|prior|, 1) (core.identification.posterior), so a
default prior only has to be of the right order."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

DATA_DIR = Path(__file__).resolve().parent / "data"
AIRCRAFT_DIR = DATA_DIR / "aircraft"
RCAM_FILE = DATA_DIR / "rcam.toml"

# generic defaults (the [GEN] source tag of the aircraft files)
OSWALD_E = 0.8  # span efficiency of a transport wing
CD_MIN = 0.025  # zero-lift parasite drag of a transport in a clean to approach configuration
CL_ZERO_ALPHA = 0.25  # CL at zero body alpha (wing incidence and camber)
THRUST_TO_WEIGHT = 0.3  # maximum thrust / weight of a twin-engine transport


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Airframe(_Section):
    mass_kg: float = Field(gt=0)
    wing_area_m2: float = Field(gt=0)
    mean_chord_m: float = Field(gt=0)
    span_m: float = Field(gt=0)
    Iyy_kgm2: float = Field(gt=0)
    # roll/yaw inertia: only eq. 14's coupling term (Ixx - Izz) p r + Ixz (p^2 - r^2) uses them; when
    # not given it is dropped (exact in wings-level flight, p = r = 0)
    Ixx_kgm2: float | None = Field(default=None, gt=0)
    Izz_kgm2: float | None = Field(default=None, gt=0)
    Ixz_kgm2: float = 0.0  # product of inertia I_xz = -(tensor element xz)


class Engines(_Section):
    thrust_min_N: float = Field(default=0.0, ge=0)
    thrust_max_N: float | None = Field(default=None, gt=0)
    # thrust line below the CG (positive: thrust pitches the nose up); also the length d_eng that
    # normalises eq. 10's thrust moment T / (qbar d_eng^2). Not given: no thrust moment prior and the
    # chord as the normalising length.
    thrust_arm_m: float | None = None


class Limits(_Section):
    alpha_min_deg: float = 0.0
    alpha_max_deg: float = 14.5
    elevator_min_deg: float = -25.0
    elevator_max_deg: float = 15.0
    bank_amber_deg: float = Field(default=35.0, gt=0, le=90)


class ForcePriors(_Section):
    """Prior means of eq. 6-8 (alpha, beta in rad). Not given: a parabolic polar
    CD = CD_MIN + CL^2 / (pi e A) with CL = CL0 + CLa alpha and the lifting-line slope
    CLa = 2 pi A / (2 + sqrt(4 + A^2)) (Helmbold), expanded in alpha."""

    CD0: float | None = None
    CDa: float | None = None
    CDa2: float | None = None
    CL0: float | None = None
    CLa: float | None = None
    CYb: float = -1.0
    # the tail's lift in eq. 7's regression (core.identification.trim_lift): per rad of elevator,
    # per q c-bar / V, per rad of stabilizer. Not given: the order of the shipped aircraft's (the
    # RCAM's 0.76, 3.7, 1.6; JSBSim's 737 0.2 and none) with the prior's 1-sigma max(|prior|, 1): the
    # pitch-rate term is barely excited in flight, and a prior of 0 +- 1 on it held the RCAM's 3.7
    # down and moved its CL0, CLa by 1.4 sigma (tests/core/test_aircraft_files.py)
    CL_de: float = 0.4
    CL_q: float = 4.0
    CL_ih: float = 0.8


class MomentPriors(_Section):
    """Prior means of eq. 10 (Cmq per q c-bar / V, Cmde and Cm_ih per rad)."""

    Cm0: float = 0.0
    Cma: float = -1.0
    Cmq: float = -15.0
    Cmde: float = -1.5
    Cm_ih: float = -3.0
    Cm_T: float | None = None  # default: the thrust arm's moment, arm d_eng^2 / (S c-bar)


class Environment(_Section):
    g_mps2: float = Field(default=9.81, gt=0)
    rho_kgpm3: float = Field(default=1.225, gt=0)


class Aircraft(_Section):
    name: str = Field(min_length=1)
    description: str = ""
    sources: dict[str, str] = {}  # source tag -> reference, for the tags in the file's comments
    airframe: Airframe
    engines: Engines = Engines()
    limits: Limits = Limits()
    force: ForcePriors = ForcePriors()
    moment: MomentPriors = MomentPriors()
    environment: Environment = Environment()

    @model_validator(mode="after")
    def _ordered(self) -> Aircraft:
        lim, eng = self.limits, self.engines
        if not lim.alpha_min_deg < lim.alpha_max_deg:
            raise ValueError("limits: alpha_min_deg must be below alpha_max_deg")
        if not lim.elevator_min_deg < lim.elevator_max_deg:
            raise ValueError("limits: elevator_min_deg must be below elevator_max_deg")
        if not eng.thrust_min_N < self.thrust_max_N:
            raise ValueError("engines: thrust_min_N must be below thrust_max_N")
        return self

    @property
    def aspect_ratio(self) -> float:
        return self.airframe.span_m**2 / self.airframe.wing_area_m2

    @property
    def thrust_max_N(self) -> float:
        t = self.engines.thrust_max_N
        return THRUST_TO_WEIGHT * self.airframe.mass_kg * self.environment.g_mps2 if t is None else t

    @property
    def d_eng_m(self) -> float:
        arm = self.engines.thrust_arm_m
        return abs(arm) if arm else self.airframe.mean_chord_m

    def force_priors(self) -> dict[str, float]:
        """CD0, CDa, CDa2, CL0, CLa: the file's values, the generic polar for those not given; and
        the tail's lift CL_de, CL_q, CL_ih."""
        A = self.aspect_ratio
        k = 1.0 / (math.pi * OSWALD_E * A)
        f = self.force
        CLa = 2.0 * math.pi * A / (2.0 + math.sqrt(4.0 + A**2)) if f.CLa is None else f.CLa
        CL0 = CL_ZERO_ALPHA if f.CL0 is None else f.CL0
        generic = {"CD0": CD_MIN + k * CL0**2, "CDa": 2.0 * k * CL0 * CLa, "CDa2": k * CLa**2}
        given = {"CD0": f.CD0, "CDa": f.CDa, "CDa2": f.CDa2}
        out = {n: generic[n] if v is None else v for n, v in given.items()}
        return {**out, "CL0": CL0, "CLa": CLa, "CL_de": f.CL_de, "CL_q": f.CL_q, "CL_ih": f.CL_ih}

    def moment_priors(self) -> dict[str, float]:
        mo, a = self.moment, self.airframe
        arm = self.engines.thrust_arm_m or 0.0
        Cm_T = arm * self.d_eng_m**2 / (a.wing_area_m2 * a.mean_chord_m) if mo.Cm_T is None else mo.Cm_T
        return {"Cm0": mo.Cm0, "Cma": mo.Cma, "Cmq": mo.Cmq, "Cmde": mo.Cmde, "Cm_ih": mo.Cm_ih, "Cm_T": Cm_T}

    @property
    def defaulted(self) -> list[str]:
        """The values this file does not give (generic defaults used instead)."""
        out = [
            f"{section}.{key}"
            for section in ("engines", "limits", "force", "moment", "environment")
            for key in type(getattr(self, section)).model_fields
            if key not in getattr(self, section).model_fields_set
        ]
        out += [
            f"airframe.{k}" for k in ("Ixx_kgm2", "Izz_kgm2", "Ixz_kgm2") if k not in self.airframe.model_fields_set
        ]
        return out


def shipped_aircraft() -> list[str]:
    return sorted(["rcam", *(p.stem for p in AIRCRAFT_DIR.glob("*.toml"))])


def aircraft_path(spec: str) -> Path:
    """NAME (a shipped aircraft) or a path to an aircraft file."""
    if spec == "rcam":
        return RCAM_FILE
    path = Path(spec)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise ValueError(f"aircraft file {spec} does not exist")
        return path
    path = AIRCRAFT_DIR / f"{spec}.toml"
    if not path.is_file():
        raise ValueError(
            f"unknown aircraft {spec!r}: shipped are {', '.join(shipped_aircraft())} "
            "(or give the path to an aircraft file)"
        )
    return path


def _from_rcam_layout(raw: dict) -> dict:
    """core/data/rcam.toml's sections -> the aircraft file's (same values, same meaning)."""
    k, f, mo, b, j = raw["constants"], raw["force"], raw["moment"], raw["bounds"], raw["inertia"]
    return {
        "name": "rcam",
        "description": "GARTEUR RCAM, landing configuration (seed 000 Table 1)",
        "airframe": {
            "mass_kg": k["mass_kg"],
            "wing_area_m2": k["S_m2"],
            "mean_chord_m": k["chord_m"],
            "span_m": k["span_m"],
            "Ixx_kgm2": j["Ixx"],
            "Iyy_kgm2": j["Iyy"],
            "Izz_kgm2": j["Izz"],
            "Ixz_kgm2": -j["Ixz_tensor"],
        },
        "engines": {"thrust_min_N": b["T_min_N"], "thrust_max_N": b["T_max_N"], "thrust_arm_m": mo["d_eng_m"]},
        "limits": {
            "alpha_min_deg": b["alpha_min_deg"],
            "alpha_max_deg": b["alpha_max_deg"],
            "elevator_min_deg": b["elevator_min_deg"],
            "elevator_max_deg": b["elevator_max_deg"],
            "bank_amber_deg": b["bank_amber_deg"],
        },
        "force": {n: f[n] for n in ("CD0", "CDa", "CDa2", "CL0", "CLa", "CYb", "CL_de", "CL_q", "CL_ih")},
        "moment": {n: mo[n] for n in ("Cm0", "Cma", "Cmq", "Cmde", "Cm_ih", "Cm_T")},
        "environment": {"g_mps2": k["g_mps2"], "rho_kgpm3": k["rho_kgpm3"]},
    }


def _error_text(err: ValidationError) -> str:
    return "; ".join(f"{'.'.join(map(str, e['loc'])) or '(file)'}: {e['msg']}" for e in err.errors())


def load_aircraft_file(path: str | Path) -> Aircraft:
    """Read and validate one aircraft file (either layout); errors name the file and the field."""
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as err:
        raise ValueError(f"aircraft file {path}: not valid TOML: {err}") from None
    if "constants" in raw and "airframe" not in raw:
        raw = _from_rcam_layout(raw)
    try:
        return Aircraft.model_validate(raw)
    except ValidationError as err:
        raise ValueError(f"aircraft file {path}: {_error_text(err)}") from None
