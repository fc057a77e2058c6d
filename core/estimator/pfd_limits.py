"""PFD limits for the current state (seed 000 Sec. 3): the bands the speed tape, the vertical-speed
tape and the bank scale show, as ranges to *avoid* on each tape's own scale.

* Speed tape (IAS knots), along V at the current flight-path angle:
  amber where no equilibrium exists (the trim inputs of eq. 19 / eq. 32 leave their bounds),
  red where the safe manoeuvring envelope (forward ∩ backward reachable set over the horizon,
  Sec. 2.3) is left.
* Vertical-speed tape (ft/min), the same along gamma at the current airspeed, with
  h_dot = V sin(gamma) (V true airspeed).
* Bank scale: amber at the fixed 35 deg mark, red beyond phi_max of eq. 28 (uncapped; the cap of
  eq. 29 *is* the amber mark).

Band edges are not quantised to a grid. The trim condition is closed form, so the amber edges come
from the signed trim margin of core.rcam.envelope (the same stable trim envelope the reachability
targets) evaluated on a fine line through the current state and located by linear
interpolation of its zero crossing. The red edges come from the envelope's value functions
(set = value <= 0): the value max(forward, backward) is interpolated linearly to the current
gamma (speed tape) or V (VS tape) between grid rows/columns, and its zero crossing along the tape
is interpolated between grid nodes.

True airspeed is converted to IAS with the ISA density at the current altitude (core.atmosphere),
after adding the airspeed sensor's estimated bias (`reading_offset_mps`, core.estimator.air_data):
the speed tape's pointer shows the reading, so a limit goes where the reading will be when the
aircraft reaches it.
Outside the envelope's grid nothing is known, so the red band runs on to the end of the tape's
scale (`TapeScales`): the display never shows as safe a range nobody computed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.atmosphere import FPM_PER_MPS, KT_PER_MPS, cas_to_tas, tas_to_ias_kt
from core.rcam.bank import max_bank_angle
from core.rcam.envelope import trim_margin
from core.rcam.vgamma import VGammaModel

Bands = list[list[float]]


@dataclass(frozen=True)
class TapeScales:
    """The ends of each tape's scale: where bands that leave the computed domain stop."""

    speed_kt: tuple[float, float] = (0.0, 400.0)
    vs_fpm: tuple[float, float] = (-8000.0, 8000.0)
    samples: int = 801  # points of the fine line the trim margin is evaluated on
    max_gamma_rad: float = np.radians(60.0)  # steepest flight path the VS tape's trim line covers


@dataclass(frozen=True)
class PfdBands:
    speed_amber_kt: Bands
    speed_red_kt: Bands
    vs_amber_fpm: Bands
    vs_red_fpm: Bands
    phi_max_rad: float  # eq. 28, uncapped
    bank_amber_rad: float


def equilibrium_margin(model: VGammaModel, V, gamma, phi=0.0, beta=0.0) -> np.ndarray:
    """>= 0 exactly where a stable equilibrium exists: minus core.rcam.envelope.trim_margin (the stable
    trim envelope of eq. 19 / eq. 32 as an implicit function, negative inside), broadcast over
    one-dimensional V and gamma and squeezed to the line the caller passes."""
    with np.errstate(divide="ignore", invalid="ignore"):  # zero-width bounds: inf/NaN = outside
        margin = -trim_margin(model, np.atleast_1d(V), np.atleast_1d(gamma), phi, beta)
    return margin.reshape(np.broadcast_shapes(np.shape(V), np.shape(gamma)))


def outside_intervals(x: np.ndarray, margin: np.ndarray) -> list[tuple[float, float]]:
    """Intervals of the increasing samples x where margin < 0; edges by linear interpolation of the
    zero crossing between neighbouring samples. NaN counts as outside."""
    x = np.asarray(x, dtype=float)
    m = np.where(np.isfinite(margin), margin, -1.0)
    inside = m >= 0.0
    if inside.all():
        return []
    if not inside.any():
        return [(float(x[0]), float(x[-1]))]
    i = np.flatnonzero(inside[1:] != inside[:-1])
    # m[i] and m[i+1] have opposite signs (or one is zero): the crossing lies between them.
    denom = m[i] - m[i + 1]
    frac = np.divide(m[i], denom, out=np.zeros_like(denom), where=denom != 0.0)
    edges = x[i] + np.clip(frac, 0.0, 1.0) * (x[i + 1] - x[i])
    bounds = []
    start = float(x[0]) if not inside[0] else None
    for e, enters_outside in zip(edges, inside[i], strict=True):
        if enters_outside:
            start = float(e)
        else:
            assert start is not None  # crossings alternate: a run that ends has begun
            bounds.append((start, float(e)))
            start = None
    if start is not None:
        bounds.append((start, float(x[-1])))
    return bounds


def _extend_to_scale(intervals, x_lo, x_hi, to_tape, scale) -> Bands:
    """Map intervals of the physical variable onto the tape; runs touching the end of the computed
    domain continue to the end of the scale. Clipped to the scale, empty pieces dropped."""
    out = []
    for lo, hi in intervals:
        a = scale[0] if lo <= x_lo else float(to_tape(lo))
        b = scale[1] if hi >= x_hi else float(to_tape(hi))
        a, b = max(a, scale[0]), min(b, scale[1])
        if b > a:
            out.append([round(a, 3), round(b, 3)])
    return out


def safe_value(envelope) -> np.ndarray:
    """Value function of the safe manoeuvring envelope forward ∩ backward: max of the two (<= 0 inside)."""
    return np.maximum(envelope.forward_value, envelope.backward_value)


