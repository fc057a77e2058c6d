"""One question, two sources (issue 15): the value database's envelope for an identified estimate is
robust to the same posterior as the exact solve (core/rcam/database.py, `robust_scale_margins`), on
the product grid, solver settings and lattice spacing, with sigma from the product identifier."""

from dataclasses import replace

import numpy as np
import pytest
from scipy.ndimage import binary_dilation

from core.atmosphere import density
from core.condition import AircraftCondition
from core.estimator.estimate import identified_estimate
from core.identification import OnlineIdentifier
from core.rcam.database import DEFAULT_LATTICE, ValueDatabase, robust_scale_margins
from core.rcam.envelope import maneuvering_envelope
from core.rcam.parameters import load_rcam
from core.rcam.truth.simulator import Simulator
from core.rcam.vgamma import vgamma_model
from core.scenario import load_scenario
from core.sensors import SAMPLE_FIELDS
from server.runtime import RuntimeConfig  # the server's settings (if it moves, follow it here)

CONFIG = RuntimeConfig()
COL = {f: i for i, f in enumerate(SAMPLE_FIELDS)}
SETS = ("forward", "backward", "safe")


def _estimate(scenario: str, duration_s: float, condition: AircraftCondition, step: bool):
    """The server's identified estimate after `duration_s` of a scenario: its identifier (window,
    rate) updated every identification period, so a change shortens the window as on the server.
    `step`: the scenario's events without their ramps."""
    sc = load_scenario(scenario)
    if step:
        sc = sc.model_copy(update={"events": [e.model_copy(update={"ramp_s": 0.0}) for e in sc.events]})
    rec = Simulator(sc, seed=1, rate_hz=CONFIG.sim_rate_hz).record(duration_s)
    rows = rec.sensors
    ident = OnlineIdentifier(load_rcam(), window_s=CONFIG.identification_window_s, rate_hz=CONFIG.sim_rate_hz)
    per = int(round(CONFIG.identification_period_s * CONFIG.sim_rate_hz))
    for k in range(0, rows.shape[0], per):
        ident.add_many(rows[k : k + per])
        try:
            result = ident.update()
        except ValueError:  # the first blocks: too few samples yet
            pass
    return identified_estimate(load_rcam(), condition, result), float(rec.truth[-1, COL["altitude_m"]])


def _spanning(condition: AircraftCondition, phi: float, margins, rho: float) -> dict:
    """The default lattice's nodes that bracket the condition and all its robust corners at density rho."""
    r = rho / load_rcam().rho0
    point = {
        "lift_scale": np.multiply(r * condition.lift_scale, (1 - margins[0], 1 + margins[0])),
        "drag_scale": np.multiply(r * condition.drag_scale, (1 - margins[1], 1 + margins[1])),
        "alpha_max_rad": (load_rcam().alpha_max,) * 2,
        "bank_rad": (phi, phi),
    }
    lattice = {}
    for name, nodes in DEFAULT_LATTICE.items():
        nodes = np.asarray(nodes)
        lo, hi = np.clip(point[name], nodes[0], nodes[-1])
        i = int(np.clip(np.searchsorted(nodes, lo, side="right") - 1, 0, nodes.size - 2))
        j = int(np.clip(np.searchsorted(nodes, hi, side="left"), i + 1, nodes.size - 1))
        lattice[name] = tuple(nodes[i : j + 1])
    return lattice


def test_density_is_both_scales_times_the_density_ratio():
    """The database is built at rho0; the server flies at altitude (3000 ft here): k = rho S / 2m
    multiplies CL and CD alike in eq. 9, so the envelopes agree cell for cell."""
    params, rho = load_rcam(), density(914.4)
    cond, r = AircraftCondition(lift_scale=0.8, drag_scale=1.2), rho / load_rcam().rho0
    at_altitude = maneuvering_envelope(vgamma_model(params, cond, rho=rho), phi=0.3)
    scaled = maneuvering_envelope(vgamma_model(params, replace(cond, lift_scale=0.8 * r, drag_scale=1.2 * r)), phi=0.3)
    sea_level = maneuvering_envelope(vgamma_model(params, cond), phi=0.3)
    for k in ("trim", "target", *SETS):
        assert np.array_equal(getattr(at_altitude, k), getattr(scaled, k)), k
    # and the density matters: sea level differs by far more than a cell along the edges (~640 cells)
    assert (at_altitude.safe ^ sea_level.safe).sum() > 300


