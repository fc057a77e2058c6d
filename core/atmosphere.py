"""ISA air data at the edges of the estimator: density for the model, IAS for the speed tape.

The atmosphere itself comes from `ambiance` (ICAO 1993 standard atmosphere); only the
calibrated-airspeed relation (compressible pitot formula) is written here, because no library
exposes it. IAS is taken equal to CAS (no position error model).
"""

from __future__ import annotations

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


def _atmosphere(altitude_m):
    h = np.clip(np.asarray(altitude_m, dtype=float), -5000.0, 80000.0)
    return Atmosphere(np.atleast_1d(h)), np.shape(h)


def density(altitude_m):
    """ISA density [kg/m^3] at geometric altitude [m]."""
    atm, shape = _atmosphere(altitude_m)
    return atm.density.reshape(shape) if shape else float(atm.density[0])


def pressure(altitude_m):
    atm, shape = _atmosphere(altitude_m)
    return atm.pressure.reshape(shape) if shape else float(atm.pressure[0])


def speed_of_sound(altitude_m):
    atm, shape = _atmosphere(altitude_m)
    return atm.speed_of_sound.reshape(shape) if shape else float(atm.speed_of_sound[0])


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
