"""On-line side of the envelope database of seed 001 (Fig. 1, Tables 7-8): interpolate stored cases.

A query (Mach, altitude, damage, horizon) becomes a weighted sum over the stored cases of one motion,
keyed by the coordinates the store schema names (core/envdb/store.py: mach, altitude_m,
tail_loss_percent). Per axis the weights are those of a polynomial in that coordinate
(`polynomial_weights`):
* "local": through the degree + 1 nearest nodes (Lagrange; exact at every node);
* "fit": least squares over all nodes of the axis, the regression the paper uses for Tables 7-8.
Linear (degree 1) in Mach and altitude, quadratic (degree 2, the paper's model) or linear in damage.
Flight conditions form an "L" (a Mach line at the corner's altitude, an altitude line at the
corner's Mach; the corner is the caller's: core/citation/database.py gives the paper's), so the
flight-condition weights are w_Mach(M) on the one line + w_alt(h) on the other - (the corner), a
plane through the L that reduces to plain 1-D interpolation on either line
(`flight_condition_weights`). A lattice with Mach lines at several altitudes (the server's product
database, core/citation/online.py) is interpolated on those lines instead, Mach along each line then
altitude across them, where they bracket the query. The same weights apply to the value functions (cell by cell, then
{v <= 0}) and to the stored size metric (% of grid nodes inside), so both interpolations of the
paper come from one place. Value functions are interpolated as the stored signed distances of the
sets by default (the solver's tube values are frozen inside the set and are no distance);
source="value" uses the raw values. Between stored horizons the value is linear in the horizon
(`horizon_weights`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from core.envdb.store import FIELDS, EnvelopeStore

DIRECTIONS = ("forward", "backward")


def polynomial_weights(nodes, x: float, degree: int, mode: str = "local") -> np.ndarray:
    """Weights w with sum_i w_i y_i = p(x) for the polynomial p of `degree` in the node coordinate:
    "local" interpolates the degree + 1 nearest nodes, "fit" is the least-squares fit over all."""
    nodes = np.asarray(nodes, dtype=float)
    if mode not in ("local", "fit"):
        raise ValueError(f"interpolation mode {mode!r} not in ['local', 'fit']")
    if degree < 0 or nodes.size < degree + 1:
        raise ValueError(f"degree {degree} needs at least {degree + 1} nodes, have {nodes.size}")
    w = np.zeros(nodes.size)
    exact = np.flatnonzero(np.isclose(nodes, x, rtol=0.0, atol=1e-9 * max(1.0, np.abs(nodes).max())))
    if mode == "local" and exact.size:
        w[exact[0]] = 1.0
        return w
    scale = max(np.ptp(nodes), 1e-12)
    if mode == "local":
        use = np.sort(np.argsort(np.abs(nodes - x), kind="stable")[: degree + 1])
    else:
        use = np.arange(nodes.size)
    z = (nodes[use] - nodes.mean()) / scale
    zx = (x - nodes.mean()) / scale
    V = np.vander(z, degree + 1, increasing=True)
    w[use] = np.vander(np.array([zx]), degree + 1, increasing=True)[0] @ np.linalg.pinv(V)
    return w


@dataclass(frozen=True)
class Method:
    """How a query interpolates: polynomial degree per axis and local vs least-squares fit."""

    damage_degree: int = 2
    flight_degree: int = 1
    mode: str = "local"


def _check_range(name: str, value: float, nodes, unit: str) -> None:
    lo, hi = float(np.min(nodes)), float(np.max(nodes))
    if not lo - 1e-9 <= value <= hi + 1e-9:
        raise ValueError(f"{name} {value:g} is outside the database range [{lo:g}, {hi:g}] {unit}")


def flight_condition_weights(
    flight_conditions, mach: float, altitude_m: float, corner: tuple[float, float], method: Method
) -> dict:
    """{(mach, altitude_m): weight} on the "L" of `flight_conditions` through `corner` (module docstring)."""
    fcs = list(flight_conditions)
    if (mach, altitude_m) in fcs:
        return {(mach, altitude_m): 1.0}
    rows = _rectangle_weights(fcs, mach, altitude_m, method)
    if rows is not None:
        return rows
    ref = corner
    machs = sorted(m for (m, h) in fcs if h == ref[1])
    alts = sorted(h for (m, h) in fcs if m == ref[0])
    if ref not in fcs:
        raise ValueError(f"the database lacks the reference condition Mach {ref[0]:g} at {ref[1]:g} m")
    _check_range("mach", mach, machs, "")
    _check_range("altitude_m", altitude_m, alts, "m")
    out: dict = {}
    if altitude_m != ref[1] or mach == ref[0]:
        # on the corner's Mach line only the altitude line counts (also under a least-squares fit)
        for h, w in zip(
            alts,
            polynomial_weights(alts, altitude_m, min(method.flight_degree, len(alts) - 1), method.mode),
            strict=True,
        ):
            out[(ref[0], h)] = out.get((ref[0], h), 0.0) + w
    if mach != ref[0]:
        for m, w in zip(
            machs, polynomial_weights(machs, mach, min(method.flight_degree, len(machs) - 1), method.mode), strict=True
        ):
            out[(m, ref[1])] = out.get((m, ref[1]), 0.0) + w
    if mach != ref[0] and altitude_m != ref[1]:
        out[ref] = out.get(ref, 0.0) - 1.0  # the plane through the "L"
    return {k: w for k, w in out.items() if abs(w) > 1e-12}


def _rectangle_weights(fcs, mach: float, altitude_m: float, method: Method) -> dict | None:
    """Weights over the Mach lines (two or more Machs at one altitude) that span the query's Mach,
    where they bracket its altitude (or one holds it): Mach interpolation on each line, then
    altitude interpolation (degree 1, local) across the lines. None otherwise: off the paper's L,
    whose one Mach line is at the corner's altitude, the L's plane applies."""
    lines: dict[float, list[float]] = {}
    for m, h in fcs:
        lines.setdefault(h, []).append(m)
    spanning = sorted(h for h, ms in lines.items() if len(ms) >= 2 and min(ms) - 1e-9 <= mach <= max(ms) + 1e-9)
    if not spanning or not spanning[0] <= altitude_m <= spanning[-1]:
        return None
    out: dict = {}
    across = polynomial_weights(spanning, altitude_m, min(1, len(spanning) - 1), "local")
    for h, wh in zip(spanning, across, strict=True):
        if abs(wh) <= 1e-12:
            continue
        machs = sorted(lines[h])
        degree = min(method.flight_degree, len(machs) - 1)
        for m, wm in zip(machs, polynomial_weights(machs, mach, degree, method.mode), strict=True):
            if abs(wm) > 1e-12:
                out[(m, h)] = out.get((m, h), 0.0) + wh * wm
    return out


def horizon_weights(horizons_s: np.ndarray, horizon_s: float) -> list[tuple[int, float]]:
    """[(snapshot index, weight)]: linear between the stored horizons, exact on one."""
    _check_range("horizon_s", horizon_s, horizons_s, "s")
    k = int(np.searchsorted(horizons_s, horizon_s, side="right") - 1)
    k = min(k, len(horizons_s) - 1)
    if np.isclose(horizons_s[k], horizon_s) or k == len(horizons_s) - 1:
        return [(k, 1.0)]
    f = (horizon_s - horizons_s[k]) / (horizons_s[k + 1] - horizons_s[k])
    return [(k, 1.0 - f), (k + 1, f)]


class EnvelopeDatabase:
    """Interpolated value functions and size metrics of one motion (module docstring); `corner`:
    the (Mach, altitude_m) where the lattice's Mach and altitude lines meet.

    Arrays are read from the store on first use and kept in memory (lazy, per case snapshot)."""

    def __init__(self, store: EnvelopeStore | str, motion: str, corner: tuple[float, float]):
        self.store = store if isinstance(store, EnvelopeStore) else EnvelopeStore(store, mode="r")
        self.motion = motion
        self.corner = (float(corner[0]), float(corner[1]))
        self.cases = {}
        for stored in self.store.cases():
            c = stored.coords
            if c.get("motion") == motion:
                self.cases[(c["mach"], c["altitude_m"], c["tail_loss_percent"])] = stored
        if not self.cases:
            raise ValueError(f"the store {self.store.path} holds no complete {motion} case")
        first = next(iter(self.cases.values()))
        self.grid = first.grid
        self.horizons_s = first.horizons_s
        self.axes = tuple(first.attrs["grid"]["axes"])
        self.units = tuple(first.attrs["grid"]["units"])
        for stored in self.cases.values():
            if stored.grid != self.grid or not np.allclose(stored.horizons_s, self.horizons_s):
                raise ValueError(f"case {stored.case_id}: grid or horizons differ from the rest of the database")
        self._cache: dict = {}

    # -- the lattice
    @property
    def flight_conditions(self) -> list[tuple[float, float]]:
        return sorted({(m, h) for (m, h, _) in self.cases})

    def losses_at(self, mach: float, altitude_m: float) -> list[float]:
        return sorted(d for (m, h, d) in self.cases if (m, h) == (mach, altitude_m))

    def weights(self, mach: float, altitude_m: float, tail_loss_percent: float, method: Method = Method()) -> dict:
        """{(mach, altitude_m, loss): weight} of a query; raises if it leaves the database."""
        out: dict = {}
        for (m, h), wf in flight_condition_weights(
            self.flight_conditions, mach, altitude_m, self.corner, method
        ).items():
            losses = self.losses_at(m, h)
            _check_range("tail_loss_percent", tail_loss_percent, losses, "%")
            deg = min(method.damage_degree, len(losses) - 1)
            for d, wd in zip(losses, polynomial_weights(losses, tail_loss_percent, deg, method.mode), strict=True):
                if abs(wd) > 1e-12:
                    out[(m, h, d)] = out.get((m, h, d), 0.0) + wf * wd
        return out

    def snapshot(self, key, direction: str, k: int) -> np.ndarray:
        """One stored field (read from the store once, then cached); `direction` is a store field name."""
        if direction not in FIELDS:
            raise ValueError(f"field {direction!r} not in {list(FIELDS)}")
        ck = (key, direction, k)
        if ck not in self._cache:
            arr = self.cases[key].array(direction)
            self._cache[ck] = np.ascontiguousarray(arr[...] if direction == "target" else arr[k])
        return self._cache[ck]

    def value(
        self,
        direction: str,
        mach: float,
        altitude_m: float,
        tail_loss_percent: float,
        horizon_s: float = 1.0,
        method: Method = Method(),
        source: str = "distance",
    ) -> np.ndarray:
        """Interpolated field on the database grid; the set is {v <= 0}. `source`: "distance" (the
        stored signed distances of the sets, default) or "value" (the solver's value functions)."""
        if source not in ("distance", "value"):
            raise ValueError(f"source {source!r} not in ['distance', 'value']")
        if direction in DIRECTIONS and source == "distance":
            direction = f"{direction}_distance"
        terms = []
        for key, w in self.weights(mach, altitude_m, tail_loss_percent, method).items():
            if direction == "target":
                terms.append((self.snapshot(key, "target", 0), w))
            else:
                terms += [
                    (self.snapshot(key, direction, k), w * wh) for k, wh in horizon_weights(self.horizons_s, horizon_s)
                ]
        return weighted_sum([a for a, _ in terms], np.array([w for _, w in terms], dtype=np.float32))

    def percent_inside(
        self,
        direction: str,
        mach: float,
        altitude_m: float,
        tail_loss_percent: float,
        horizon_s: float = 1.0,
        method: Method = Method(),
    ) -> float:
        """Interpolated size metric (% grid nodes inside), from the stored metrics alone."""
        total = 0.0
        for key, w in self.weights(mach, altitude_m, tail_loss_percent, method).items():
            metric = self.cases[key].percent_inside(direction)
            total += w * sum(wh * metric[k] for k, wh in horizon_weights(self.horizons_s, horizon_s))
        return float(total)

    def value_at(
        self,
        direction: str,
        points,
        mach: float,
        altitude_m: float,
        tail_loss_percent: float,
        horizon_s: float = 1.0,
        method: Method = Method(),
        source: str = "distance",
    ) -> np.ndarray:
        """Interpolated field at state points of shape (ndim, ...): multilinear in the state,
        weighted over cases as `value`; NaN outside the grid."""
        if source not in ("distance", "value"):
            raise ValueError(f"source {source!r} not in ['distance', 'value']")
        if source == "distance":
            direction = f"{direction}_distance"
        pts = np.asarray(points, dtype=float)
        total = np.zeros(pts.shape[1:])
        for key, w in self.weights(mach, altitude_m, tail_loss_percent, method).items():
            for k, wh in horizon_weights(self.horizons_s, horizon_s):
                total = total + w * wh * self.grid.interpolate(self.snapshot(key, direction, k), pts)
        return total


@nb.njit(fastmath=True, cache=True)
def _axpy(out, a, w):
    # one serial pass per stored field: memory bound, and immune to the thread wake-up latency of
    # a parallel region on a busy machine
    for i in range(out.size):
        out[i] += w * a[i]


def weighted_sum(arrays: list[np.ndarray], weights: np.ndarray) -> np.ndarray:
    """sum_j w_j a_j without temporaries (a query must stay within milliseconds on 100^3 grids)."""
    if len(arrays) == 1 and weights[0] == 1.0:
        return arrays[0].copy()
    out = np.zeros(arrays[0].shape, dtype=np.float32)
    flat = out.reshape(-1)
    for a, w in zip(arrays, weights, strict=True):
        _axpy(flat, a.reshape(-1), np.float32(w))
    return out
