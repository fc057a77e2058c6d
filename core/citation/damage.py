"""Mass properties of the Citation II after a vertical-tail tip loss (seed 001 Sec. IV.B, eq. 10-14).

A loss fraction x in [0, 1) removes the top x of the fin span and x of the fin mass; x = 1 removes
the whole fin, the horizontal tail and the dorsal fin (eq. 12). Axes are those of Table 1 / Digital
Datcom: x from the nose aft, z up; the CG moves forward and down as tail mass goes.

Eq. 14 is applied literally: J_xx and J_yy take the z offsets only, J_zz the x offsets only, d
measured from the nominal CG, the lost part's own inertia that of a uniform rectangular prism (span
lost x chord at the cut x maximum airfoil thickness). The product of inertia J_zx, which eq. 14
does not cover, follows the same parallel-axis rule: J_zx + m_d Dx Dz - m_lost d_x d_z (a prism
aligned with the axes has no product of inertia of its own).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import least_squares

from core.citation.params import CitationParameters, HorizontalTail, NominalMass, VerticalTail

TOTAL_LOSS = 1.0 - 1e-9  # fractions at or above this are the 100 % case of eq. 12


@dataclass(frozen=True)
class LostPart:
    """A body removed by the damage: mass, centroid (Table 1 axes) and own inertia about it."""

    mass: float
    x: float
    z: float
    J_xx: float
    J_yy: float
    J_zz: float


@dataclass(frozen=True)
class MassProperties:
    tail_loss: float  # fraction of the fin span lost, 0..1
    mass: float  # kg
    J_xx: float  # kg m^2
    J_yy: float
    J_zz: float
    J_zx: float
    x_cg: float  # m from the nose, aft positive
    z_cg: float  # m, up positive
    thrust_arm: float  # r_z: thrust line above the CG, m
    vt_span: float  # remaining fin span, m
    vt_tip_chord: float | None  # eq. 10; None when the fin is gone

    @property
    def total_loss(self) -> bool:
        return self.tail_loss >= TOTAL_LOSS


def check_loss_fraction(loss: float) -> float:
    loss = float(loss)
    if not 0.0 <= loss <= 1.0:
        raise ValueError(f"tail_loss fraction {loss:g} is outside the allowed range [0, 1]")
    return loss


def tip_chord(vt: VerticalTail, loss: float) -> float:
    """Eq. 10: linear chord taper from root to tip, evaluated at the remaining span (1 - x) b."""
    return vt.root_chord + (vt.tip_chord - vt.root_chord) * (1.0 - loss)


def lost_parts(params: CitationParameters, loss: float) -> list[LostPart]:
    """The bodies removed at loss fraction x: the fin's top part, plus the tailplane and dorsal fin
    (lumped at one fitted centroid) at 100 %."""
    vt, ht, nom = params.vertical_tail, params.horizontal_tail, params.mass
    if loss <= 0.0:
        return []
    total = loss >= TOTAL_LOSS
    x = 1.0 if total else loss
    h, c, t = x * vt.span, tip_chord(vt, x), vt.thickness
    m = x * nom.vertical_tail_mass
    parts = [
        LostPart(
            m,
            vt.centroid_x,
            vt.tip_height - 0.5 * h,
            m * (h**2 + t**2) / 12.0,
            m * (h**2 + c**2) / 12.0,
            m * (c**2 + t**2) / 12.0,
        )
    ]
    if total:
        parts.append(_tail_and_dorsal_fin(nom, ht))
    return parts


def _tail_and_dorsal_fin(nom: NominalMass, ht: HorizontalTail) -> LostPart:
    """Horizontal tail (flat plate span x mean chord) and dorsal fin (point mass), lumped."""
    m_h = nom.horizontal_tail_mass
    b, c = ht.span, ht.mean_chord
    return LostPart(
        m_h + nom.dorsal_fin_mass,
        ht.lost_centroid_x,
        ht.lost_centroid_z,
        m_h * b**2 / 12.0,
        m_h * c**2 / 12.0,
        m_h * (b**2 + c**2) / 12.0,
    )


def _apply(nom: NominalMass, parts: list[LostPart]) -> tuple[float, float, float, np.ndarray]:
    """Eq. 11-14 for a list of removed bodies -> (mass, x_cg, z_cg, [J_xx, J_yy, J_zz, J_zx])."""
    m_lost = sum(p.mass for p in parts)
    m_d = nom.mass - m_lost  # eq. 11 / 12
    x_cg = m_d / nom.mass * nom.x_cg  # eq. 13
    z_cg = nom.mass / m_d * nom.z_cg
    dx, dz = x_cg - nom.x_cg, z_cg - nom.z_cg
    J = np.array([nom.J_xx + m_d * dz**2, nom.J_yy + m_d * dz**2, nom.J_zz + m_d * dx**2, nom.J_zx + m_d * dx * dz])
    for p in parts:  # eq. 14, offsets from the nominal CG
        px, pz = p.x - nom.x_cg, p.z - nom.z_cg
        J -= np.array([p.J_xx + p.mass * pz**2, p.J_yy + p.mass * pz**2, p.J_zz + p.mass * px**2, p.mass * px * pz])
    return m_d, x_cg, z_cg, J


def mass_properties(params: CitationParameters, loss: float) -> MassProperties:
    """Damaged mass, CG, inertia and thrust arm at tip-loss fraction `loss` (Table 1)."""
    loss = check_loss_fraction(loss)
    nom, vt = params.mass, params.vertical_tail
    m_d, x_cg, z_cg, J = _apply(nom, lost_parts(params, loss))
    # The thrust line does not move: its height above the CG grows as the CG drops.
    thrust_arm = nom.thrust_arm - (z_cg - nom.z_cg)
    total = loss >= TOTAL_LOSS
    return MassProperties(
        tail_loss=loss,
        mass=m_d,
        J_xx=J[0],
        J_yy=J[1],
        J_zz=J[2],
        J_zx=J[3],
        x_cg=x_cg,
        z_cg=z_cg,
        thrust_arm=thrust_arm,
        vt_span=0.0 if total else (1.0 - loss) * vt.span,
        vt_tip_chord=None if total else tip_chord(vt, loss),
    )


def fit_lost_part_geometry(
    params: CitationParameters, table: dict[float, tuple[float, float, float]]
) -> dict[str, float]:
    """Fin span, tip height, thickness and centroid x that make eq. 14 reproduce J_xx, J_yy, J_zz of
    the partial-loss rows `table` {loss: (J_xx, J_yy, J_zz)}: how the [FIT] values of the fin were
    obtained (the paper gives no fin dimensions)."""

    def residual(p):
        vt = replace(params.vertical_tail, span=p[0], tip_height=p[1], thickness=p[2], centroid_x=p[3])
        trial = replace(params, vertical_tail=vt)
        out = []
        for loss, ref in table.items():
            J = _apply(params.mass, lost_parts(trial, loss))[3][:3]
            out.extend((J - np.asarray(ref)) / np.asarray(ref))
        return out

    vt = params.vertical_tail
    sol = least_squares(residual, [vt.span, vt.tip_height, vt.thickness, vt.centroid_x], xtol=1e-12)
    return dict(zip(("span", "tip_height", "thickness", "centroid_x"), map(float, sol.x)))


def fit_lost_tail_centroid(
    params: CitationParameters, J_total_loss: tuple[float, float, float, float]
) -> dict[str, float]:
    """Centroid (x, z) of the lumped tailplane + dorsal fin that makes eq. 14 reproduce the 100 % row
    (J_xx, J_yy, J_zz, J_zx), in the least-squares sense of relative errors."""
    ref = np.asarray(J_total_loss)

    def residual(p):
        ht = replace(params.horizontal_tail, lost_centroid_x=p[0], lost_centroid_z=p[1])
        J = _apply(params.mass, lost_parts(replace(params, horizontal_tail=ht), 1.0))[3]
        return (J - ref) / ref

    ht = params.horizontal_tail
    sol = least_squares(residual, [ht.lost_centroid_x, ht.lost_centroid_z], xtol=1e-12)
    return {"lost_centroid_x": float(sol.x[0]), "lost_centroid_z": float(sol.x[1])}
