"""Stabilizer misalignment, seed 000 Sec. 4.2, eq. 32 (ids L12, L13, L14)."""

from dataclasses import replace

import numpy as np
import pytest

from core.condition import AircraftCondition
from core.rcam.trim import elevator_trim, level_flight_speed_range, trim_envelope, trim_inputs
from core.rcam.vgamma import vgamma_model

V_FINE = np.linspace(40.0, 160.0, 12001)
V_GRID = np.linspace(40.0, 160.0, 121)
G_GRID = np.radians(np.linspace(-15.0, 15.0, 61))


def stab_model(rcam, i_h_deg, extended_alpha=False):
    m = vgamma_model(rcam, AircraftCondition(i_h_rad=np.radians(i_h_deg)))
    if extended_alpha:
        # The paper's 135 m/s level-flight maximum needs alpha down to the level trim alpha at
        # 135 m/s (-6.2 deg); Table 1's alpha_min = 0 stops level flight at 83 m/s (literature 3.6).
        alpha_135, _ = trim_inputs(m, 135.0, 0.0)
        m = replace(m, alpha_min=float(alpha_135))
    return m


def test_L12_elevator_inside_limits_and_envelope_unchanged_at_zero_incidence(rcam):
    """L12: i_h = 0 keeps the elevator well inside [-30, +20] deg; eq. 32 does not cut the envelope.

    The paper quotes about -8 to +15 deg; Table 1's Cm values give -10.8 to +2.6 deg over the
    alpha >= 0 envelope (no sign convention reconciles the two, literature 3.7)."""
    for extended in (False, True):
        env = trim_envelope(stab_model(rcam, 0.0, extended), V_GRID, G_GRID)
        np.testing.assert_array_equal(env.trimmable, env.lift_drag_trimmable)
        de = np.degrees(env.elevator[env.trimmable])
        assert de.min() > -30.0 + 15.0 and de.max() < 20.0 - 10.0
    env = trim_envelope(stab_model(rcam, 0.0), np.linspace(40.0, 160.0, 1201), np.radians(np.linspace(-15, 15, 601)))
    de = np.degrees(env.elevator[env.trimmable])
    assert de.min() == pytest.approx(-10.8, abs=0.3) and de.max() == pytest.approx(2.6, abs=0.3)


def test_calibrated_cm_ih_cuts_level_flight_at_the_elevator_stop(rcam):
    """L14 is calibrated, not reproduced (README, Calibrated numbers): Cm_ih = -6.07 was fitted so
    that V_max drops by 100/135 at i_h = -8 deg, and alpha_min was set to the trim alpha at 135 m/s,
    so neither 135 nor the ratio is asserted here. What the fit does not fix, checked instead: the
    fast level-flight limit at -8 deg is the elevator's +20 deg stop (eq. 32), not a lift or thrust
    edge; the slow limit (alpha_max, 53.3 m/s) is untouched by the incidence; and -6 deg, on the
    same calibration, keeps the elevator off its stop over the whole level-flight range."""
    ranges = {ih: level_flight_speed_range(stab_model(rcam, ih, True), V_FINE) for ih in (0.0, -6.0, -8.0)}
    assert {ih: r[0] for ih, r in ranges.items()} == pytest.approx({0.0: 53.3, -6.0: 53.3, -8.0: 53.3}, abs=0.005)
    assert ranges[-6.0][1] == ranges[0.0][1]
    m8 = stab_model(rcam, -8.0, True)
    step = V_FINE[1] - V_FINE[0]
    V = np.array([ranges[-8.0][1], ranges[-8.0][1] + step])  # last trimmable speed and the next
    alpha, thrust = trim_inputs(m8, V, 0.0)
    de = np.degrees(elevator_trim(m8, V, alpha, thrust))
    assert de[0] <= 20.0 < de[1] and de[0] == pytest.approx(20.0, abs=0.01)
    assert np.degrees(alpha[1]) > np.degrees(m8.alpha_min) and thrust[1] < m8.T_max  # only the elevator binds


def test_L13_misalignment_saturates_elevator_inside_lift_drag_envelope(rcam):
    """L13: at i_h = -8 deg the elevator reaches +20 deg inside the lift/drag envelope and cuts it.

    Deviation: at i_h = -6 deg the paper's Fig. 10b also shows a cut; with Cm_ih calibrated to L14
    the elevator reaches 18.1 deg there (of 20): the -6 deg case moves the elevator most of the way
    to its stop but does not cut. A cut at -6 would need Cm_ih ~ -7.0, which breaks L14."""
    env0 = trim_envelope(stab_model(rcam, 0.0, True), V_GRID, G_GRID)
    env6 = trim_envelope(stab_model(rcam, -6.0, True), V_GRID, G_GRID)
    env8 = trim_envelope(stab_model(rcam, -8.0, True), V_GRID, G_GRID)
    cut = env8.lift_drag_trimmable & ~env8.trimmable
    assert cut.sum() > 0.3 * env8.lift_drag_trimmable.sum()
    for i in np.flatnonzero(cut.any(axis=1)):  # in every gamma row the cut removes the fast side
        kept = env8.trimmable[i]
        assert not kept.any() or V_GRID[cut[i]].min() > V_GRID[kept].max()
    assert np.nanmax(np.degrees(env8.elevator)) == pytest.approx(20.0, abs=0.5)
    de6 = np.degrees(env6.elevator[env6.trimmable])
    de0 = np.degrees(env0.elevator[env0.trimmable])
    assert de6.max() - de0.max() > 12.0 and de6.max() == pytest.approx(18.1, abs=0.5)


def test_L14_through_the_shipped_scenario(rcam):
    """The stab_misalignment_8 scenario flies the paper's Sec. 4.2 envelope (alpha_min -6.2 deg):
    level-flight V_max 135 m/s before the misalignment, 100 m/s after it. Both figures are the
    calibration's (above); what this checks is that the shipped scenario carries its settings."""
    from core.scenario import condition_at, load_scenario

    sc = load_scenario("stab_misalignment_8")
    before, after = (vgamma_model(rcam, condition_at(sc, t)) for t in (10.0, None))
    assert np.degrees(before.alpha_min) == pytest.approx(-6.2)
    assert level_flight_speed_range(before, V_FINE)[1] == pytest.approx(135.0, abs=0.5)
    assert level_flight_speed_range(after, V_FINE)[1] == pytest.approx(100.0, abs=0.5)
