"""The damaged Citation II's envelope on-line (seed 001 Fig. 1): sets at the current flight condition
and damage, and the PFD limits read from them.

The safe envelope of seed 001 is the intersection of the forward and the backward reachable sets of
the trim set over the horizon (Sec. V.B, VI.B; T = 1 s, Tables 3 and 6). A `SafeSets` gives that
intersection, max(forward, backward) <= 0, at any state points, from one of two sources:

* `database_sets`: the precomputed database interpolated at the current Mach, altitude and tail
  loss (core/envdb/interpolate.py, the paper's on-line path), labelled `database`;
* `solve_sets`: an exact solve at that condition (core/citation/cases.py `solve_citation_case`),
  run in the server's worker process where it is fast enough, labelled `exact`.
Both are `SolvedSets`: the two fields on a grid.

The PFD limits are slices of the safe sets through the current state (`reduced_limits`): the pitch
attitudes of the alpha-theta-q set at the current alpha and q (a pitch-limit indicator), the
sideslips of the beta-r set at the current yaw rate (the slip/skid index) and its yaw rates at the
current sideslip. The speed tape's limits come from the trim envelope of Sec. V.A along level flight
(`level_flight_speeds`): a speed where no (alpha = theta, flap, elevator, thrust) in the Table 2
bounds holds eq. 18 has no equilibrium (amber, as the RCAM's tape).

The product database (`product_cases`) differs from the paper's (`sfe db build --aircraft citation`
builds that one) where the paper's did not hold up between its nodes, measured against exact solves
at 50 % loss between the nodes (IoU of the safe sets, longitudinal / lateral):
* flight conditions: a full lattice, Mach 0.2-0.4 every 0.05 at 0-10 000 m every 2500 m, instead of
  the paper's "L" (Mach 0.2/0.3/0.4 at sea level, 0/5000/10 000 m at Mach 0.4). Off the L's legs its
  plane gave 0.90 / 0.86 at Mach 0.38, 5000 m (Mach and altitude act together, through the dynamic
  pressure); on a Mach line 0.1 apart, 0.93 / 0.96 at its mid-point, 0.05 apart 0.95-0.97 / 0.97-0.98;
  altitude lines 5000 m apart 0.89-0.95 / 0.89-0.91 at their mid-points;
* the target's trim grid 4 times finer than Table 2's (CitationCase.trim_refinement): Table 2's
  0.055 rad theta steps jump the target box by 3.2 deg between Mach 0.375 and 0.4, which capped the
  interpolated sets at 0.90-0.92 however dense the lattice;
* grids: lateral on Table 6's 200^2, longitudinal on 41^3 instead of Table 3's 100^3 (1.3 s a case
  instead of 38 s on this 2-core machine).
It is built in the background by a fresh server, the cases nearest the flight first.
"""

from __future__ import annotations

import math
import os
import shutil
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from core.citation.cases import CitationCase, paper_cases
from core.envdb.interpolate import EnvelopeDatabase
from core.hj.grid import Grid

SAFE_HORIZON_S = 1.0  # T of Tables 3 and 6
PRODUCT_LONGITUDINAL_NODES = 41
SLICE_NODES = 161  # points along a slice; the zero crossings between them are interpolated linearly


PRODUCT_MACHS = (0.2, 0.25, 0.3, 0.35, 0.4)
PRODUCT_ALTITUDES_M = (0.0, 2500.0, 5000.0, 7500.0, 10000.0)
PRODUCT_TRIM_REFINEMENT = 4


def product_flight_conditions() -> list[tuple[float, float]]:
    """The paper's Mach and altitude ranges as a full lattice, twice as dense (module docstring)."""
    return [(m, h) for h in PRODUCT_ALTITUDES_M for m in PRODUCT_MACHS]


