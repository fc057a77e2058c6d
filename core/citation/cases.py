"""The cases of the Citation envelope database (seed 001 Sec. V-VI, Fig. 1): what is solved offline.

`CitationCase` = motion (longitudinal alpha-theta-q / lateral beta-r), Mach, ISA altitude,
vertical-tail loss, with the grid and solver settings; `paper_cases` gives the lattice of the paper:
flight conditions Mach 0.2/0.3/0.4 at sea level and Mach 0.4 at 0/5000/10000 m (an "L" with its
corner at Mach 0.4, sea level), tail loss 0/25/50/75/100 %, one solve per case up to the longest
horizon with snapshots every 0.25 s, so the horizons 0.5-1.5 s all come from one tube (the tube is
monotone in the horizon). `solve_citation_case` is the case function that the generic builder
(core/envdb/build.py) runs; core/citation/database.py opens what it stored.
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

from core.envdb.store import CaseResult

if TYPE_CHECKING:
    from core.hj.solver import SolverSettings

SEA_LEVEL_MACHS = (0.2, 0.3, 0.4)
MACH_04_ALTITUDES_M = (0.0, 5000.0, 10000.0)
TAIL_LOSSES_PERCENT = (0.0, 25.0, 50.0, 75.0, 100.0)
LATERAL_TAIL_LOSSES_PERCENT = (0.0, 25.0, 50.0, 75.0)  # Fig. 29(d): no rudder, no lateral set at 100 %
REFERENCE_MACH = 0.4  # corner of the paper's "L" of flight conditions
REFERENCE_ALTITUDE_M = 0.0
HORIZON_STEP_S = 0.25
MAX_HORIZON_S = 1.5


@dataclass(frozen=True)
class CitationCase:
    motion: str  # "longitudinal" | "lateral"
    mach: float
    altitude_m: float
    tail_loss_percent: float
    shape: tuple[int, ...] | None = None  # None: Table 3 / Table 6 node counts
    horizon_s: float = MAX_HORIZON_S
    horizon_step_s: float = HORIZON_STEP_S
    scheme: str = "weno5"
    order: int = 3
    cfl: float = 1.2
    # narrow band half-width in cells (core/hj/band.py), 0: every cell every step. 16 cells update
    # only the cells near the front (bench/citation_reach.py times both ways) with masks within
    # 0.005 IoU of the every-cell solve's own accuracy against a 598^2 reference (lateral), and at
    # IoU >= 0.995 with the every-cell masks (both motions, every output). 8 cells fail early on the
    # thin lateral backward set (IoU 0.83 at 0.25 s): stale values at the band's edge flip the sign
    # of the almost flat value function ahead of its tips.
    band_cells: int = 16
    target: str = "box"
    # the target's trim grid this many times finer than Table 2's (1: Table 2). The product database
    # takes 4 (core/citation/online.py): on Table 2's 0.055 rad theta steps the target box jumps 3.2 deg
    # between neighbouring flight conditions, which no interpolation between them follows
    trim_refinement: int = 1

    @property
    def coords(self) -> dict:
        return {
            "motion": self.motion,
            "mach": float(self.mach),
            "altitude_m": float(self.altitude_m),
            "tail_loss_percent": float(self.tail_loss_percent),
        }

    def solver_settings(self) -> SolverSettings:
        from core.hj.solver import SolverSettings

        return SolverSettings(
            scheme=self.scheme, order=self.order, cfl=self.cfl, band_cells=self.band_cells, n_outputs=self.n_outputs
        )

    @property
    def n_outputs(self) -> int:
        n = self.horizon_s / self.horizon_step_s
        if abs(n - round(n)) > 1e-9 or round(n) < 1:
            raise ValueError(
                f"horizon_s {self.horizon_s:g} is not a multiple of horizon_step_s {self.horizon_step_s:g}"
            )
        return int(round(n))


def paper_flight_conditions() -> list[tuple[float, float]]:
    """(Mach, altitude) of seed 001 Sec. V-VI: Mach 0.2-0.4 at sea level, Mach 0.4 at 0-10000 m."""
    fcs = [(m, REFERENCE_ALTITUDE_M) for m in SEA_LEVEL_MACHS]
    return fcs + [(REFERENCE_MACH, h) for h in MACH_04_ALTITUDES_M if h != REFERENCE_ALTITUDE_M]


def paper_cases(
    motion: str,
    losses: Iterable[float] | None = None,
    flight_conditions: Iterable[tuple[float, float]] | None = None,
    **settings,
) -> list[CitationCase]:
    """Every flight condition x every tail loss (default: 0-100 % longitudinal, 0-75 % lateral)."""
    fcs = paper_flight_conditions() if flight_conditions is None else list(flight_conditions)
    if losses is None:
        losses = TAIL_LOSSES_PERCENT if motion == "longitudinal" else LATERAL_TAIL_LOSSES_PERCENT
    return [CitationCase(motion, m, h, loss, **settings) for (m, h) in fcs for loss in losses]


def solve_citation_case(case: CitationCase) -> CaseResult:
    """Case function of the Citation database: forward and backward tubes of one case."""
    from core.citation.model import citation_model
    from core.citation.reach import envelopes

    model = citation_model(case.tail_loss_percent, case.mach, case.altitude_m)
    settings = case.solver_settings()
    t0 = time.perf_counter()
    env = envelopes(
        model,
        case.motion,
        case.shape,
        case.horizon_s,
        case.n_outputs,
        settings,
        case.target,
        trim_refinement=case.trim_refinement,
    )
    solve_s = time.perf_counter() - t0
    solver = {k: v for k, v in asdict(settings).items() if k != "n_outputs"}
    solver.update({"n_outputs": case.n_outputs, "dt_s": env.forward.dt, "steps": env.forward.steps})
    metadata = {
        "aircraft": "citation",
        "V_mps": model.condition.V,
        "rho_kgpm3": model.condition.rho,
        "target": case.target,
        "trim_refinement": case.trim_refinement,
        "trim_box": [list(b) for b in env.target.box],
        "trim_points": env.target.trim_points,
        "alpha_trim_rad": env.target.alpha_trim,
        "theta_trim_rad": env.target.theta_trim,
        "inputs": list(env.system.inputs),
        "input_lo": env.system.u_lo.tolist(),
        "input_hi": env.system.u_hi.tolist(),
        "mass_kg": float(model.mass.mass),
        "derivatives": model.derivatives.as_dict(),
    }
    return CaseResult(
        coords=case.coords,
        grid=env.grid,
        axes=env.axes,
        units=env.units,
        horizons_s=env.forward.times,
        target=env.target.values,
        forward=env.forward.values,
        backward=env.backward.values,
        solver=solver,
        metadata=metadata,
        solve_s=solve_s,
    )
