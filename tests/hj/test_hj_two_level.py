"""The axis-scaled narrow band (core/hj/axis_band.py) and the coarse-to-fine pair (core/hj/refine.py)
on problems with known answers, before the Citation sets use them (bench/citation_reach.py)."""

import numpy as np
import pytest
from test_hj_band import _crossings

from core.hj import Grid, SolverSettings, axis_band, examples, refine, sets, solve
from core.hj.solver import solve_concurrently


def test_prolongation_is_exact_on_multilinear_fields():
    """Linear interpolation one axis at a time reproduces x0 x1 x2 + linear terms at every fine
    node, also where the fine nodes are not coarse nodes (100 fine over 51 coarse)."""
    coarse, fine = (
        Grid((-1.0, 0.0, 2.0), (1.0, 3.0, 5.0), (51, 21, 11)),
        Grid((-1.0, 0.0, 2.0), (1.0, 3.0, 5.0), (100, 40, 23)),
    )

    def field(x0, x1, x2):
        return x0 * x1 * x2 - 2.0 * x0 + 0.5 * x2 + 3.0

    weights = [refine.prolongation(c, f) for c, f in zip(coarse.axes, fine.axes, strict=True)]
    np.testing.assert_allclose(refine.prolong(field(*coarse.states()), weights), field(*fine.states()), atol=1e-12)


def test_widths_follow_each_axis_speed_and_the_rebuild_keeps_the_front_inside():
    """Citation-like axis rates (q, alpha, theta: 850, 286, 50 per s): the half-widths are the stencil
    plus the cells moved in `period` steps plus the margin; whatever the band's own step, the rebuild
    period keeps every axis's movement within its width minus the stencil."""
    rates = np.array([286.0, 50.0, 850.0])
    widths = axis_band.AxisBand(period=3, margin=1).widths(rates, 1.2)
    assert widths == (5, 5, 7)
    for dt in (1.2 / 1186.0, 1.2 / 955.0, 1.2 / 600.0, 1e-2):
        every = axis_band.rebuild_every(widths, rates, dt)
        assert every >= 1
        moved = every * dt * rates
        assert every == 1 or np.all(moved <= np.array(widths) - 3 + 1e-12)
    with pytest.raises(ValueError, match="period"):
        axis_band.AxisBand(period=0)


def test_axis_band_grows_the_3d_ball_like_every_cell():
    """Ball of radius 0.5 growing at unit speed for 0.5 s on 41^3: the band's values agree with the
    every-cell solve's near the front to 5 % of a cell, and the zero level set is the radius-1.0
    sphere to 5e-3 (the every-cell solve's own error there, tests/hj/test_hj_solver.py)."""
    g = Grid((-2.0,) * 3, (2.0,) * 3, (41,) * 3)
    target = sets.ball(g, (0.3, -0.2, 0.1), 0.5)
    ham = examples.speed_ball(True, ndim=3)
    s = SolverSettings(dtype="float64", n_outputs=2, cfl=1.2)
    full = solve(g, ham, target, 0.5, settings=s)
    banded = axis_band.solve(g, ham, target, 0.5, settings=s)
    assert banded.steps <= full.steps
    exact = sets.ball(g, (0.3, -0.2, 0.1), 1.0)
    near = np.abs(full.final) < 2 * g.spacing[0]
    assert np.abs(full.final - banded.final)[near].max() < 0.05 * g.spacing[0]
    assert np.abs(banded.final - exact)[np.abs(exact) < g.spacing[0]].max() < 5e-3
    assert sets.iou(banded.values[1] <= 0, full.values[1] <= 0) > 0.999


def test_coarse_far_field_removes_the_stale_value_error_of_a_narrow_band():
    """Where the band is weakest (tests/hj/test_hj_band.py: on the double integrator part of the tube
    boundary stands still while values from deep inside the slab reach it): with its frozen cells
    held at a coarse (81^2) every-cell solve's values, the same narrow band moves the zero crossings
    of the 161^2 backward tube by less than half as much as with stale frozen values."""
    fine, coarse = Grid((-3.0, -2.0), (3.0, 2.0), (161, 161)), Grid((-3.0, -2.0), (3.0, 2.0), (81, 81))
    ham = examples.double_integrator()
    s = SolverSettings(dtype="float64", n_outputs=1, cfl=1.2)
    level = refine.TwoLevel(axis_band.AxisBand(period=2, margin=0), coarse_outputs=40)
    exact = _crossings(fine, solve(fine, ham, np.abs(fine.states()[0]) - 0.5, 1.0, settings=s).final)
    stale = axis_band.solve(fine, ham, np.abs(fine.states()[0]) - 0.5, 1.0, "backward", s, level.band)
    coarse_tube = solve_concurrently(
        [(coarse, ham, np.abs(coarse.states()[0]) - 0.5, 1.0, "backward")],
        SolverSettings(dtype="float64", n_outputs=40, cfl=1.2),
    )[0]
    weights = [refine.prolongation(c, f) for c, f in zip(coarse.axes, fine.axes, strict=True)]
    far = refine.CoarseFarField(coarse_tube, weights, np.dtype("float64"))
    fresh = axis_band.solve(fine, ham, np.abs(fine.states()[0]) - 0.5, 1.0, "backward", s, level.band, far)
    shift = {
        name: np.nanmax(np.abs(_crossings(fine, t.final) - exact)) / fine.spacing[0]
        for name, t in (("stale", stale), ("far field", fresh))
    }
    print(f"zero-crossing shift against every cell, cells: {shift}")
    assert shift["far field"] < 0.5 * shift["stale"]
    assert shift["far field"] < 0.5
