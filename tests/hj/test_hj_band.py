"""The narrow band of the level-set solver (core/hj/band.py): its bookkeeping against scipy, and
what it costs in accuracy on problems with known answers."""

import numpy as np
import pytest
from scipy import ndimage

from core.hj import Grid, SolverSettings, band, examples, sets, solve


def _crossings(grid, v):
    """Linear zero crossings (lowest, highest) along axis 0 of every axis-1 column that has both."""
    x0 = grid.axes[0]
    out = np.full((v.shape[1], 2), np.nan)
    for j in range(v.shape[1]):
        inside = np.nonzero(v[:, j] <= 0)[0]
        if len(inside) == 0 or inside.min() == 0 or inside.max() == len(x0) - 1:
            continue
        lo, hi, col = inside.min(), inside.max(), v[:, j]
        out[j] = (
            x0[lo - 1] + (x0[lo] - x0[lo - 1]) * col[lo - 1] / (col[lo - 1] - col[lo]),
            x0[hi] + (x0[hi + 1] - x0[hi]) * col[hi] / (col[hi] - col[hi + 1]),
        )
    return out


@pytest.mark.parametrize("width", [0, 1, 3, 12])
def test_dilation_is_the_box_dilation_of_scipy(width):
    """The running-count window against scipy, up to windows wider than an axis (12 > 11 cells),
    with marks on the faces of the box, where the window is clipped."""
    rng = np.random.default_rng(3)
    mask = rng.random((13, 17, 11)) < 0.02
    mask[0, 5, 5] = mask[12, 16, 10] = mask[6, 0, 10] = True
    ours, scratch = mask.copy(), np.zeros_like(mask)
    for axis in range(3):
        shape = (int(np.prod(mask.shape[:axis])), mask.shape[axis], int(np.prod(mask.shape[axis + 1 :])))
        band.dilate_axis(ours.reshape(shape), width, scratch.reshape(shape))
    expected = ndimage.binary_dilation(mask, structure=np.ones((2 * width + 1,) * 3, bool))
    assert np.array_equal(ours, expected)


def test_spans_are_aligned_cover_the_band_and_give_its_rate():
    ghost, n = 3, 45
    mask = np.zeros((2, n + 2 * ghost), bool)
    mask[0, ghost + 3 : ghost + 5] = True  # one short run -> [0, 8)
    mask[0, ghost + 9 : ghost + 11] = True  # touches it after alignment -> merged [0, 16)
    mask[0, ghost + 30 : ghost + 41] = True  # -> [24, 45): clamped to the line
    rate = np.arange(mask.size, dtype=float).reshape(mask.shape)
    spans = np.zeros((2, 2 * band.max_spans(n)), dtype=np.int64)
    nspans = np.zeros(2, dtype=np.int64)
    top = band.line_spans(mask, rate, ghost, 0, spans, nspans)
    assert list(nspans) == [2, 0]
    assert list(spans[0, :4]) == [0, 16, 24, 45]
    assert top == rate[0, ghost + 44]
    band.line_spans(mask, rate, ghost, 6, spans, nspans)  # runs widened by 6 cells: one span
    assert nspans[0] == 1 and list(spans[0, :2]) == [0, 45]
    mask[0] = False
    mask[0, ghost + 20] = True
    band.line_spans(mask, rate, ghost, 5, spans, nspans)  # [15, 26) aligned out to [8, 32)
    assert list(spans[0, :2]) == [8, 32]


def test_growing_disk_band_keeps_the_set_and_the_front():
    """Where the front moves with the characteristics (|u| <= 1 grows a disk), freezing the cells
    8 away from it moves the front by thousandths of a cell (measured 0.0005 dx at 81^2, 0.004 dx
    at 161^2); the only cells that change side are those the front passes within 1e-5 of."""
    center, radius, T = (0.3, -0.2), 0.5, 0.5
    for n in (81, 161):
        g = Grid((-2.0, -2.0), (2.0, 2.0), (n, n))
        runs = {
            cells: solve(
                g,
                examples.speed_ball(grows=True),
                sets.ball(g, center, radius),
                T,
                settings=SolverSettings(cfl=1.2, dtype="float64", n_outputs=1, band_cells=cells),
            )
            for cells in (0, 8)
        }
        full, banded = runs[0].final, runs[8].final
        changed = (full <= 0) != (banded <= 0)
        assert np.all(np.abs(full[changed]) < 1e-5)
        shift = np.nanmax(np.abs(_crossings(g, full) - _crossings(g, banded))) / g.spacing[0]
        assert shift < 0.01, shift
        exact = sets.ball(g, center, radius + T)
        assert np.abs(banded - exact)[np.abs(exact) < 2 * g.spacing[0]].max() < 0.1 * g.spacing[0]


def test_band_in_3d_keeps_the_ball():
    g = Grid((-2.0,) * 3, (2.0,) * 3, (41,) * 3)
    target = sets.ball(g, (0.3, -0.2, 0.1), 0.5)
    full, banded = [
        solve(
            g,
            examples.speed_ball(True, ndim=3),
            target,
            0.5,
            settings=SolverSettings(dtype="float64", n_outputs=1, band_cells=cells),
        ).final
        for cells in (0, 8)
    ]
    changed = (full <= 0) != (banded <= 0)
    assert np.all(np.abs(full[changed]) < 1e-5)
    near = np.abs(full) < 2 * g.spacing[0]
    assert np.abs(full - banded)[near].max() < 0.05 * g.spacing[0]


def test_band_error_where_the_interior_feeds_a_standing_front():
    """The band's limit, measured: on the double integrator part of the tube boundary stands still
    while values carried from deep inside the slab reach it, and frozen interior cells bring stale
    values. The zero crossings move by up to a cell for a 6-cell band at 161^2 (measured 1.41 dx)
    and less for wider bands (12 cells: 0.33 dx); this is why the product's band width is checked
    against the full solve on its own model (tests/test_envelope_vgamma.py)."""
    g = Grid((-3.0, -2.0), (3.0, 2.0), (161, 161))
    target = np.abs(g.states()[0]) - 0.5
    shift = {}
    full = None
    for cells in (0, 6, 12):
        v = solve(
            g,
            examples.double_integrator(),
            target,
            1.0,
            settings=SolverSettings(dtype="float64", n_outputs=1, band_cells=cells),
        ).final
        if cells == 0:
            full = _crossings(g, v)
        else:
            shift[cells] = np.nanmax(np.abs(_crossings(g, v) - full)) / g.spacing[0]
    assert shift[12] < 0.5
    assert shift[12] < 0.5 * shift[6]


def test_band_settings_are_checked():
    with pytest.raises(ValueError, match="band_cells"):
        SolverSettings(band_cells=3)
    with pytest.raises(ValueError, match="band_cells"):
        SolverSettings(band_cells=8, backend="numpy")
    assert band.rebuild_every(8, 1.2, 3) == 4
