"""Maximum bank angle, seed 000 eq. 26-29 (ids L5, L6, L7)."""

import numpy as np
import pytest

from core.rcam.bank import max_bank_angle


@pytest.mark.parametrize("V, phi_deg, ours_deg", [(75.0, 60.0, 59.7), (59.0, 35.0, 35.3), (53.0, 0.0, 0.0)])
def test_L5_table2(nominal, V, phi_deg, ours_deg):
    """Paper's Table 2 within 1 deg; ours (README) 59.7 / 35.3 / 0.0 deg to 0.05 deg."""
    phi, capped = max_bank_angle(nominal, V)
    assert np.degrees(phi) == pytest.approx(phi_deg, abs=1.0)
    assert np.degrees(phi) == pytest.approx(ours_deg, abs=0.05)
    assert np.degrees(capped) == pytest.approx(min(phi_deg, 35.0), abs=1.0)


@pytest.mark.parametrize("V, with_ice, no_ice", [(84, 60, 66), (75, 50, 60), (66, 35, 49), (59, 0, 35), (53, 0, 0)])
def test_L6_L7_table3(nominal, iced, V, with_ice, no_ice):
    assert np.degrees(max_bank_angle(iced, V)[0]) == pytest.approx(with_ice, abs=1.0)
    assert np.degrees(max_bank_angle(nominal, V)[0]) == pytest.approx(no_ice, abs=1.0)


def test_bank_limit_falls_with_climb_angle_and_is_vectorised(nominal):
    V = np.array([60.0, 75.0, 90.0])
    level, _ = max_bank_angle(nominal, V, 0.0)
    climb, _ = max_bank_angle(nominal, V, np.radians(10.0))
    assert level.shape == (3,) and np.all(np.diff(level) > 0)
    assert np.all(climb < level)