def _interp_line(axis: np.ndarray, field: np.ndarray, x: float) -> np.ndarray | None:
    """field's slice at coordinate x along axis 0, linear between neighbouring slices; None outside."""
    if not axis[0] <= x <= axis[-1]:
        return None
    j = int(np.clip(np.searchsorted(axis, x) - 1, 0, axis.size - 2))
    w = (x - axis[j]) / (axis[j + 1] - axis[j])
    return (1.0 - w) * field[j] + w * field[j + 1]


def speed_tape(
    model: VGammaModel,
    envelope,
    V,
    gamma,
    phi,
    beta,
    altitude_m,
    scales: TapeScales = TapeScales(),
    reading_offset_mps: float = 0.0,
) -> tuple[Bands, Bands]:
    """(amber, red) IAS-knot bands along V at the current gamma, on the scale of an airspeed reading
    `reading_offset_mps` above the true airspeed (module docstring)."""
    v_lo, v_hi = cas_to_tas(np.array(scales.speed_kt) / KT_PER_MPS, altitude_m) - reading_offset_mps
    v_lo, v_hi = max(float(v_lo), 1.0), float(v_hi)
    line = np.linspace(v_lo, v_hi, scales.samples)
    # IAS along the line in one ISA evaluation; edges are interpolated on it (smooth, monotonic).
    ias_line = tas_to_ias_kt(line + reading_offset_mps, altitude_m)
    to_ias = lambda v: np.interp(v, line, ias_line)  # noqa: E731
    amber = _extend_to_scale(
        outside_intervals(line, equilibrium_margin(model, line, gamma, phi, beta)), v_lo, v_hi, to_ias, scales.speed_kt
    )
    if envelope is None:
        return amber, []
    Vg = np.asarray(envelope.V, dtype=float)
    row = _interp_line(np.asarray(envelope.gamma, dtype=float), safe_value(envelope), gamma)
    red_intervals = [(Vg[0], Vg[-1])] if row is None else outside_intervals(Vg, -row)
    # Below and above the grid nothing was computed: avoid.
    red_intervals = [(v_lo, Vg[0])] + red_intervals + [(Vg[-1], v_hi)]
    red = _extend_to_scale(_merge(red_intervals), v_lo, v_hi, to_ias, scales.speed_kt)
    return amber, red


def vs_tape(
    model: VGammaModel, envelope, V, gamma, phi, beta, scales: TapeScales = TapeScales()
) -> tuple[Bands, Bands]:
    """(amber, red) ft/min bands along gamma at the current airspeed; h_dot = V sin(gamma)."""
    to_fpm = lambda g: V * np.sin(g) * FPM_PER_MPS  # noqa: E731
    s = np.clip(np.array(scales.vs_fpm) / (V * FPM_PER_MPS), -1.0, 1.0)
    g_lo = max(float(np.arcsin(s[0])), -scales.max_gamma_rad)
    g_hi = min(float(np.arcsin(s[1])), scales.max_gamma_rad)
    line = np.linspace(g_lo, g_hi, scales.samples)
    amber = _extend_to_scale(
        outside_intervals(line, equilibrium_margin(model, V, line, phi, beta)), g_lo, g_hi, to_fpm, scales.vs_fpm
    )
    if envelope is None:
        return amber, []
    Gg = np.asarray(envelope.gamma, dtype=float)
    col = _interp_line(np.asarray(envelope.V, dtype=float), safe_value(envelope).T, V)
    red_intervals = [(Gg[0], Gg[-1])] if col is None else outside_intervals(Gg, -col)
    red_intervals = [(g_lo, Gg[0])] + red_intervals + [(Gg[-1], g_hi)]
    red = _extend_to_scale(_merge(red_intervals), g_lo, g_hi, to_fpm, scales.vs_fpm)
    return amber, red


def _merge(intervals) -> list[tuple[float, float]]:
    """Union of intervals (empty ones dropped), sorted."""
    out: list[list[float]] = []
    for lo, hi in sorted((lo, hi) for lo, hi in intervals if hi > lo):
        if out and lo <= out[-1][1]:
            out[-1][1] = max(out[-1][1], hi)
        else:
            out.append([lo, hi])
    return [(a, b) for a, b in out]


def trim_exists(model: VGammaModel, V_grid, gamma_grid, phi=0.0, beta=0.0) -> bool:
    """Whether any equilibrium exists on the (V, gamma) grid at the current bank and sideslip."""
    with np.errstate(divide="ignore", invalid="ignore"):
        margin = trim_margin(model, np.asarray(V_grid, dtype=float), np.asarray(gamma_grid, dtype=float), phi, beta)
    return bool((margin <= 0.0).any())


def pfd_bands(
    model: VGammaModel,
    envelope,
    V: float,
    gamma: float,
    phi: float,
    beta: float,
    altitude_m: float,
    bank_amber_rad: float = np.radians(35.0),
    scales: TapeScales = TapeScales(),
    reading_offset_mps: float = 0.0,
) -> PfdBands:
    """All bands for one state. `envelope` (a ManeuveringEnvelope, or None for amber only) must
    have been computed at this bank angle; `model` carries the coefficients and bounds in use. `V`
    is the true airspeed; `reading_offset_mps` the airspeed reading's bias (speed_tape)."""
    speed_amber, speed_red = speed_tape(model, envelope, V, gamma, phi, beta, altitude_m, scales, reading_offset_mps)
    vs_amber, vs_red = vs_tape(model, envelope, V, gamma, phi, beta, scales)
    phi_max, _ = max_bank_angle(model, V, gamma)
    return PfdBands(
        speed_amber_kt=speed_amber,
        speed_red_kt=speed_red,
        vs_amber_fpm=vs_amber,
        vs_red_fpm=vs_red,
        phi_max_rad=float(phi_max),
        bank_amber_rad=float(bank_amber_rad),
    )
