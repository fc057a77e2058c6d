"""Seed 001 eq. 10-14: damaged mass properties against Table 1 (paper_numbers N1)."""

import pytest

from core.citation.damage import fit_lost_part_geometry, fit_lost_tail_centroid, mass_properties
from core.citation.params import load_citation

# Table 1: loss -> (mass, tip chord, J_xx, J_yy, J_zz, J_zx, x_cg, z_cg, thrust arm)
TABLE1 = {
    0.00: (5500, 1.110, 26032, 36388, 59818, 2718, 6.7800, -0.0500, 0.6784),
    0.25: (5477, 1.465, 25779, 36131, 59131, 2301, 6.7518, -0.0502, 0.6786),
    0.50: (5454, 1.820, 25622, 35966, 58435, 1971, 6.7237, -0.0504, 0.6788),
    0.75: (5431, 2.175, 25540, 35869, 57726, 1729, 6.6955, -0.0506, 0.6790),
    1.00: (5299, None, 25280, 35632, 53556, 791, 6.5322, -0.0519, 0.6803),
}


def _ours(mp):
    return (mp.mass, mp.vt_tip_chord, mp.J_xx, mp.J_yy, mp.J_zz, mp.J_zx, mp.x_cg, mp.z_cg, mp.thrust_arm)


@pytest.mark.parametrize("loss", sorted(TABLE1))
def test_N1_table1_within_one_percent(loss):
    """N1: every Table 1 entry from eq. 10-14 within 1 %. Entries the equations cannot give by
    themselves: the fin span / height / thickness / centroid (not in the paper) are fitted to
    J_xx, J_yy, J_zz of the 25-75 % rows, the empty mass to the 100 % mass, the tailplane + dorsal
    fin centroid to the 100 % inertias (see citation.toml [FIT]); J_zx, x_cg, z_cg, thrust arm,
    tip chord and the 25-75 % masses are predictions. No tip chord exists at 100 % (Table 1: '-')."""
    mp = mass_properties(load_citation(), loss)
    for ours, ref in zip(_ours(mp), TABLE1[loss]):
        if ref is None:
            assert ours is None
        else:
            assert ours == pytest.approx(ref, rel=0.01)


@pytest.mark.parametrize("loss", [0.25, 0.50, 0.75])
def test_N1_predicted_entries_are_much_closer_than_one_percent(loss):
    """The unfitted entries of the partial-loss rows: J_zx within 0.2 %, masses, CG, arm, chord within 0.1 %."""
    mp = mass_properties(load_citation(), loss)
    ref = TABLE1[loss]
    assert mp.J_zx == pytest.approx(ref[5], rel=2e-3)
    for i in (0, 1, 6, 7, 8):
        assert _ours(mp)[i] == pytest.approx(ref[i], rel=1e-3)


def test_fitted_fin_geometry_is_the_optimum_of_eq14():
    """The [FIT] fin values stored in citation.toml are what the least-squares fit returns."""
    p = load_citation()
    rows = {x: TABLE1[x][2:5] for x in (0.25, 0.5, 0.75)}
    fit = fit_lost_part_geometry(p, rows)
    vt = p.vertical_tail
    assert fit["span"] == pytest.approx(vt.span, rel=1e-4)
    assert fit["tip_height"] == pytest.approx(vt.tip_height, rel=1e-4)
    assert fit["thickness"] == pytest.approx(vt.thickness, rel=1e-3)
    assert fit["centroid_x"] == pytest.approx(vt.centroid_x, rel=1e-4)
    tail = fit_lost_tail_centroid(p, TABLE1[1.0][2:6])
    assert tail["lost_centroid_x"] == pytest.approx(p.horizontal_tail.lost_centroid_x, abs=1e-3)
    assert tail["lost_centroid_z"] == pytest.approx(p.horizontal_tail.lost_centroid_z, abs=1e-3)


def test_eq10_to_13_closed_forms():
    p = load_citation()
    mp = mass_properties(p, 0.4)
    vt = p.vertical_tail
    assert mp.vt_tip_chord == pytest.approx(vt.root_chord + (vt.tip_chord - vt.root_chord) * 0.6)
    assert mp.mass == pytest.approx(5500 - 0.4 * p.mass.vertical_tail_mass)
    assert mp.x_cg == pytest.approx(mp.mass / 5500 * 6.78)
    assert mp.z_cg == pytest.approx(5500 / mp.mass * -0.05)
    assert mp.vt_span == pytest.approx(0.6 * vt.span)


def test_bad_loss_fraction_is_rejected():
    with pytest.raises(ValueError, match="tail_loss"):
        mass_properties(load_citation(), 1.2)
