"""Vertical-tail contribution to the lateral derivatives, by component build-up
(DATCOM / Roskam Airplane Design Part VI Sec. 10.2.4.1 / Pamadi eqs. 4.594-4.618, read through
shared/research/literature.md section 4.4), for the fin that a tip loss leaves behind.

The remaining fin keeps the root chord, root leading edge and leading-edge sweep; its span is
(1 - x) b_v and its tip chord follows eq. 10. Arms l_v, z_v are measured from the damaged CG
(Table 1 axes: x aft, z up). Rate terms are per (p b / 2V), (r b / 2V); each alpha-dependent term is
returned as its value at alpha = 0 and its alpha slope there, the linear-in-alpha form of eq. 17.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from core.citation.damage import MassProperties, tip_chord
from core.citation.params import CitationParameters, Geometry, VerticalTail


@dataclass(frozen=True)
class FinPlanform:
    span: float
    root_chord: float
    tip_chord: float
    leading_edge_sweep: float
    root_leading_edge_x: float
    root_height: float

    @property
    def taper(self) -> float:
        return self.tip_chord / self.root_chord

    @property
    def area(self) -> float:
        return 0.5 * (self.root_chord + self.tip_chord) * self.span

    @property
    def aspect_ratio(self) -> float:
        return self.span**2 / self.area

    @property
    def mean_aerodynamic_chord(self) -> float:
        lam = self.taper
        return 2.0 / 3.0 * self.root_chord * (1 + lam + lam**2) / (1 + lam)

    @property
    def mac_height(self) -> float:
        """Height of the mean aerodynamic chord above the fin root."""
        lam = self.taper
        return self.span / 3.0 * (1 + 2 * lam) / (1 + lam)

    @property
    def half_chord_sweep(self) -> float:
        return np.arctan(np.tan(self.leading_edge_sweep) - 0.5 * (self.root_chord - self.tip_chord) / self.span)

    @property
    def aerodynamic_centre(self) -> tuple[float, float]:
        """(x, z) of the MAC quarter-chord point, Table 1 axes."""
        zbar = self.mac_height
        x = self.root_leading_edge_x + zbar * np.tan(self.leading_edge_sweep) + 0.25 * self.mean_aerodynamic_chord
        return x, self.root_height + zbar


def root_leading_edge_x(vt: VerticalTail) -> float:
    """Root leading edge x that puts the nominal fin's area centroid at the fitted centroid x of the
    fin mass (the fin's placement is not in the paper; see citation.toml)."""
    cr, ct, b = vt.root_chord, vt.tip_chord, vt.span
    area = 0.5 * (cr + ct) * b
    lam = ct / cr
    z_area = b / 3.0 * (1 + 2 * lam) / (1 + lam)  # spanwise area centroid
    half_chord_moment = b / 6.0 * (cr**2 + cr * ct + ct**2)  # integral of c^2 / 2 over the span
    return vt.centroid_x - np.tan(vt.leading_edge_sweep) * z_area - half_chord_moment / area


def remaining_fin(vt: VerticalTail, loss: float) -> FinPlanform | None:
    """The fin left after losing the top fraction `loss` of its span (None when nothing is left)."""
    if loss >= 1.0:
        return None
    return FinPlanform(
        span=(1.0 - loss) * vt.span,
        root_chord=vt.root_chord,
        tip_chord=tip_chord(vt, loss),
        leading_edge_sweep=vt.leading_edge_sweep,
        root_leading_edge_x=root_leading_edge_x(vt),
        root_height=vt.tip_height - vt.span,
    )


def lift_curve_slope(aspect_ratio: float, mach: float, half_chord_sweep: float, kappa: float = 1.0) -> float:
    """DATCOM (Helmbold-Diederich) lift-curve slope per rad:
    2 pi A / (2 + sqrt(A^2 beta^2 / kappa^2 (1 + tan^2 L_c/2 / beta^2) + 4)), beta^2 = 1 - M^2."""
    beta2 = 1.0 - mach**2
    root = np.sqrt(aspect_ratio**2 * beta2 / kappa**2 * (1.0 + np.tan(half_chord_sweep) ** 2 / beta2) + 4.0)
    return 2.0 * np.pi * aspect_ratio / (2.0 + root)


def sidewash_factor(area_ratio: float, geo: Geometry) -> float:
    """eta_v (1 + d sigma / d beta) = 0.724 + 3.06 (S_v/S)/(1 + cos L_c/4) + 0.4 z_w/d_f + 0.009 A."""
    return (
        0.724
        + 3.06 * area_ratio / (1.0 + np.cos(geo.wing_quarter_chord_sweep))
        + 0.4 * geo.wing_root_height_over_body_depth
        + 0.009 * geo.aspect_ratio
    )


def span_factor(fin_span: float, body_depth: float) -> float:
    """k_v of Roskam Part VI Fig. 10.12: 0.75 up to b_v/d_f = 2, linear to 1 at 3.5."""
    ratio = fin_span / body_depth
    return float(np.clip(0.75 + (ratio - 2.0) / 6.0, 0.75, 1.0))


@dataclass(frozen=True)
class VerticalTailTerms:
    """Fin contributions; *_a are the alpha slopes at alpha = 0 (per rad)."""

    CYb: float = 0.0
    Cnb: float = 0.0
    Clb: float = 0.0
    Clb_a: float = 0.0
    CYp: float = 0.0
    CYp_a: float = 0.0
    Cnp: float = 0.0
    Cnp_a: float = 0.0
    CYr: float = 0.0
    Cnr: float = 0.0
    Clr: float = 0.0
    Clr_a: float = 0.0

    def __sub__(self, other: VerticalTailTerms) -> VerticalTailTerms:
        return VerticalTailTerms(**{f.name: getattr(self, f.name) - getattr(other, f.name) for f in fields(self)})


def fin_side_force_slope(params: CitationParameters, fin: FinPlanform, mach: float) -> float:
    """CYbeta_v = -k_v CLalpha_v eta_v (1 + d sigma/d beta) S_v / S."""
    vt, geo = params.vertical_tail, params.geometry
    kappa = vt.section_lift_slope / (2.0 * np.pi)
    cla = lift_curve_slope(vt.effective_aspect_ratio_factor * fin.aspect_ratio, mach, fin.half_chord_sweep, kappa)
    ratio = fin.area / geo.S
    return -span_factor(fin.span, vt.body_depth_at_fin) * cla * sidewash_factor(ratio, geo) * ratio


def vertical_tail_terms(params: CitationParameters, mass: MassProperties, mach: float) -> VerticalTailTerms:
    """Fin terms of CYbeta, Cnbeta, Clbeta, CYp, Cnp, CYr, Cnr, Clr for the damaged fin and CG.

    With L = l_v cos a + z_v sin a and Z = z_v cos a - l_v sin a (dL/da = Z, dZ/da = -L):
    Cnb = -CYb L/b, Clb = CYb Z/b, CYr = -2 CYb L/b, Cnr = 2 CYb L^2/b^2, Clr = -2 CYb L Z/b^2,
    CYp = 2 CYb (Z - z_v)/b, Cnp = -2 CYb L (Z - z_v)/b^2 (Pamadi's forms of CYp, Cnp)."""
    fin = remaining_fin(params.vertical_tail, mass.tail_loss)
    if fin is None or fin.span <= 0.0:
        return VerticalTailTerms()
    b = params.geometry.span
    cyb = fin_side_force_slope(params, fin, mach)
    x_ac, z_ac = fin.aerodynamic_centre
    l, z = x_ac - mass.x_cg, z_ac - mass.z_cg
    return VerticalTailTerms(
        CYb=cyb,
        Cnb=-cyb * l / b,
        Clb=cyb * z / b,
        Clb_a=-cyb * l / b,
        CYp=0.0,
        CYp_a=-2.0 * cyb * l / b,
        Cnp=0.0,
        Cnp_a=2.0 * cyb * l**2 / b**2,
        CYr=-2.0 * cyb * l / b,
        Cnr=2.0 * cyb * l**2 / b**2,
        Clr=-2.0 * cyb * l * z / b**2,
        Clr_a=-2.0 * cyb * (z**2 - l**2) / b**2,
    )
