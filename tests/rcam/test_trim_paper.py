"""Trim envelope (seed 000 Sec. 2.2, eq. 19) against the numbers the paper states.

Ids refer to shared/research/paper_numbers.md.
"""

import numpy as np
import pytest

from core.rcam.polar import minimum_drag_point, power_required
from core.rcam.trim import level_flight_speed_range, trim_envelope, trim_inputs
from core.rcam.vgamma import dynamics

V_FINE = np.linspace(40.0, 160.0, 12001)  # 0.01 m/s
V_GRID = np.linspace(40.0, 160.0, 121)
G_GRID = np.radians(np.linspace(-15.0, 15.0, 121))


def test_trim_points_are_equilibria(nominal):
    env = trim_envelope(nominal, V_GRID, G_GRID, phi=0.3, beta=0.02)
    VV, GG = np.meshgrid(env.V, env.gamma)
    ok = env.trimmable
    f = dynamics(nominal, VV[ok], GG[ok], env.thrust[ok], env.alpha[ok], 0.3, 0.02)
    assert ok.sum() > 500
    assert np.abs(f).max() < 1e-9


def test_L2_boundaries_are_input_saturations(nominal):
    """L2 (Fig. 3): top edge T_max, bottom T_min, left alpha_max, right alpha_min.

    Just outside every edge cell some input bound is violated; on the straight parts of the edges
    (speeds 56-80 m/s for top/bottom, level flight for left/right) it is the bound the paper names."""
    env = trim_envelope(nominal, V_GRID, G_GRID)
    alpha, thrust = trim_inputs(nominal, *np.meshgrid(env.V, env.gamma))
    ok = env.trimmable
    thrust_ok = (thrust >= nominal.T_min) & (thrust <= nominal.T_max)
    alpha_ok = (alpha >= nominal.alpha_min) & (alpha <= nominal.alpha_max)
    assert not (thrust_ok & alpha_ok & ~ok).any()
    assert not ok[0].any() and not ok[-1].any() and not ok[:, 0].any() and not ok[:, -1].any()
    for j in np.flatnonzero(ok.any(axis=0)):  # each speed column
        rows = np.flatnonzero(ok[:, j])
        top, bottom = rows.max(), rows.min()
        assert rows.size == top - bottom + 1, "each column is one interval"
        if 56.0 <= env.V[j] <= 80.0:
            assert thrust[top + 1, j] > nominal.T_max and alpha_ok[top + 1, j]
            assert thrust[bottom - 1, j] < nominal.T_min and alpha_ok[bottom - 1, j]
    level = np.argmin(np.abs(env.gamma))
    cols = np.flatnonzero(ok[level])
    assert alpha[level, cols.min() - 1] > nominal.alpha_max and thrust_ok[level, cols.min() - 1]
    assert alpha[level, cols.max() + 1] < nominal.alpha_min and thrust_ok[level, cols.max() + 1]


def test_L2_level_flight_speed_range_53_to_83(nominal):
    """L2 / literature 3.6: level trim from 53.3 to 83.3 m/s with alpha in [0, 14.5] deg."""
    lo, hi = level_flight_speed_range(nominal, V_FINE)
    assert lo == pytest.approx(53.3, abs=0.05)
    assert hi == pytest.approx(83.3, abs=0.05)


def test_L3_L4_minimum_drag_speed(nominal):
    """L4: minimum-drag airspeed 69 m/s at alpha 4.5 deg (README: ours 69.21 m/s at 4.51 deg);
    L3: more thrust needed below it."""
    V_md, alpha_md = minimum_drag_point(nominal)
    assert V_md == pytest.approx(69.21, abs=0.005)
    assert np.degrees(alpha_md) == pytest.approx(4.51, abs=0.005)
    V = np.linspace(54.0, 83.0, 300)
    drag, _ = power_required(nominal, V)
    assert abs(V[np.argmin(drag)] - V_md) < 0.2
    back_side = V < V_md
    assert np.all(np.diff(drag[back_side]) < 0), "thrust required rises as speed falls below V_md"
    alpha, _ = trim_inputs(nominal, V, 0.0)
    assert np.all(np.degrees(alpha[back_side]) > 4.5)


def test_L8_icing_stall_no_trim_below_70(iced_stall):
    """L8: icing with alpha_max 8 deg: no trim below about 70 m/s (69.5 m/s in level flight).

    Off level flight cos(gamma) < 1 lowers the lift needed, so the corner of the envelope at the
    steepest trimmable climb/descent sits slightly lower (68.9 m/s at gamma = -11 deg)."""
    lo, _ = level_flight_speed_range(iced_stall, V_FINE)
    assert lo == pytest.approx(69.5, abs=0.05)
    env = trim_envelope(iced_stall, V_FINE, G_GRID)
    v_min = env.V[env.trimmable.any(axis=0)].min()
    assert 68.5 < v_min <= lo


def test_L9_icing_shifts_envelope_to_higher_speed_lower_gamma(nominal, iced):
    """L9 (Fig. 8a): icing moves the envelope to higher V and lower gamma."""
    a, b = trim_envelope(nominal, V_GRID, G_GRID), trim_envelope(iced, V_GRID, G_GRID)
    VV, GG = np.meshgrid(V_GRID, G_GRID)
    assert VV[b.trimmable].mean() > VV[a.trimmable].mean() + 5.0
    assert GG[b.trimmable].mean() < GG[a.trimmable].mean() - np.radians(1.0)
    assert GG[b.trimmable].max() < GG[a.trimmable].max()  # less excess thrust for climb (eq. 31)
    assert VV[b.trimmable].min() > VV[a.trimmable].min()  # more speed to carry the weight (eq. 30)


def test_stability_check_is_closed_form_eigenvalues(nominal):
    """The closed-form trace/determinant test agrees with numpy eigenvalues."""
    from core.rcam.vgamma import state_jacobian

    env = trim_envelope(nominal, V_GRID[::4], G_GRID[::4], phi=0.5)
    VV, GG = np.meshgrid(env.V, env.gamma)
    ok = env.trimmable
    J = np.array(state_jacobian(nominal, VV[ok], GG[ok], env.alpha[ok], 0.5)).T.reshape(-1, 2, 2)
    eig_stable = np.all(np.linalg.eigvals(J).real < 0, axis=1)
    np.testing.assert_array_equal(eig_stable, env.stable[ok])
