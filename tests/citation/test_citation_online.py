"""The damaged Citation's envelope on-line (issue 20; seed 001 Fig. 1): the product database
interpolated at the flown condition against an exact solve there, and the PFD limits read from the
safe sets (core/citation/online.py).

The flown condition is the shipped Citation scenarios' (scenarios/citation_*.toml: Mach 0.38 at
5000 m), which lies off the database's nodes on both axes of its "L" of flight conditions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from core.citation.cases import TAIL_LOSSES_PERCENT, solve_citation_case
from core.citation.online import (
    SolvedSets,
    database_sets,
    interval_around,
    level_flight_speeds,
    open_product_database,
    product_cases,
    product_fingerprint,
    product_flight_conditions,
    reduced_limits,
    solve_sets,
)
from core.envdb.build import build
from core.envdb.interpolate import Method, flight_condition_weights, polynomial_weights
from core.envdb.store import EnvelopeStore
from core.hj.sets import iou
from core.scenario import load_scenario

pytestmark = pytest.mark.slow

QUERY_LOSSES = (50.0, 40.0)  # a shipped scenario's loss (a node) and one between nodes


def flown_condition() -> tuple[float, float]:
    """(Mach, altitude) of the shipped Citation scenarios' initial state."""
    from core.atmosphere import speed_of_sound

    s = load_scenario("citation_tail_loss_50")
    return s.initial.tas_mps / float(speed_of_sound(s.initial.altitude_m)), s.initial.altitude_m


def nodes_read(mach: float, altitude_m: float, loss: float) -> set[tuple[float, float, float]]:
    """The product lattice's (Mach, altitude, loss) nodes a query's weights use."""
    fcs = flight_condition_weights(product_flight_conditions(), mach, altitude_m, (0.4, 0.0), Method())
    losses = np.array(TAIL_LOSSES_PERCENT)
    w = polynomial_weights(losses, loss, Method().damage_degree, Method().mode)
    return {(m, h, float(d)) for (m, h) in fcs for d in losses[np.abs(w) > 1e-12]}


@pytest.fixture(scope="module")
def product_db(tmp_path_factory):
    """The product database's cases (core/citation/online.py `product_cases`: the server's grids and
    settings) at the nodes the queries below read: the same interpolation as the whole database."""
    mach, altitude = flown_condition()
    nodes = set().union(*(nodes_read(mach, altitude, loss) for loss in QUERY_LOSSES))
    cases = [c for c in product_cases() if (c.mach, c.altitude_m, c.tail_loss_percent) in nodes]
    assert len(cases) == 2 * len(nodes)
    path = str(tmp_path_factory.mktemp("citation") / "product.zarr")
    store = EnvelopeStore(path)
    store.root.attrs["fingerprint"] = product_fingerprint()  # these cases are the product's
    report = build(store, cases, solve_citation_case, scheduler="serial", progress=False)
    assert not report.failed, report.failed
    return open_product_database(path)


def grid_mask(sets) -> np.ndarray:
    """The safe set {max(forward, backward) <= 0} on the sets' own grid nodes."""
    return sets.at(np.stack([x.ravel() for x in sets.grid.states()])).reshape(sets.grid.shape) <= 0.0


@pytest.mark.parametrize("loss", QUERY_LOSSES)
@pytest.mark.parametrize("motion", ["longitudinal", "lateral"])
def test_database_sets_at_the_flown_condition_match_an_exact_solve(product_db, motion, loss):
    """Issue 20: the database interpolated at the flown Mach and altitude (Mach between the lattice's
    nodes) and a loss against an exact solve there: IoU >= 0.95 of the safe sets (forward and
    backward at T = 1 s). Measured 0.971 / 0.972 (longitudinal / lateral) at 50 %, 0.966 / 0.980 at 40 %."""
    mach, altitude = flown_condition()
    assert not any(math.isclose(mach, m) for m, _ in product_flight_conditions())
    exact = solve_sets(motion, mach, altitude, loss)
    interpolated = database_sets(product_db[motion], mach, altitude, loss)
    assert interpolated.grid == exact.grid
    a, b = grid_mask(interpolated), grid_mask(exact)
    assert a.any() and not a.all()
    assert iou(a, b) >= 0.95


