"""PFD limits for one state (seed 000 Sec. 3, id L15): band edges against the trim envelope and
against value functions with a known zero set; IAS and vertical-speed conversion; bank limits
(L6, L7); edges not quantised to the grid."""

from types import SimpleNamespace

import numpy as np
import pytest

from core.atmosphere import FPM_PER_MPS, tas_to_ias_kt
from core.condition import AircraftCondition
from core.estimator.pfd_limits import (
    TapeScales,
    equilibrium_margin,
    outside_intervals,
    pfd_bands,
    speed_tape,
    trim_exists,
    vs_tape,
)
from core.rcam.trim import trim_envelope
from core.rcam.vgamma import vgamma_model


def fine_trim_edges_V(model, gamma, lo=30.0, hi=200.0, n=170001):
    """Reference: trimmable V range at one gamma from core.rcam.trim on a 0.001 m/s grid."""
    V = np.linspace(lo, hi, n)
    ok = trim_envelope(model, V, np.array([gamma])).safe_trim[0]
    return V[ok].min(), V[ok].max()


def synthetic_envelope(V, gamma, value):
    """An envelope-like object whose safe set is {value <= 0} (forward = backward)."""
    return SimpleNamespace(V=V, gamma=gamma, forward_value=value, backward_value=value - 1.0, safe=value <= 0)


def test_outside_intervals_locates_zero_crossings_between_samples():
    x = np.linspace(0.0, 10.0, 11)  # spacing 1
    margin = 2.0 - np.abs(x - 4.37)  # inside on [2.37, 6.37]
    assert outside_intervals(x, margin) == [pytest.approx((0.0, 2.37)), pytest.approx((6.37, 10.0))]
    assert outside_intervals(x, np.ones(11)) == []
    assert outside_intervals(x, -np.ones(11)) == [(0.0, 10.0)]
    nan = margin.copy()
    nan[9] = np.nan  # unknown counts as outside
    assert outside_intervals(x, nan)[-1][0] == pytest.approx(6.37)


def test_equilibrium_margin_sign_is_the_trim_envelope_along_both_tapes(nominal, iced_stall):
    V = np.linspace(40, 160, 121)
    gamma = np.radians(np.linspace(-15, 15, 61))
    for model in (nominal, iced_stall):
        env = trim_envelope(model, V, gamma)
        assert np.array_equal(equilibrium_margin(model, V, gamma[30]) >= 0, env.safe_trim[30])
        assert np.array_equal(equilibrium_margin(model, V[35], gamma) >= 0, env.safe_trim[:, 35])


@pytest.mark.parametrize("model_name, V_edge", [("nominal", 53.3), ("iced_stall", 69.5)])
def test_L8_low_speed_amber_edge_is_the_trim_edge_in_IAS(request, model_name, V_edge):
    """Amber low-speed edge at gamma = 0 is the trim envelope's edge (53 -> 69.5 m/s with ice and
    alpha_max 8 deg, L8), converted to IAS at the current altitude; not quantised to 0.25 m/s."""
    model = request.getfixturevalue(model_name)
    for altitude in (0.0, 3000.0):
        amber, _ = speed_tape(model, None, 75.0, 0.0, 0.0, 0.0, altitude)
        v_lo, v_hi = fine_trim_edges_V(model, 0.0)
        assert v_lo == pytest.approx(V_edge, abs=0.1)
        assert amber[0][0] == 0.0
        assert amber[0][1] == pytest.approx(float(tas_to_ias_kt(v_lo, altitude)), abs=0.01)
        assert amber[-1][0] == pytest.approx(float(tas_to_ias_kt(v_hi, altitude)), abs=0.01)
        assert amber[-1][1] == TapeScales().speed_kt[1]


def test_icing_moves_amber_edge_by_the_trim_envelope_shift(nominal, iced_stall):
    a0, _ = speed_tape(nominal, None, 75.0, 0.0, 0.0, 0.0, 0.0)
    a1, _ = speed_tape(iced_stall, None, 75.0, 0.0, 0.0, 0.0, 0.0)
    shift_kt = a1[0][1] - a0[0][1]
    expected = tas_to_ias_kt(fine_trim_edges_V(iced_stall, 0.0)[0], 0.0) - tas_to_ias_kt(53.3, 0.0)
    assert shift_kt == pytest.approx(expected, abs=0.3)
    assert shift_kt > 30.0  # about 16 m/s


def test_vs_tape_amber_is_the_trim_gamma_range_as_vertical_speed(nominal):
    V = 75.0
    gamma = np.radians(np.linspace(-20, 20, 400001))
    ok = trim_envelope(nominal, np.array([V]), gamma).safe_trim[:, 0]
    lo, hi = gamma[ok].min(), gamma[ok].max()
    amber, red = vs_tape(nominal, None, V, 0.0, 0.0, 0.0)
    assert red == []
    assert amber[0] == [TapeScales().vs_fpm[0], pytest.approx(V * np.sin(lo) * FPM_PER_MPS, abs=0.5)]
    assert amber[1] == [pytest.approx(V * np.sin(hi) * FPM_PER_MPS, abs=0.5), TapeScales().vs_fpm[1]]


