"""The eq. 15-17 coefficient set of the damaged aircraft.

Nominal values are the TU Delft data set (citation.toml). Damage changes them by
* the fin's build-up terms: value = data set + [fin(x) - fin(0)] (core/citation/vertical_tail.py),
  both at the flight Mach, so the nominal aircraft keeps the data set exactly and the wing-body
  remainder (data set - fin(0)) is held fixed; the data set has no alpha dependence, so the
  alpha slopes of eq. 17 are the fin's own (zero once the fin is gone, as is eta_da_alpha);
* rudder derivatives x (1 - x) (seed 001 Sec. IV.A);
* at 100 %: the tailplane's terms removed, no elevator (core/citation/tailplane.py);
* the CG shift of eq. 13: Cm0 and Cmalpha transferred to the damaged CG,
  Cm_cg' = Cm_cg + CL (x_cg' - x_cg) / c-bar (x aft), which makes partial loss more stable.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from core.citation.damage import MassProperties, mass_properties
from core.citation.params import CitationParameters, LongitudinalDerivatives
from core.citation.tailplane import tailplane_terms
from core.citation.vertical_tail import vertical_tail_terms


@dataclass(frozen=True)
class Derivatives(LongitudinalDerivatives):
    """Eq. 15-17: the eq. 15 set of LongitudinalDerivatives plus the lateral terms of eq. 16-17;
    lateral rates per (p b/2V), (r b/2V); *_a: alpha slope."""

    CYb: float
    CYp: float  # Y_p0
    CYp_a: float  # Y_p_alpha
    CYdr: float
    Clb: float  # l_beta0
    Clb_a: float
    Clp: float
    Clr: float  # l_r0
    Clr_a: float
    Clda: float
    Cldr: float
    Cnb: float
    Cnp: float  # eta_p0
    Cnp_a: float
    Cnr: float
    Cnda: float  # eta_da0
    Cnda_a: float
    Cndr: float
    CYr: float  # fin build-up result; not a term of eq. 16

    def as_dict(self) -> dict[str, float]:
        return {k: float(v) for k, v in asdict(self).items()}


def damaged_derivatives(params: CitationParameters, mass: MassProperties, mach: float) -> Derivatives:
    lon, lat = params.longitudinal, params.lateral
    fin_now = vertical_tail_terms(params, mass, mach)
    fin = fin_now - vertical_tail_terms(params, mass_properties(params, 0.0), mach)
    rudder = 1.0 - mass.tail_loss
    CL0, CLa, CLq, Cm0, Cma, Cmq = lon.CL0, lon.CLa, lon.CLq, lon.Cm0, lon.Cma, lon.Cmq
    CLde, Cmde = lon.CLde, lon.Cmde
    if mass.total_loss:
        t = tailplane_terms(params)
        CL0, CLa, CLq = CL0 - t.CL0, CLa - t.CLa, CLq - t.CLq
        Cm0, Cma, Cmq = Cm0 - t.Cm0, Cma - t.Cma, Cmq - t.Cmq
        CLde = Cmde = 0.0
    shift = (mass.x_cg - params.mass.x_cg) / params.geometry.chord
    return Derivatives(
        CL0=CL0,
        CLa=CLa,
        CLq=CLq,
        CLdf=lon.CLdf,
        CLde=CLde,
        CD0=lon.CD0,
        CDa=lon.CDa,
        CDa2=lon.CDa2,
        Cm0=Cm0 + CL0 * shift,
        Cma=Cma + CLa * shift,
        Cmq=Cmq,
        Cmde=Cmde,
        CYb=lat.CYb + fin.CYb,
        CYp=lat.CYp + fin.CYp,
        CYp_a=fin_now.CYp_a,
        CYdr=lat.CYdr * rudder,
        Clb=lat.Clb + fin.Clb,
        Clb_a=fin_now.Clb_a,
        Clp=lat.Clp,
        Clr=lat.Clr + fin.Clr,
        Clr_a=fin_now.Clr_a,
        Clda=lat.Clda,
        Cldr=lat.Cldr * rudder,
        Cnb=lat.Cnb + fin.Cnb,
        Cnp=lat.Cnp + fin.Cnp,
        Cnp_a=fin_now.Cnp_a,
        Cnr=lat.Cnr + fin.Cnr,
        Cnda=lat.Cnda,
        Cnda_a=0.0,
        Cndr=lat.Cndr * rudder,
        CYr=lat.CYr + fin.CYr,
    )
