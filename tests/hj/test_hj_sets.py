"""Implicit target functions and the largest inscribed rectangle (core/hj/sets.py)."""

import numpy as np
import pytest

from core.hj import Grid, sets


def test_rectangle_is_an_exact_signed_distance_in_normalised_units():
    g = Grid((0.0, 0.0), (2.0, 4.0), (21, 41))
    l = sets.rectangle(g, (0.5, 1.0), (1.5, 3.0))
    X, Y = g.states()
    inside = (X >= 0.5) & (X <= 1.5) & (Y >= 1.0) & (Y <= 3.0)
    assert np.array_equal(l <= 1e-12, inside)
    # a point straight above the top edge: distance along axis 1, divided by its span (4)
    assert l[10, 36] == pytest.approx((3.6 - 3.0) / 4.0)
    # centre: distance to the nearest edge in normalised units, negative
    assert l[10, 20] == pytest.approx(-min(0.5 / 2.0, 1.0 / 4.0))


def test_from_mask_changes_sign_halfway_between_nodes():
    g = Grid((0.0, 0.0), (1.0, 1.0), (11, 11))
    mask = np.zeros(g.shape, bool)
    mask[3:7, 2:9] = True
    l = sets.from_mask(g, mask)
    assert np.array_equal(l <= 0, mask)
    assert l[2, 5] == pytest.approx(0.05) and l[3, 5] == pytest.approx(-0.05)


def test_largest_rectangle_finds_the_largest_area():
    mask = np.zeros((8, 10), bool)
    mask[1:3, 0:10] = True  # 2 x 10 = 20
    mask[2:7, 3:7] = True  # 5 x 4 = 20, plus the overlap row makes 6 x 4 = 24 from rows 1..6
    rows, cols = sets.largest_rectangle(mask)
    assert (rows.stop - rows.start) * (cols.stop - cols.start) == 24
    assert mask[rows, cols].all()
    brute = max(
        (r1 - r0) * (c1 - c0)
        for r0 in range(8)
        for r1 in range(r0 + 1, 9)
        for c0 in range(10)
        for c1 in range(c0 + 1, 11)
        if mask[r0:r1, c0:c1].all()
    )
    assert brute == 24
    with pytest.raises(ValueError):
        sets.largest_rectangle(np.zeros((3, 3), bool))