CASES = [  # (scenario, seconds flown, bank,
    #         envelope altitude: None = the flown 3000 ft; sea level puts the nominal lift box past 1.0)
    ("nominal", 40.0, np.radians(15.0), None),  # settled, banks between lattice nodes
    ("nominal", 40.0, np.radians(45.0), 0.0),
    ("icing", 60.0, np.radians(25.0), None),  # settled on the iced aircraft (ramp ends at 30 s)
    # 20 s after the ramp: a wider posterior, but the carried drag prior (core/identification/
    # posterior.py CarriedPrior) keeps it narrow enough that the sigma-free database stays within one
    # cell of the exact robust sets too (measured 0 cells; margins 0.014 / 0.100)
    ("icing", 50.0, np.radians(35.0), None),
]


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES, ids=[f"{c[0]}_{c[1]:.0f}s{'_sea_level' if c[3] == 0.0 else ''}" for c in CASES])
def test_database_envelope_is_inside_the_exact_robust_one(case):
    scenario, duration_s, phi, altitude_m = case
    est, flown_m = _estimate(scenario, duration_s, AircraftCondition(), step=False)
    rho = density(flown_m if altitude_m is None else altitude_m)
    margins = robust_scale_margins(vgamma_model(load_rcam(), est.condition), est.sigma)
    assert margins[0] > 0.0 and margins[1] > 0.0
    db = ValueDatabase.build(_spanning(est.condition, phi, margins, rho), progress=False)
    robust = db.interpolate(est.condition, phi=phi, sigma=est.sigma, rho=rho)
    plain = db.interpolate(est.condition, phi=phi, rho=rho)
    # what the server's exact worker solves (core.estimator.estimate.estimate_model)
    exact = maneuvering_envelope(vgamma_model(load_rcam(), est.condition, rho=rho, c=est.c), phi=phi, sigma=est.sigma)
    one_cell = np.ones((3, 3), dtype=bool)
    beyond = {k: int((getattr(robust, k) & ~binary_dilation(getattr(exact, k), one_cell)).sum()) for k in SETS}
    beyond_plain = {k: int((getattr(plain, k) & ~binary_dilation(getattr(exact, k), one_cell)).sum()) for k in SETS}
    print(
        scenario,
        "margins",
        np.round(margins, 4),
        "cells beyond one cell: robust",
        beyond,
        "without sigma",
        beyond_plain,
        "cells: exact",
        {k: int(getattr(exact, k).sum()) for k in SETS},
        "database",
        {k: int(getattr(robust, k).sum()) for k in SETS},
        "sigma",
        np.sqrt(np.diag(est.sigma)),
    )
    assert beyond == {k: 0 for k in SETS}
    for k in SETS:  # the database applies the posterior: inside its sigma-free answer, and smaller
        assert not (getattr(robust, k) & ~getattr(plain, k)).any(), k
        assert getattr(robust, k).sum() < getattr(plain, k).sum(), k
    # conservative, not empty: measured 82-96 % of the exact robust sets' area, the loss growing
    # with the drag margin (the box applies the widest alpha's sigma_CD / CD at every state)
    for k in SETS:
        assert getattr(robust, k).sum() >= 0.75 * getattr(exact, k).sum(), k


@pytest.mark.slow
def test_a_posterior_wider_than_the_lattice_is_left_to_the_exact_solve():
    """2 s into a flight the window holds 2 s of data: the robust boxes (measured margins 0.11 lift,
    0.36 drag) leave the lattice's cell, so the database refuses (the envelope manager then waits
    for the exact solve). After an icing step the carried prior (CarriedPrior) keeps them narrower
    (0.14 / 0.17 1 s after it)."""
    est, _ = _estimate("nominal", 2.0, AircraftCondition(), step=False)
    db = ValueDatabase.build(_spanning(est.condition, 0.0, (0.0, 0.0), load_rcam().rho0), progress=False)
    db.interpolate(est.condition)  # the estimate itself is covered...
    with pytest.raises(ValueError, match="(lift|drag)_scale: the robust box of sigma"):
        db.interpolate(est.condition, sigma=est.sigma)  # ...its posterior is not