def product_cases(near: tuple[float, float] | None = None) -> list[CitationCase]:
    """The server's database (module docstring): every loss of the paper at the product's flight
    conditions, snapshots every 0.25 s up to 1.5 s as the paper's database; those nearest `near`
    (Mach, altitude_m) first, so that an interrupted build has what the flight needs."""
    fcs = product_flight_conditions()
    if near is not None:
        fcs.sort(key=lambda fc: abs(fc[0] - near[0]) / 0.05 + abs(fc[1] - near[1]) / 2500.0)
    settings = dict(trim_refinement=PRODUCT_TRIM_REFINEMENT)
    cases = paper_cases("lateral", flight_conditions=fcs, **settings)
    cases += paper_cases("longitudinal", flight_conditions=fcs, shape=(PRODUCT_LONGITUDINAL_NODES,) * 3, **settings)
    return sorted(cases, key=lambda c: fcs.index((c.mach, c.altitude_m)))


# ----------------------------------------------------------------------------- slices


def interval_around(coords: np.ndarray, safe: np.ndarray, current: float) -> tuple[float | None, float | None] | None:
    """The interval of {safe <= 0} along one line (node coordinates `coords`, increasing, values
    `safe`, NaN outside the grid) that contains `current`, or the one nearest it; its ends at the
    zero crossings (linear between nodes), None where it reaches the end of the line (no bound within
    the grid). None where the line holds no safe point."""
    inside = np.isfinite(safe) & (safe <= 0.0)
    if not inside.any():
        return None
    runs = np.flatnonzero(np.diff(np.concatenate(([0], inside.astype(np.int8), [0]))))
    starts, ends = runs[0::2], runs[1::2] - 1  # node index ranges of the safe runs
    lo_x, hi_x = coords[starts], coords[ends]
    gap = np.where(current < lo_x, lo_x - current, np.where(current > hi_x, current - hi_x, 0.0))
    k = int(np.argmin(gap))
    i0, i1 = int(starts[k]), int(ends[k])
    return _crossing(coords, safe, i0, i0 - 1), _crossing(coords, safe, i1, i1 + 1)


def _crossing(coords: np.ndarray, safe: np.ndarray, inner: int, outer: int) -> float | None:
    """Where safe = 0 between an inside node and its outside neighbour; None past the line's end
    or where the neighbour is unknown (outside the grid)."""
    if outer < 0 or outer >= coords.size or not np.isfinite(safe[outer]):
        return None
    a, b = safe[inner], safe[outer]
    w = a / (a - b) if b != a else 0.0
    return float(coords[inner] + w * (coords[outer] - coords[inner]))


# ----------------------------------------------------------------------------- the sets


