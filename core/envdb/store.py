"""Chunked on-disk store of reachable-set value functions (Zarr v3), read lazily.

The offline half of the database approach of seed 001 (Fig. 1): every solved case (one aircraft
model at one flight condition and damage, one target, both time directions) is kept as its value
functions on the solver grid together with everything needed to interpret them again.

Layout of a store directory `NAME.zarr/`:

    /                                  group, attrs {"schema": "sfe/envelope-store/v1"}
    /cases/<case_id>/                  one group per case; <case_id> from `case_id(coords)`
        attrs:
          coords        {"motion": .., "mach": .., "altitude_m": .., "tail_loss_percent": .., ..}
          grid          {"axes": [names], "units": [..], "lo": [..], "hi": [..], "shape": [..]}
          horizons_s    [tau_0 = 0, tau_1, ..]      time-to-go of every stored snapshot
          solver        the SolverSettings fields the case was solved with
          metadata      free-form case description (model parameters, trim bounds, ...)
          percent_inside {"forward": [..], "backward": [..]}  % of grid nodes with v <= 0 per snapshot
          solve_s       wall time of the solve in the worker
          complete      true, written last: a case without it is unfinished and is recomputed
        target          float32 (*shape)               l(x), negative inside the target
        forward         float32 (n_horizons, *shape)   v(x, tau_k); tube up to tau_k = {v <= 0}
        backward        float32 (n_horizons, *shape)
        forward_distance, backward_distance   float32 (n_horizons, *shape)
                        signed distance to the boundary of {v <= 0} in normalised coordinates (each axis
                        divided by its span; core/hj/sets.from_mask), negative inside. The solver's v
                        is no distance (the tube clamp freezes it), so sets of neighbouring cases are
                        interpolated far more faithfully through these
                        (tests/citation/test_citation_reach_sets.py).

Arrays are chunked one snapshot at a time, split along the first grid axis into blocks of at most
CHUNK_CELLS cells, so a viewer or a point query reads only the slabs it touches.
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import zarr

from core.hj.grid import Grid

SCHEMA = "sfe/envelope-store/v1"
CHUNK_CELLS = 1 << 18
FIELDS = ("target", "forward", "backward", "forward_distance", "backward_distance")
NO_SET_DISTANCE = 1.0  # distance stored where a snapshot's set is empty (or -1 where it is everything)


CORE = Path(__file__).resolve().parents[1]


def sources_fingerprint(sources: tuple[str, ...], salt: str = "") -> str:
    """Hash of the level-set package (every file under core/hj), the files `sources` (paths under
    core/) and `salt`: what a stored database's values depend on, so that one built by other
    numerics or parameters is rebuilt, never used."""
    digest = hashlib.sha256(salt.encode())
    hj = sorted(p.relative_to(CORE).as_posix() for p in (CORE / "hj").rglob("*.py"))
    for name in (*hj, *sources):
        digest.update(name.encode())
        digest.update((CORE / name).read_bytes())
    return digest.hexdigest()[:16]


def case_id(coords: dict) -> str:
    """Stable, file-system safe name of a case from its coordinates (sorted keys)."""
    parts = []
    for key in sorted(coords):
        value = coords[key]
        text = f"{value:.6g}" if isinstance(value, (int, float, np.floating)) else str(value)
        parts.append(f"{key}-{text}")
    return re.sub(r"[^A-Za-z0-9_.+-]", "_", "__".join(parts))


@dataclass
class CaseResult:
    """What a case function returns and the store writes."""

    coords: dict
    grid: Grid
    axes: tuple[str, ...]
    units: tuple[str, ...]
    horizons_s: np.ndarray
    target: np.ndarray = field(repr=False)
    forward: np.ndarray = field(repr=False)
    backward: np.ndarray = field(repr=False)
    solver: dict = field(default_factory=dict)
    metadata: dict = field(default_factory=dict)
    solve_s: float = 0.0
    forward_distance: np.ndarray | None = field(default=None, repr=False)
    backward_distance: np.ndarray | None = field(default=None, repr=False)

    def with_distances(self) -> CaseResult:
        """Fill the signed-distance fields from the value snapshots (done on the worker)."""
        for d in ("forward", "backward"):
            if getattr(self, f"{d}_distance") is None:
                setattr(self, f"{d}_distance", np.stack([set_distance(self.grid, v <= 0.0) for v in getattr(self, d)]))
        return self

    @property
    def case_id(self) -> str:
        return case_id(self.coords)

    def percent_inside(self, direction: str) -> list[float]:
        values = getattr(self, direction)
        return [float(100.0 * np.count_nonzero(v <= 0.0) / v.size) for v in values]


@dataclass(frozen=True)
class StoredCase:
    """A case as stored; arrays are zarr arrays, read only where sliced."""

    case_id: str
    attrs: dict
    group: zarr.Group = field(repr=False)

    @property
    def coords(self) -> dict:
        return self.attrs["coords"]

    @property
    def grid(self) -> Grid:
        g = self.attrs["grid"]
        return Grid(tuple(g["lo"]), tuple(g["hi"]), tuple(g["shape"]))

    @property
    def horizons_s(self) -> np.ndarray:
        return np.asarray(self.attrs["horizons_s"], dtype=float)

    def array(self, name: str) -> zarr.Array:
        if name not in FIELDS:
            raise ValueError(f"array name {name!r} not in {list(FIELDS)}")
        return self.group[name]

    def percent_inside(self, direction: str) -> np.ndarray:
        return np.asarray(self.attrs["percent_inside"][direction], dtype=float)


def set_distance(grid: Grid, mask: np.ndarray) -> np.ndarray:
    """Signed distance of a node set (normalised coordinates), constant when it is empty or full."""
    from core.hj.sets import from_mask

    if not mask.any():
        return np.full(mask.shape, NO_SET_DISTANCE, dtype=np.float32)
    if mask.all():
        return np.full(mask.shape, -NO_SET_DISTANCE, dtype=np.float32)
    return from_mask(grid, mask).astype(np.float32)


def _chunks(shape: tuple[int, ...], leading: int | None) -> tuple[int, ...]:
    per_slab = int(np.prod(shape[1:])) if len(shape) > 1 else 1
    rows = max(1, min(shape[0], CHUNK_CELLS // max(per_slab, 1)))
    body = (rows,) + tuple(shape[1:])
    return body if leading is None else (1,) + body


class EnvelopeStore:
    """A directory store of cases (see the module docstring for the layout)."""

    def __init__(self, path, mode: str = "a"):
        if mode not in ("r", "a"):
            raise ValueError(f"mode: {mode!r} not in ['r', 'a']")
        self.path = Path(path)
        if mode == "r" and not self.path.exists():
            raise FileNotFoundError(f"envelope store {self.path} does not exist")
        self.root = zarr.open_group(str(self.path), mode=mode)
        if mode == "a" and "schema" not in self.root.attrs:
            self.root.attrs["schema"] = SCHEMA
        if self.root.attrs.get("schema") != SCHEMA:
            raise ValueError(f"{self.path}: schema {self.root.attrs.get('schema')!r} is not {SCHEMA!r}")

    def _cases(self):
        return self.root["cases"] if "cases" in self.root else None

    def case_ids(self, complete_only: bool = True) -> list[str]:
        cases = self._cases()
        if cases is None:
            return []
        names = sorted(cases.group_keys())
        return [n for n in names if not complete_only or cases[n].attrs.get("complete", False)]

    def has(self, cid: str) -> bool:
        cases = self._cases()
        return cases is not None and cid in cases and bool(cases[cid].attrs.get("complete", False))

    def read(self, cid: str) -> StoredCase:
        if not self.has(cid):
            raise KeyError(f"case {cid!r} is not (completely) in {self.path}")
        group = self.root["cases"][cid]
        return StoredCase(case_id=cid, attrs=dict(group.attrs), group=group)

    def cases(self) -> list[StoredCase]:
        return [self.read(cid) for cid in self.case_ids()]

    def write(self, result: CaseResult) -> str:
        """Write a case; arrays first, the `complete` flag last (an interrupted write is redone)."""
        cid = result.case_id
        result.with_distances()
        group = self.root.require_group("cases").require_group(cid)
        group.attrs["complete"] = False
        shape = result.grid.shape
        for name in FIELDS:
            data = np.asarray(getattr(result, name), dtype=np.float32)
            expected = shape if name == "target" else (len(result.horizons_s),) + shape
            if data.shape != expected:
                raise ValueError(f"case {cid}: {name} has shape {data.shape}, expected {expected}")
            arr = group.create_array(
                name,
                shape=data.shape,
                dtype="float32",
                overwrite=True,
                chunks=_chunks(shape, None if name == "target" else 1),
            )
            arr[...] = data
        group.attrs.update(
            {
                "coords": result.coords,
                "grid": {
                    "axes": list(result.axes),
                    "units": list(result.units),
                    "lo": list(result.grid.lo),
                    "hi": list(result.grid.hi),
                    "shape": list(result.grid.shape),
                },
                "horizons_s": [float(h) for h in result.horizons_s],
                "solver": result.solver,
                "metadata": result.metadata,
                "percent_inside": {d: result.percent_inside(d) for d in ("forward", "backward")},
                "solve_s": float(result.solve_s),
            }
        )
        group.attrs["complete"] = True
        return cid
