"""ISA air data at the edges of the estimator: density for the model, IAS for the speed tape.

The atmosphere itself comes from `ambiance` (ICAO 1993 standard atmosphere); only the
calibrated-airspeed relation (compressible pitot formula) is written here, because no library
exposes it. IAS is taken equal to CAS (no position error model).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from ambiance import Atmosphere

GAMMA_AIR = 1.4
_SEA_LEVEL = Atmosphere(0.0)
P0_PA = float(_SEA_LEVEL.pressure[0])
A0_MPS = float(_SEA_LEVEL.speed_of_sound[0])
RHO0_KGPM3 = float(_SEA_LEVEL.density[0])

KT_PER_MPS = 1.0 / 0.514444
FT_PER_M = 1.0 / 0.3048
FPM_PER_MPS = FT_PER_M * 60.0


def _clipped(altitude_m) -> np.ndarray:
    return np.clip(np.asarray(altitude_m, dtype=float), -5000.0, 80000.0)


@lru_cache(maxsize=8)
def _at(altitude_m: float) -> tuple[float, float, float]:
    """(density, pressure, speed of sound) at one altitude. A display frame asks for them at its one
    altitude up to 8 times (IAS of the state and of the tape's edges, Mach); one ambiance
    `Atmosphere` costs ~0.4 ms, most of a frame's atmosphere time without the cache."""
    atm = Atmosphere(np.atleast_1d(_clipped(altitude_m)))
    return float(atm.density[0]), float(atm.pressure[0]), float(atm.speed_of_sound[0])


def _property(altitude_m, name: str, index: int):
    if np.ndim(altitude_m) == 0:
        return _at(float(altitude_m))[index]
    h = _clipped(altitude_m)
    return getattr(Atmosphere(np.atleast_1d(h)), name).reshape(np.shape(h))


def density(altitude_m):
    """ISA density [kg/m^3] at geometric altitude [m]."""
    return _property(altitude_m, "density", 0)


def pressure(altitude_m):
    return _property(altitude_m, "pressure", 1)


def speed_of_sound(altitude_m):
    return _property(altitude_m, "speed_of_sound", 2)


def tas_to_cas(tas_mps, altitude_m):
    """Calibrated airspeed from true airspeed (subsonic compressible pitot relation)."""
    p = pressure(altitude_m)
    a = speed_of_sound(altitude_m)
    mach = np.asarray(tas_mps, dtype=float) / a
    k = GAMMA_AIR / (GAMMA_AIR - 1.0)
    qc = p * ((1.0 + 0.5 * (GAMMA_AIR - 1.0) * mach**2) ** k - 1.0)
    return A0_MPS * np.sqrt(2.0 / (GAMMA_AIR - 1.0) * ((qc / P0_PA + 1.0) ** (1.0 / k) - 1.0))


def cas_to_tas(cas_mps, altitude_m):
    """Inverse of `tas_to_cas`."""
    k = GAMMA_AIR / (GAMMA_AIR - 1.0)
    cas = np.asarray(cas_mps, dtype=float)
    qc = P0_PA * ((1.0 + 0.5 * (GAMMA_AIR - 1.0) * (cas / A0_MPS) ** 2) ** k - 1.0)
    p = pressure(altitude_m)
    mach = np.sqrt(2.0 / (GAMMA_AIR - 1.0) * ((qc / p + 1.0) ** (1.0 / k) - 1.0))
    return mach * speed_of_sound(altitude_m)


def tas_to_ias_kt(tas_mps, altitude_m):
    return tas_to_cas(tas_mps, altitude_m) * KT_PER_MPS


_TABLE_ALTITUDE_M = np.arange(-500.0, 12001.0, 10.0)
_TABLE_DENSITY = density(_TABLE_ALTITUDE_M)  # a constant of the module, computed once at import


def density_fast(altitude_m):
    """ISA density from a 10 m table of `density` (linear interpolation, relative error ~1e-7):
    for per-step and per-block calls where ambiance's overhead would dominate. NaN in, NaN out."""
    return np.interp(altitude_m, _TABLE_ALTITUDE_M, _TABLE_DENSITY)
