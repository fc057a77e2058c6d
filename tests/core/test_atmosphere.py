"""core/atmosphere.py: the cached single-altitude look-up gives what the uncached array path gives."""

import math

import numpy as np

from core import atmosphere

# Inside the ISA's layers, on a layer edge (11 km), and clipped at both ends (-5 km, 80 km).
ALTITUDES_M = [-6000.0, -5000.0, 0.0, 914.4, 1234.5678, 3000.1, 11000.0, 25000.0, 90000.0]


def test_a_scalar_altitude_gives_the_array_paths_values_exactly():
    h = np.array(ALTITUDES_M)
    for name in ("density", "pressure", "speed_of_sound"):
        f = getattr(atmosphere, name)
        column = f(h)
        assert column.shape == h.shape
        for k, altitude in enumerate(ALTITUDES_M):
            value = f(altitude)
            assert type(value) is float
            assert value == column[k], (name, altitude)  # bit-identical, not close
            assert f(np.float64(altitude)) == value and f(np.array(altitude)) == value


def test_one_altitude_after_another_never_answers_for_the_previous_one():
    """The look-ups a frame makes at its altitude, alternating between two altitudes as frames at
    slightly different altitudes would (a cache keyed on the wrong value would repeat one)."""
    for _ in range(3):
        for altitude in (914.4, 914.4000001):
            tas = np.linspace(50.0, 120.0, 7)
            expected = atmosphere.tas_to_ias_kt(tas, np.full(7, altitude))
            assert np.array_equal(atmosphere.tas_to_ias_kt(tas, altitude), expected)
    assert atmosphere.pressure(914.4) != atmosphere.pressure(914.4000001)


def test_nan_altitude_gives_nan():
    assert math.isnan(atmosphere.density(float("nan")))
