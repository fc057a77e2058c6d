"""The damaged Citation II at one flight condition (Mach, ISA altitude): mass properties (eq. 10-14),
coefficient set (eq. 15-17), air data. What the dynamics and trim functions take as `model`."""

from __future__ import annotations

from dataclasses import dataclass

from core.atmosphere import density, speed_of_sound
from core.citation.damage import MassProperties, check_loss_fraction, mass_properties
from core.citation.derivatives import Derivatives, damaged_derivatives
from core.citation.params import CitationParameters, load_citation

MACH_RANGE = (0.1, 0.7)  # the linear aerodynamic model is subsonic; the paper flies 0.2-0.4
ALTITUDE_RANGE_M = (0.0, 12000.0)


@dataclass(frozen=True)
class FlightCondition:
    mach: float
    altitude_m: float
    V: float  # true airspeed, m/s
    rho: float  # kg/m^3

    @property
    def qbar(self) -> float:
        return 0.5 * self.rho * self.V**2


def flight_condition(mach: float, altitude_m: float) -> FlightCondition:
    if not MACH_RANGE[0] <= mach <= MACH_RANGE[1]:
        raise ValueError(f"mach {mach:g} is outside the allowed range [{MACH_RANGE[0]:g}, {MACH_RANGE[1]:g}]")
    if not ALTITUDE_RANGE_M[0] <= altitude_m <= ALTITUDE_RANGE_M[1]:
        raise ValueError(
            f"altitude_m {altitude_m:g} is outside the allowed range "
            f"[{ALTITUDE_RANGE_M[0]:g}, {ALTITUDE_RANGE_M[1]:g}] m"
        )
    return FlightCondition(
        mach=float(mach),
        altitude_m=float(altitude_m),
        V=float(mach * speed_of_sound(altitude_m)),
        rho=float(density(altitude_m)),
    )


@dataclass(frozen=True)
class CitationModel:
    params: CitationParameters
    mass: MassProperties
    derivatives: Derivatives
    condition: FlightCondition

    @property
    def tail_loss_percent(self) -> float:
        return 100.0 * self.mass.tail_loss

    @property
    def has_elevator(self) -> bool:
        return not self.mass.total_loss


def citation_model(
    tail_loss_percent: float = 0.0, mach: float = 0.4, altitude_m: float = 0.0, params: CitationParameters | None = None
) -> CitationModel:
    """The Citation II with `tail_loss_percent` of its fin span lost, flying at `mach`, `altitude_m`."""
    if not 0.0 <= tail_loss_percent <= 100.0:
        raise ValueError(f"tail_loss_percent {tail_loss_percent:g} is outside the allowed range [0, 100] %")
    params = params or load_citation()
    cond = flight_condition(mach, altitude_m)
    mass = mass_properties(params, check_loss_fraction(tail_loss_percent / 100.0))
    return CitationModel(params=params, mass=mass, derivatives=damaged_derivatives(params, mass, mach), condition=cond)