class SafeSets(Protocol):
    """max(forward, backward) at the horizon, for one motion: `at(points)` (points (ndim, ...)) on
    the grid it is defined on; `source` "database" or "exact"."""

    @property
    def grid(self) -> Grid: ...

    @property
    def source(self) -> str: ...

    def at(self, points: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class SolvedSets:
    grid: Grid
    forward: np.ndarray
    backward: np.ndarray
    target_box: tuple | None  # the trim set's box the sets reach from and to (None: not known)
    source: str = "exact"  # or "database": interpolated (`database_sets`)

    def at(self, points: np.ndarray) -> np.ndarray:
        return np.maximum(self.grid.interpolate(self.forward, points), self.grid.interpolate(self.backward, points))


def database_sets(db: EnvelopeDatabase, mach: float, altitude_m: float, tail_loss_percent: float) -> SolvedSets:
    """The database (one motion) interpolated at a condition, on its grid: the weighted sum of the
    stored signed distances (core/envdb/interpolate.py), once, so that a frame's slices read one
    field; raises ValueError where the condition leaves the database."""
    q = dict(mach=mach, altitude_m=altitude_m, tail_loss_percent=tail_loss_percent, horizon_s=SAFE_HORIZON_S)
    return SolvedSets(db.grid, db.value("forward", **q), db.value("backward", **q), None, source="database")


def solve_sets(motion: str, mach: float, altitude_m: float, tail_loss_percent: float) -> SolvedSets:
    """An exact solve of one motion at one condition on the product grid (the worker process runs it)."""
    from core.citation.cases import solve_citation_case

    shape = (PRODUCT_LONGITUDINAL_NODES,) * 3 if motion == "longitudinal" else None
    case = CitationCase(
        motion,
        mach,
        altitude_m,
        tail_loss_percent,
        shape=shape,
        horizon_s=SAFE_HORIZON_S,
        horizon_step_s=SAFE_HORIZON_S,
        trim_refinement=PRODUCT_TRIM_REFINEMENT,
    )
    result = solve_citation_case(case)
    box = tuple(tuple(edge) for edge in result.metadata["trim_box"])
    return SolvedSets(result.grid, result.forward[-1], result.backward[-1], box)


# ----------------------------------------------------------------------------- the limits


@dataclass(frozen=True)
class ReducedLimits:
    """Slices of the safe sets through the current state, rad and rad/s; a None interval: the slice
    holds no safe point; a None end: no bound within the grid."""

    theta: tuple[float | None, float | None] | None
    beta: tuple[float | None, float | None] | None
    r: tuple[float | None, float | None] | None


def _slice(sets: SafeSets, point: Sequence[float], axis: int) -> tuple[float | None, float | None] | None:
    coords = np.linspace(sets.grid.lo[axis], sets.grid.hi[axis], SLICE_NODES)
    pts = np.repeat(np.asarray(point, dtype=float)[:, None], SLICE_NODES, axis=1)
    pts[axis] = coords
    return interval_around(coords, sets.at(pts), point[axis])


def reduced_limits(
    longitudinal: SafeSets | None,
    lateral: SafeSets | None,
    alpha: float,
    theta: float,
    q: float,
    beta: float,
    r: float,
) -> ReducedLimits:
    """The pitch, sideslip and yaw-rate limits at the state (module docstring); a motion without
    sets gives no limits (None)."""
    theta_lim = None if longitudinal is None else _slice(longitudinal, (alpha, theta, q), 1)
    beta_lim = r_lim = None
    if lateral is not None:
        beta_lim = _slice(lateral, (beta, r), 0)
        r_lim = _slice(lateral, (beta, r), 1)
    return ReducedLimits(theta=theta_lim, beta=beta_lim, r=r_lim)


# ----------------------------------------------------------------------------- the speed tape


@dataclass(frozen=True)
class LevelFlightSpeeds:
    """Whether level flight trims (Sec. V.A, eq. 18-20 with theta = alpha) at each true airspeed."""

    tas_mps: np.ndarray
    trimmable: np.ndarray  # bool, per speed
    altitude_m: float
    tail_loss_percent: float

    def no_equilibrium_bands_mps(self) -> list[tuple[float, float]]:
        """Speed ranges without a level trim, as [lo, hi] in m/s; the sweep's ends open (inf)."""
        bands, V, ok = [], self.tas_mps, self.trimmable
        start = None
        for i in range(V.size):
            if not ok[i] and start is None:
                start = i
            if (ok[i] or i == V.size - 1) and start is not None:
                end = i if not ok[i] else i - 1
                lo = -math.inf if start == 0 else 0.5 * (V[start - 1] + V[start])
                hi = math.inf if end == V.size - 1 else 0.5 * (V[end] + V[end + 1])
                bands.append((lo, hi))
                start = None
        return bands


def level_flight_speeds(
    tail_loss_percent: float, altitude_m: float, tas_mps: np.ndarray | None = None
) -> LevelFlightSpeeds:
    """The level-flight trim along a speed sweep (default 30-250 m/s every 2.5 m/s, within the
    model's Mach range) at one altitude and tail loss: a speed trims where some grid alpha of Table 2
    with theta = alpha is trimmed (core/citation/trim.py; flap and elevator are both free, so the
    trimmed alphas form an interval at each speed)."""
    from core.atmosphere import speed_of_sound
    from core.citation.model import MACH_RANGE, citation_model
    from core.citation.trim import longitudinal_trim_envelope, trim_grid

    a = float(speed_of_sound(altitude_m))
    V = np.arange(30.0, 250.01, 2.5) if tas_mps is None else np.asarray(tas_mps, dtype=float)
    V = V[(V / a >= MACH_RANGE[0]) & (V / a <= MACH_RANGE[1])]
    ok = np.zeros(V.size, dtype=bool)
    for i, v in enumerate(V):
        model = citation_model(tail_loss_percent, v / a, altitude_m)
        b = model.params.bounds
        alpha = trim_grid(b.alpha_min, b.alpha_max, model.params.trim.alpha_res)
        ok[i] = bool(longitudinal_trim_envelope(model, alpha=alpha, theta=alpha, paired=True).trimmed.any())
    return LevelFlightSpeeds(V, ok, float(altitude_m), float(tail_loss_percent))


def product_store_path() -> Path:
    """The server's product database: $SFE_CITATION_PRODUCT_DB, else beside the RCAM's value database.
    Its own store, not `sfe db build --aircraft citation`'s (other grids and lattice)."""
    return Path(os.environ.get("SFE_CITATION_PRODUCT_DB", Path.home() / ".cache" / "sfe" / "citation_product.zarr"))


# what the stored sets depend on besides the product's settings: a store built by other numerics
# or another parameter file is stale and rebuilt, never used (as the RCAM's, core/rcam/database.py)
NUMERICS_SOURCES = (
    "citation/aero.py",
    "citation/box_lsq.py",
    "citation/cases.py",
    "citation/damage.py",
    "citation/derivatives.py",
    "citation/dynamics.py",
    "citation/model.py",
    "citation/params.py",
    "citation/reach.py",
    "citation/tailplane.py",
    "citation/trim.py",
    "citation/vertical_tail.py",
    "data/citation.toml",
)


def product_fingerprint() -> str:
    """Hash of the product's cases (lattice, grids, settings), the level-set package and the
    Citation numerics above."""
    from core.envdb.store import sources_fingerprint

    return sources_fingerprint(
        NUMERICS_SOURCES, repr([(c.coords, c.shape, c.trim_refinement) for c in product_cases()])
    )


def build_product_database(
    store_path: str, near: tuple[float, float] | None = None, progress: bool = True, scheduler: str = "serial"
) -> None:
    """Solve the product cases missing from the store at `store_path`, those nearest `near` first,
    in this process or through `scheduler` (core/envdb/build.py; the server runs it serially in a
    low-priority child, server/database_build.py). A store
    of other numerics (`product_fingerprint`) is removed first: it is the product's own."""
    from core.citation.cases import solve_citation_case
    from core.envdb.build import build
    from core.envdb.store import EnvelopeStore

    fingerprint = product_fingerprint()
    if Path(store_path).exists() and EnvelopeStore(store_path).root.attrs.get("fingerprint") != fingerprint:
        print(f"citation product database {store_path}: built by other numerics; rebuilt", flush=True)
        shutil.rmtree(store_path)
    store = EnvelopeStore(store_path)
    store.root.attrs["fingerprint"] = fingerprint
    report = build(store, product_cases(near), solve_citation_case, scheduler=scheduler, progress=progress)
    print(
        f"citation product database {store_path}: {len(report.computed)} cases computed, "
        f"{len(report.skipped)} stored before, {len(report.failed)} without a trim set, {report.wall_s:.0f} s"
    )


def open_product_database(store_path: str | Path) -> dict[str, EnvelopeDatabase]:
    """{motion: EnvelopeDatabase} of the product store; raises OSError or ValueError where it is
    missing, built by other numerics, or holds no case of a motion."""
    from core.citation.database import open_database
    from core.envdb.store import EnvelopeStore

    store = EnvelopeStore(store_path, mode="r")
    built, current = store.root.attrs.get("fingerprint"), product_fingerprint()
    if built != current:
        raise ValueError(f"built by other numerics or settings (fingerprint {built}, current {current})")
    return {motion: open_database(motion, store) for motion in ("longitudinal", "lateral")}


if __name__ == "__main__":
    import sys

    # python -m core.citation.online STORE [MACH ALTITUDE_M]
    build_product_database(sys.argv[1], (float(sys.argv[2]), float(sys.argv[3])) if len(sys.argv) == 4 else None)
