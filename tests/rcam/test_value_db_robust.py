"""One question, two sources (issue 15): the value database's envelope for an identified estimate is
robust to the same posterior as the exact solve (core/rcam/database.py, `robust_scale_margins`), on
the product grid, solver settings and lattice spacing, with sigma from the product identifier."""
import numpy as np
import pytest
from scipy.ndimage import binary_dilation

from core.condition import AircraftCondition
from core.estimator.estimate import identified_estimate
from core.identification import OnlineIdentifier
from core.rcam.database import DEFAULT_LATTICE, ValueDatabase, robust_scale_margins
from core.rcam.envelope import maneuvering_envelope
from core.rcam.parameters import load_rcam
from core.rcam.truth.simulator import Simulator
from core.rcam.vgamma import vgamma_model
from core.scenario import load_scenario
from server.runtime import RuntimeConfig  # the server's settings (if it moves, follow it here)

CONFIG = RuntimeConfig()
SETS = ("forward", "backward", "safe")


def _estimate(scenario: str, duration_s: float, condition: AircraftCondition, step: bool):
    """The server's identified estimate after `duration_s` of a scenario: its identifier (window,
    rate) updated every identification period, so a change shortens the window as on the server.
    `step`: the scenario's events without their ramps."""
    sc = load_scenario(scenario)
    if step:
        sc = sc.model_copy(update={"events": [e.model_copy(update={"ramp_s": 0.0}) for e in sc.events]})
    rows = Simulator(sc, seed=1, rate_hz=CONFIG.sim_rate_hz).record(duration_s).sensors
    ident = OnlineIdentifier(load_rcam(), window_s=CONFIG.identification_window_s, rate_hz=CONFIG.sim_rate_hz)
    per = int(round(CONFIG.identification_period_s * CONFIG.sim_rate_hz))
    for k in range(0, rows.shape[0], per):
        ident.add_many(rows[k:k + per])
        try:
            result = ident.update()
        except ValueError:                  # the first blocks: too few samples yet
            pass
    return identified_estimate(load_rcam(), condition, result)


def _spanning(condition: AircraftCondition, phi: float, margins) -> dict:
    """The default lattice's nodes that bracket the condition and all its robust corners."""
    point = {"lift_scale": np.multiply(condition.lift_scale, (1 - margins[0], 1 + margins[0])),
             "drag_scale": np.multiply(condition.drag_scale, (1 - margins[1], 1 + margins[1])),
             "alpha_max_rad": (load_rcam().alpha_max,) * 2, "bank_rad": (phi, phi)}
    lattice = {}
    for name, nodes in DEFAULT_LATTICE.items():
        nodes = np.asarray(nodes)
        lo, hi = np.clip(point[name], nodes[0], nodes[-1])
        i = int(np.clip(np.searchsorted(nodes, lo, side="right") - 1, 0, nodes.size - 2))
        j = int(np.clip(np.searchsorted(nodes, hi, side="left"), i + 1, nodes.size - 1))
        lattice[name] = tuple(nodes[i:j + 1])
    return lattice


CASES = [  # (scenario, seconds flown, bank, the sigma-free database escapes the exact robust sets)
    ("nominal", 40.0, np.radians(15.0), False),     # settled, banks between lattice nodes
    ("icing", 60.0, np.radians(25.0), False),       # settled on the iced aircraft (ramp ends at 30 s)
    ("icing", 50.0, np.radians(35.0), True),        # 20 s after the ramp: a wider posterior
]


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES, ids=[f"{c[0]}_{c[1]:.0f}s" for c in CASES])
def test_database_envelope_is_inside_the_exact_robust_one(case):
    scenario, duration_s, phi, plain_escapes = case
    est = _estimate(scenario, duration_s, AircraftCondition(), step=False)
    margins = robust_scale_margins(vgamma_model(load_rcam(), est.condition), est.sigma)
    assert margins[0] > 0.0 and margins[1] > 0.0
    db = ValueDatabase.build(_spanning(est.condition, phi, margins), progress=False)
    robust = db.interpolate(est.condition, phi=phi, sigma=est.sigma)
    plain = db.interpolate(est.condition, phi=phi)
    exact = maneuvering_envelope(vgamma_model(load_rcam(), est.condition, c=est.c), phi=phi, sigma=est.sigma)
    one_cell = np.ones((3, 3), dtype=bool)
    beyond = {k: int((getattr(robust, k) & ~binary_dilation(getattr(exact, k), one_cell)).sum()) for k in SETS}
    beyond_plain = {k: int((getattr(plain, k) & ~binary_dilation(getattr(exact, k), one_cell)).sum())
                    for k in SETS}
    print(scenario, "margins", np.round(margins, 4), "cells beyond one cell: robust", beyond,
          "without sigma", beyond_plain, "cells: exact", {k: int(getattr(exact, k).sum()) for k in SETS},
          "database", {k: int(getattr(robust, k).sum()) for k in SETS}, "sigma", np.sqrt(np.diag(est.sigma)))
    assert beyond == {k: 0 for k in SETS}
    if plain_escapes:    # without sigma the database answers a different question
        assert sum(beyond_plain.values()) > 0, beyond_plain
    # conservative, not empty: measured 88-96 % of the exact robust sets' area, the loss growing
    # with the drag margin (the box applies the widest alpha's sigma_CD / CD at every state)
    for k in SETS:
        assert getattr(robust, k).sum() >= 0.85 * getattr(exact, k).sum(), k


@pytest.mark.slow
def test_a_posterior_wider_than_the_lattice_is_left_to_the_exact_solve():
    """2 s after an icing step the window holds little data: the drag box (eps_D ~ 1.8) leaves the
    lattice, so the database refuses (the envelope manager then waits for the exact solve)."""
    est = _estimate("icing", 22.0, AircraftCondition(), step=True)
    db = ValueDatabase.build(_spanning(est.condition, 0.0, (0.0, 0.0)), progress=False)
    db.interpolate(est.condition)                   # the estimate itself is covered...
    with pytest.raises(ValueError, match="drag_scale: the robust box of sigma"):
        db.interpolate(est.condition, sigma=est.sigma)    # ...its posterior is not