def test_red_edges_interpolate_the_value_function_between_rows_and_columns(nominal):
    """Safe set 60 + 100 gamma <= V <= 100 (linear in gamma, so bilinear interpolation is exact):
    at gamma = 0.0123 rad (between rows) the speed-tape edges are at 61.23 and 100 m/s TAS."""
    V = np.linspace(40, 160, 61)  # 2 m/s cells
    gamma = np.linspace(-0.2, 0.2, 21)  # 0.02 rad cells
    VV, GG = np.meshgrid(V, gamma)
    value = np.maximum(60.0 + 100.0 * GG - VV, VV - 100.0)
    env = synthetic_envelope(V, gamma, value)
    _, red = speed_tape(nominal, env, 75.0, 0.0123, 0.0, 0.0, 0.0)
    assert red == [
        [0.0, pytest.approx(float(tas_to_ias_kt(61.23, 0.0)), abs=1e-3)],
        [pytest.approx(float(tas_to_ias_kt(100.0, 0.0)), abs=1e-3), 400.0],
    ]
    # VS tape at V = 75.3 m/s (between columns): safe for gamma <= (75.3 - 60) / 100 = 0.153 rad;
    # below the grid's -0.2 rad nothing is known, so red from the scale's bottom to -0.2 rad.
    _, red_vs = vs_tape(nominal, env, 75.3, 0.0, 0.0, 0.0)
    assert red_vs[0] == [-8000.0, pytest.approx(75.3 * np.sin(-0.2) * FPM_PER_MPS, abs=0.01)]
    assert red_vs[1] == [pytest.approx(75.3 * np.sin(0.153) * FPM_PER_MPS, abs=0.01), 8000.0]


def test_an_airspeed_bias_moves_every_speed_band_to_the_reading_its_edge_shows(nominal):
    """With the airspeed reading 5 m/s high (core.estimator.air_data's sized bias), a limit goes where
    the reading will be when the aircraft reaches it: the red edges of the envelope above at the IAS
    of 61.23 + 5 and 100 + 5 m/s TAS, the amber (trim) edges at those of the true trim edges + 5."""
    V = np.linspace(40, 160, 61)
    gamma = np.linspace(-0.2, 0.2, 21)
    VV, GG = np.meshgrid(V, gamma)
    env = synthetic_envelope(V, gamma, np.maximum(60.0 + 100.0 * GG - VV, VV - 100.0))
    amber, red = speed_tape(nominal, env, 75.0, 0.0123, 0.0, 0.0, 0.0, reading_offset_mps=5.0)
    assert red == [
        [0.0, pytest.approx(float(tas_to_ias_kt(66.23, 0.0)), abs=1e-3)],
        [pytest.approx(float(tas_to_ias_kt(105.0, 0.0)), abs=1e-3), 400.0],
    ]
    lo, hi = fine_trim_edges_V(nominal, 0.0123)
    assert amber[0][1] == pytest.approx(float(tas_to_ias_kt(lo + 5.0, 0.0)), abs=0.01)
    assert amber[-1][0] == pytest.approx(float(tas_to_ias_kt(hi + 5.0, 0.0)), abs=0.01)


def test_state_outside_the_grid_is_all_red(nominal):
    V = np.linspace(40, 160, 61)
    gamma = np.linspace(-0.2, 0.2, 21)
    env = synthetic_envelope(V, gamma, -np.ones((21, 61)))
    _, red = speed_tape(nominal, env, 75.0, 0.3, 0.0, 0.0, 0.0)  # gamma above the grid
    assert red == [[0.0, 400.0]]
    _, red = speed_tape(nominal, env, 75.0, 0.1, 0.0, 0.0, 0.0)  # inside: only beyond the grid
    assert red == [
        [0.0, pytest.approx(float(tas_to_ias_kt(40.0, 0.0)), abs=1e-3)],
        [pytest.approx(float(tas_to_ias_kt(160.0, 0.0)), abs=1e-3), 400.0],
    ]


def test_L6_L7_bank_limit_at_75_mps_falls_with_ice(nominal, iced):
    """Table 3 at 75 m/s: phi_max 60 deg without ice, 50 deg with ice (eq. 28, uncapped)."""
    b0 = pfd_bands(nominal, None, 75.0, 0.0, 0.0, 0.0, 0.0)
    b1 = pfd_bands(iced, None, 75.0, 0.0, 0.0, 0.0, 0.0)
    assert np.degrees(b0.phi_max_rad) == pytest.approx(60.0, abs=1.0)
    assert np.degrees(b1.phi_max_rad) == pytest.approx(50.0, abs=1.0)
    assert np.degrees(b0.bank_amber_rad) == pytest.approx(35.0)


def test_bank_angle_raises_the_low_speed_amber_edge(nominal):
    """Banked, more lift is needed: the trim edge at phi = 30 deg is the level edge times
    1/sqrt(cos 30 deg) (alpha_max-limited edge, V^2 cos(phi) = const)."""
    level, _ = speed_tape(nominal, None, 75.0, 0.0, 0.0, 0.0, 0.0)
    banked, _ = speed_tape(nominal, None, 75.0, 0.0, np.radians(30.0), 0.0, 0.0)
    v0 = fine_trim_edges_V(nominal, 0.0)[0]
    assert banked[0][1] == pytest.approx(float(tas_to_ias_kt(v0 / np.sqrt(np.cos(np.radians(30))), 0.0)), abs=0.1)
    assert banked[0][1] > level[0][1]


def test_thrust_limit_empties_the_trim_envelope(rcam):
    """thrust_limit max_fraction 0.05: T_max falls to T_min, no equilibrium anywhere (status failed)."""
    model = vgamma_model(rcam, AircraftCondition(thrust_max_fraction=0.05))
    V, gamma = np.linspace(40, 160, 121), np.radians(np.linspace(-15, 15, 61))
    assert not trim_exists(model, V, gamma)
    assert trim_exists(vgamma_model(rcam), V, gamma)
    amber, _ = speed_tape(model, None, 75.0, 0.0, 0.0, 0.0, 0.0)
    assert amber == [[0.0, 400.0]]
