"""Damaged coefficient set: data-set nominal values, derivations, and the Fig. 11 trends (N2)."""

import numpy as np
import pytest

from core.citation.model import citation_model
from core.citation.params import load_citation
from core.citation.tailplane import normal_force_slope, tailplane_terms
from core.citation.vertical_tail import lift_curve_slope, remaining_fin

LOSSES = [0, 25, 50, 75, 100]


@pytest.fixture(scope="module")
def series():
    return {x: citation_model(x, 0.4, 0.0).derivatives for x in LOSSES}


def test_nominal_is_the_data_set(series):
    p = load_citation()
    d = series[0]
    for name in ("CYb", "Clb", "Clp", "Clr", "Clda", "Cldr", "Cnb", "Cnp", "Cnr", "Cnda", "Cndr", "CYdr", "CYp", "CYr"):
        assert getattr(d, name) == pytest.approx(getattr(p.lateral, name), abs=1e-12), name
    assert d.Cmq == pytest.approx(2 * -8.79415) and d.CLq == pytest.approx(2 * 5.6629)  # q c/V -> q c/2V
    assert d.Cma == pytest.approx(-0.5626)


def test_derived_data_values():
    """[DER] entries of citation.toml recomputed from their formulas."""
    p = load_citation()
    geo, lon = p.geometry, p.longitudinal
    assert lon.CDa2 == pytest.approx(lon.CLa**2 / (np.pi * geo.aspect_ratio * geo.oswald), rel=1e-5)
    assert lon.Cm0 == pytest.approx(tailplane_terms(p).Cm0, rel=1e-4)
    assert normal_force_slope(p) == pytest.approx(2 * np.pi * 5.5894 / 7.5894, rel=1e-4)


def test_lift_curve_slope_limits():
    """DATCOM formula: Helmbold's unswept incompressible value, and 2 pi A / 2 -> pi A/2 for A -> 0."""
    A = 1.5
    assert lift_curve_slope(A, 0.0, 0.0) == pytest.approx(2 * np.pi * A / (2 + np.sqrt(A**2 + 4)))
    assert lift_curve_slope(1e-4, 0.0, 0.0) == pytest.approx(np.pi * 1e-4 / 2, rel=1e-3)
    assert lift_curve_slope(A, 0.4, 0.3) > lift_curve_slope(A, 0.0, 0.3)  # Prandtl-Glauert rise


def test_N2_cnbeta_changes_sign_near_50_percent(series):
    """N2 / Fig. 11: directionally stable up to about 50 % loss, unstable beyond. README: Cnbeta
    +0.135 -> +0.0002 at 50 % -> -0.038 at 100 %; ours crosses zero between 50 and 51 %."""
    cnb = {x: citation_model(x, 0.4, 0.0).derivatives.Cnb for x in range(0, 101)}
    assert cnb[0] == pytest.approx(0.135, abs=5e-4) and cnb[100] == pytest.approx(-0.038, abs=5e-4)
    assert cnb[50] == pytest.approx(0.0002, abs=5e-5)
    assert min(x for x, v in cnb.items() if v <= 0.0) == 51


def test_N2_yaw_damping_and_side_force_degrade(series):
    """N2: Cnr and CYbeta lose magnitude monotonically with the loss; Clbeta degrades too."""
    for name in ("Cnr", "CYb", "Clb"):
        values = [getattr(series[x], name) for x in LOSSES]
        assert all(v < 0 for v in values), name
        assert np.all(np.diff(values) > 0), name  # less negative each step
    # README: Cnr -0.206 -> -0.097, CYbeta -0.75 -> -0.21 at 100 % loss
    assert series[0].Cnr == pytest.approx(-0.206, abs=5e-4) and series[100].Cnr == pytest.approx(-0.097, abs=5e-4)
    assert series[0].CYb == pytest.approx(-0.75, abs=5e-3) and series[100].CYb == pytest.approx(-0.21, abs=5e-3)


def test_N2_roll_due_to_yaw_rate_nearly_unchanged(series):
    """N2: Clr is almost unaffected: it is wing-dominated. Ours changes by 18 % at 75 % loss (the fin's
    l_v z_v term), much less than the yaw damping (51 %)."""

    def rel(n, x):
        return abs(getattr(series[x], n) / getattr(series[0], n) - 1.0)

    # README: Clr 0.238 -> 0.193 at 100 % loss
    assert series[0].Clr == pytest.approx(0.238, abs=5e-4) and series[100].Clr == pytest.approx(0.193, abs=5e-4)
    assert rel("Clr", 75) < 0.2
    assert rel("Clr", 75) < 0.4 * rel("Cnr", 75)


def test_N2_pitch_stiffness(series):
    """N2: Cmalpha more negative with partial loss (CG forward, tailplane kept), positive at 100 %.
    README: -0.56 -> -0.77 (75 %) -> +0.07."""
    cma = [series[x].Cma for x in LOSSES]
    assert cma[0] > cma[1] > cma[2] > cma[3]
    assert cma[0] == pytest.approx(-0.56, abs=5e-3) and cma[3] == pytest.approx(-0.77, abs=5e-3)
    assert cma[4] == pytest.approx(0.07, abs=5e-3)


def test_rudder_scales_linearly_and_total_loss_removes_tail_terms(series):
    for x in LOSSES:
        assert series[x].Cndr == pytest.approx(-0.0939 * (1 - x / 100))
        assert series[x].CYdr == pytest.approx(0.23 * (1 - x / 100))
    assert series[100].Cmde == 0 and series[100].CLde == 0
    assert series[100].CLa < series[0].CLa and series[100].Cmq > series[0].Cmq
    assert remaining_fin(load_citation().vertical_tail, 1.0) is None


def test_flight_condition_validation():
    with pytest.raises(ValueError, match="mach"):
        citation_model(0, 0.95, 0)
    with pytest.raises(ValueError, match="altitude_m"):
        citation_model(0, 0.4, -100)
    with pytest.raises(ValueError, match="tail_loss_percent"):
        citation_model(-1, 0.4, 0)