def test_interval_around_finds_the_safe_run_nearest_the_state():
    x = np.linspace(-3.0, 3.0, 61)
    safe = np.minimum(np.abs(x) - 1.0, np.abs(x - 2.5) - 0.3)  # signed distance: |x| <= 1 and 2.2 <= x <= 2.8
    lo, hi = interval_around(x, safe, 0.2)
    assert lo == pytest.approx(-1.0, abs=1e-9) and hi == pytest.approx(1.0, abs=1e-9)
    lo, hi = interval_around(x, safe, 2.0)  # outside both: the nearer run
    assert lo == pytest.approx(2.2, abs=1e-9) and hi == pytest.approx(2.8, abs=1e-9)
    assert interval_around(x, np.abs(x) + 0.1, 0.0) is None  # no safe point on the line
    lo, hi = interval_around(x, x - 1.0, 0.0)  # safe up to 1, down to the line's end
    assert lo is None and hi == pytest.approx(1.0)
    nan_edge = np.where(x < -2.0, np.nan, np.abs(x) - 2.5)  # NaN: outside the grid, not a bound
    assert interval_around(x, nan_edge, 0.0) == (None, pytest.approx(2.5))


def test_sideslip_and_yaw_rate_limits_narrow_with_tail_loss():
    """N9 (seed 001 Figs. 25-29): the beta-r safe set shrinks as the fin goes; at the trim point the
    sideslip and yaw-rate limits narrow at every step of 25 % (measured: beta +-20.5, +-13.1, +-7.4 deg
    and r +-43.5, +-20.7, +-11.4 deg/s at 0, 50, 75 %)."""
    mach, altitude = flown_condition()
    widths = []
    for loss in (0.0, 25.0, 50.0, 75.0):
        lim = reduced_limits(None, solve_sets("lateral", mach, altitude, loss), 0.0, 0.0, 0.0, 0.0, 0.0)
        assert lim.beta is not None and lim.r is not None and None not in lim.beta + lim.r
        assert lim.beta[0] < 0.0 < lim.beta[1] and lim.r[0] < 0.0 < lim.r[1]
        widths.append((lim.beta[1] - lim.beta[0], lim.r[1] - lim.r[0]))
    beta_w, r_w = np.array(widths).T
    assert np.all(np.diff(beta_w) < 0) and np.all(np.diff(r_w) < 0)
    assert math.degrees(beta_w[3]) < 0.5 * math.degrees(beta_w[0])


def test_pitch_limits_are_the_safe_sets_slice_through_the_state():
    """The pitch limits are where the safe set's theta slice at the state's alpha and q crosses zero:
    the safe field is negative just inside them and positive just outside."""
    mach, altitude = flown_condition()
    sets = solve_sets("longitudinal", mach, altitude, 50.0)
    assert isinstance(sets, SolvedSets)
    alpha, q = math.radians(2.0), 0.0
    lim = reduced_limits(sets, None, alpha, math.radians(2.0), q, 0.0, 0.0)
    lo, hi = lim.theta
    assert lo is not None and hi is not None and lo < math.radians(2.0) < hi
    eps = 0.01
    inside = sets.at(np.array([[alpha, alpha], [lo + eps, hi - eps], [q, q]]))
    outside = sets.at(np.array([[alpha, alpha], [lo - eps, hi + eps], [q, q]]))
    assert np.all(inside <= 0.0) and np.all(outside > 0.0)


def test_level_flight_speeds_bound_the_trimmed_speeds():
    """Level trim at 5000 m: the undamaged Citation trims from a low-speed limit up; below it no
    flap and elevator within Table 2 hold alpha = theta; the amber band ends where the trim begins."""
    s = level_flight_speeds(0.0, 5000.0)
    assert s.trimmable.any() and not s.trimmable.all()
    first = s.tas_mps[np.argmax(s.trimmable)]
    assert 50.0 < first < 90.0  # a Citation's flaps-down minimum speed at 16 400 ft, m/s TAS
    bands = s.no_equilibrium_bands_mps()
    assert bands[0][0] == -math.inf and bands[0][1] == pytest.approx(first - 1.25)
