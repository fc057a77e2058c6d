"""Horizontal-tail contribution to the longitudinal derivatives (Cit_par's tail model: normal-force
slope 2 pi A_h / (A_h + 2), downwash gradient 4 / (A + 2), V_h / V = 1; literature.md 4.1), removed
from the data set when the whole tail is lost (seed 001 Sec. IV.A: 100 % takes the tailplane).
Rate terms per (q c-bar / 2V)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.citation.params import CitationParameters


@dataclass(frozen=True)
class TailplaneTerms:
    CL0: float
    CLa: float
    CLq: float
    Cm0: float
    Cma: float
    Cmq: float


def normal_force_slope(params: CitationParameters) -> float:
    A_h = params.horizontal_tail.aspect_ratio
    return 2.0 * np.pi * A_h / (A_h + 2.0)


def downwash_gradient(params: CitationParameters) -> float:
    return 4.0 / (params.geometry.aspect_ratio + 2.0)


def tailplane_terms(params: CitationParameters) -> TailplaneTerms:
    """CL_h = CNha (S_h/S) [alpha (1 - de/da) + i_h + 2 (l_h/c) q c/2V], Cm_h = -CL_h l_h / c
    (downwash at alpha = 0 is zero because the wing's CL0 is zero in the data set)."""
    ht, geo = params.horizontal_tail, params.geometry
    k = normal_force_slope(params) * ht.area / geo.S
    arm = ht.arm / geo.chord
    return TailplaneTerms(
        CL0=k * ht.incidence,
        CLa=k * (1.0 - downwash_gradient(params)),
        CLq=2.0 * k * arm,
        Cm0=-k * ht.incidence * arm,
        Cma=-k * (1.0 - downwash_gradient(params)) * arm,
        Cmq=-2.0 * k * arm**2,
    )
