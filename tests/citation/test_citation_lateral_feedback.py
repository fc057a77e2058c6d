"""Monte Carlo of the displayed beta-r set with the damaged 6-DOF truth (issue 20, as seed 001
Fig. 20, N12, validates its sets by simulation): from 200 states inside the set the PFD's sideslip and
yaw-rate limits come from, at the shipped scenarios' flight condition, the truth under the
backward tube's feedback law (core/citation/lateral_feedback.py) reaches the target within the
horizon in >= 95 % of the runs. Measured: 100 % undamaged, 99.5 % at 50 %, 96.5 % at 75 % loss."""

from __future__ import annotations

import pytest

from core.atmosphere import speed_of_sound
from core.citation.cases import CitationCase, solve_citation_case
from core.citation.lateral_feedback import lateral_feedback_runs
from core.citation.model import citation_model
from core.citation.online import PRODUCT_TRIM_REFINEMENT, SAFE_HORIZON_S, solve_sets
from core.citation.simulator import trim
from core.scenario import load_scenario

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("loss", [50.0, 75.0])
def test_states_inside_the_displayed_beta_r_set_reach_the_target_in_95_percent(loss):
    start = load_scenario(f"citation_tail_loss_{loss:.0f}").initial
    mach, altitude = start.tas_mps / float(speed_of_sound(start.altitude_m)), start.altitude_m
    model = citation_model(loss, mach, altitude)
    displayed = solve_sets("lateral", mach, altitude, loss)  # what the server shows (exact, product grid)
    tube = solve_citation_case(
        CitationCase(
            "lateral",
            mach,
            altitude,
            loss,
            horizon_s=SAFE_HORIZON_S,
            horizon_step_s=0.05,
            trim_refinement=PRODUCT_TRIM_REFINEMENT,
        )
    )
    level = trim(model, model.condition.V, 0.0, model.condition.rho)
    runs = lateral_feedback_runs(model, displayed, tube, level, model.condition.rho, n=200)
    assert len(runs.starts) == 200
    assert runs.fraction_reached >= 0.95, runs.starts[~runs.reached]
