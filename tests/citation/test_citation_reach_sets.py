"""Citation II reachable sets with real control inputs (seed 001 Sec. V.B, VI.B; issue 8) on
reduced grids: longitudinal 33^3 (Table 3 domain; odd so that q = 0 is a node), lateral 81^2
(Table 6 domain). Full-size 100^3 / 200^2 solves run in bench/citation_reach.py.

Numbers reproduced: N6, N7 (Fig. 19), N9 (Figs. 25-29), N10 (Table 7), N11 (Table 8)."""

from __future__ import annotations

import dataclasses
import time
from itertools import pairwise

import numpy as np
import pytest

from core.citation import reach
from core.citation.cases import CitationCase, paper_cases, solve_citation_case
from core.citation.database import open_database
from core.citation.dynamics import lateral_affine, longitudinal_affine
from core.citation.model import citation_model
from core.envdb.build import build
from core.envdb.interpolate import Method
from core.envdb.store import EnvelopeStore
from core.hj import refine
from core.hj.kernels import compiled_kernels
from core.hj.sets import iou

pytestmark = pytest.mark.slow

LON = (33, 33, 33)
LAT = (81, 81)
SL, REF = 0.0, (0.4, 0.0)


def percent(values) -> float:
    return reach.percent_inside(values)


def linear_r2(x, y) -> float:
    x, y = np.asarray(x, float), np.asarray(y, float)
    fit = np.polyval(np.polyfit(x, y, 1), x)
    return 1.0 - np.sum((y - fit) ** 2) / np.sum((y - y.mean()) ** 2)


# ----------------------------------------------------------------------------- the Hamiltonians


@pytest.mark.parametrize("time_sign", [1.0, -1.0])
def test_tabulated_hamiltonian_is_the_bang_bang_minimum_of_the_dynamics(time_sign):
    """Eq. 23-24 and 29-30: the compiled H equals min over the input-box vertices of (s p).f, with
    f from core/citation/dynamics.py, at every node; the LF bounds cover every admissible input."""
    model = citation_model(25.0, 0.3, 0.0)
    rng = np.random.default_rng(1)
    for motion, shape in (("longitudinal", (15, 17, 19)), ("lateral", (21, 23))):
        system, _ = reach.reduced_case(model, motion, shape)
        ham = system.hamiltonian()
        states = system.grid.states()
        p = [rng.normal(size=system.grid.shape) for _ in states]
        out = np.empty(system.grid.shape)
        fields = ham.fields_on(system.grid, np.float64)
        compiled_kernels(ham.value, len(shape)).hamiltonian_field(
            *system.grid.axes, *p, time_sign, ham.params, fields, out
        )
        if motion == "longitudinal":
            drift, gain = longitudinal_affine(model, *states)
        else:
            drift, gain = lateral_affine(model, *system_trim(model), *states)
            gain = gain[:, None]
        best = np.full(system.grid.shape, np.inf)
        bounds = ham.dissipation(states)
        for vertex in np.ndindex(*(2,) * system.u_lo.size):
            u = np.array([(system.u_lo, system.u_hi)[v][j] for j, v in enumerate(vertex)])
            f = drift + np.einsum("ij...,j->i...", gain, u)
            best = np.minimum(best, sum(time_sign * pk * fk for pk, fk in zip(p, f, strict=True)))
            assert np.all(np.abs(f) <= bounds + 1e-9)
        u_mid = 0.5 * (system.u_lo + system.u_hi)
        assert np.all(np.abs(drift + np.einsum("ij...,j->i...", gain, u_mid)) <= bounds + 1e-9)
        np.testing.assert_allclose(out, best, rtol=1e-9, atol=1e-9)


def system_trim(model):
    grid = reach.lateral_grid((21, 23))
    t = reach.lateral_trim_target(model, grid)
    return t.alpha_trim, t.theta_trim


def test_targets_are_the_trim_sets_thickened_in_rate():
    model = citation_model(0.0, 0.4, 0.0)
    t = reach.longitudinal_trim_target(model, reach.longitudinal_grid(LON))
    assert t.box[2] == (-0.01, 0.01)
    # the Table 4 style trim point lies inside its own target box
    assert t.box[0][0] <= t.alpha_trim <= t.box[0][1] and t.box[1][0] <= t.theta_trim <= t.box[1][1]
    assert 0 < percent(t.values) < 1.0
    mask = reach.longitudinal_trim_target(model, reach.longitudinal_grid(LON), "trim")
    assert 0 < np.count_nonzero(mask.values <= 0) <= np.count_nonzero(t.values <= 0)
    lat = reach.lateral_trim_target(model, reach.lateral_grid(LAT))
    assert lat.box[1] == (-0.01, 0.01) and lat.box[0][0] < 0 < lat.box[0][1]
    with pytest.raises(ValueError, match="no longitudinal trim point"):
        reach.longitudinal_trim_target(citation_model(100.0, 0.4, 0.0), reach.longitudinal_grid(LON))


# ----------------------------------------------------------------------------- longitudinal (N6, N7)


@pytest.fixture(scope="module")
def longitudinal_db(tmp_path_factory):
    store = EnvelopeStore(tmp_path_factory.mktemp("lon") / "lon.zarr")
    cases = paper_cases("longitudinal", losses=(0.0,), shape=LON, horizon_s=1.0) + paper_cases(
        "longitudinal", losses=(50.0, 100.0), flight_conditions=[REF, (0.4, 10000.0)], shape=LON, horizon_s=1.0
    )
    report = build(store, cases, solve_citation_case, scheduler="serial", progress=False)
    return open_database("longitudinal", store), report


N7_BY_MACH = {"forward": (17.9, 44.8, 64.7), "backward": (53.7, 78.9, 90.5)}  # Mach 0.2/0.3/0.4 SL
N7_BY_ALTITUDE = {"forward": (64.7, 48.3, 25.0), "backward": (90.5, 70.5, 45.0)}  # Mach 0.4, 0/5000/10000 m


def test_longitudinal_sets_grow_with_mach_and_shrink_with_altitude_N6_N7(longitudinal_db):
    db, _ = longitudinal_db
    machs, alts = (0.2, 0.3, 0.4), (0.0, 5000.0, 10000.0)
    for d in ("forward", "backward"):
        by_mach = [db.percent_inside(d, m, SL, 0.0, 1.0) for m in machs]
        by_alt = [db.percent_inside(d, 0.4, h, 0.0, 1.0) for h in alts]
        print(
            f"N7 longitudinal {d}: Mach 0.2/0.3/0.4 SL {np.round(by_mach, 2)} %, "
            f"Mach 0.4 at 0/5000/10000 m {np.round(by_alt, 2)} %"
        )
        assert by_mach[0] < by_mach[1] < by_mach[2] and by_alt[0] > by_alt[1] > by_alt[2]
        assert linear_r2(machs, by_mach) > 0.95 and linear_r2(alts, by_alt) > 0.95
        # README's N7 row, % of the 33^3 grid at 0.1 precision
        np.testing.assert_allclose(by_mach, N7_BY_MACH[d], atol=0.05)
        np.testing.assert_allclose(by_alt, N7_BY_ALTITUDE[d], atol=0.05)
    # N6: forward and backward differ (states reachable but not recoverable, and vice versa)
    f = db.value("forward", 0.4, SL, 0.0, 1.0) <= 0
    b = db.value("backward", 0.4, SL, 0.0, 1.0) <= 0
    assert (f & ~b).sum() > 0.005 * f.size and (b & ~f).sum() > 0.05 * f.size
    assert (f & b).sum() / (f | b).sum() < 0.9


def test_longitudinal_sets_grow_with_horizon(longitudinal_db):
    db, _ = longitudinal_db
    hz = (0.25, 0.5, 0.75, 1.0)
    for d in ("forward", "backward"):
        sizes = [db.percent_inside(d, 0.4, 10000.0, 0.0, h) for h in hz]
        assert all(a < b for a, b in pairwise(sizes))


def test_total_tail_loss_leaves_a_tiny_longitudinal_set_N7(longitudinal_db):
    """Paper: 0.11 % of the grid at 100 % loss. Our pseudo-trim (eq. 21) exists at Mach 0.4, 10000 m
    but not at Mach 0.4 sea level, where that case is reported failed instead. Ours at Mach 0.4,
    10000 m (README): backward 0.11 % (41 of 33^3 nodes), forward 0.03 % (10 nodes)."""
    db, report = longitudinal_db
    failed = [cid for cid in report.failed if "tail_loss_percent-100" in cid]
    assert failed and all("no longitudinal trim point" in report.failed[c] for c in failed)
    nominal = {d: db.percent_inside(d, 0.4, 10000.0, 0.0, 1.0) for d in ("forward", "backward")}
    partial = {d: db.percent_inside(d, 0.4, 10000.0, 50.0, 1.0) for d in ("forward", "backward")}
    total = {d: db.percent_inside(d, 0.4, 10000.0, 100.0, 1.0) for d in ("forward", "backward")}
    print(
        f"N7 100 % loss at Mach 0.4, 10000 m: forward {total['forward']:.3f} %, backward {total['backward']:.3f} % "
        f"(paper 0.11 %); 0 %: {nominal}; 50 %: {partial}"
    )
    assert total["backward"] == pytest.approx(0.11, abs=0.005)
    assert total["forward"] == pytest.approx(0.03, abs=0.005)
    for d in ("forward", "backward"):
        assert total[d] < 0.02 * nominal[d]
        # the fin alone barely matters longitudinally (Sec. V.A): 50 % within 2 % of nominal
        assert partial[d] == pytest.approx(nominal[d], rel=0.02)


# ----------------------------------------------------------------------------- lateral (N9-N11)


@pytest.fixture(scope="module")
def lateral(tmp_path_factory):
    store = EnvelopeStore(tmp_path_factory.mktemp("lat") / "lat.zarr")
    cases = paper_cases("lateral", losses=(0.0,), shape=LAT, horizon_s=1.0) + paper_cases(
        "lateral", losses=(25.0, 50.0, 75.0), flight_conditions=[REF], shape=LAT, horizon_s=1.0
    )
    report = build(store, cases, solve_citation_case, scheduler="serial", progress=False)
    assert not report.failed
    direct = {
        key: solve_citation_case(
            paper_cases("lateral", losses=(loss,), flight_conditions=[(m, h)], shape=LAT, horizon_s=1.0)[0]
        )
        for key in ((0.35, 0.0, 0.0), (0.4, 7500.0, 0.0), (0.4, 0.0, 40.0), (0.4, 0.0, 60.0))
        for (m, h, loss) in [key]
    }
    return open_database("lateral", store), direct


def test_lateral_sets_follow_speed_altitude_damage_and_horizon_N9(lateral):
    db, _ = lateral
    machs, alts, losses, hz = (0.2, 0.3, 0.4), (0.0, 5000.0, 10000.0), (0.0, 25.0, 50.0, 75.0), (0.5, 0.75, 1.0)
    for d in ("forward", "backward"):
        by_mach = [db.percent_inside(d, m, SL, 0.0) for m in machs]
        by_alt = [db.percent_inside(d, 0.4, h, 0.0) for h in alts]
        by_loss = np.array([db.percent_inside(d, 0.4, SL, x) for x in losses])
        by_hz = [db.percent_inside(d, 0.4, 5000.0, 0.0, h) for h in hz]
        print(
            f"N9 lateral {d}: Mach {np.round(by_mach, 2)}, altitude {np.round(by_alt, 2)}, "
            f"loss {np.round(by_loss, 2)}, horizon 0.5/0.75/1 s at 5000 m {np.round(by_hz, 2)} %"
        )
        assert by_mach[0] < by_mach[1] < by_mach[2] and by_alt[0] > by_alt[1] > by_alt[2]
        assert linear_r2(alts, by_alt) > 0.95
        assert by_loss[-1] < 0.5 * by_loss[0]
        assert all(a < b for a, b in pairwise(by_hz)) and linear_r2(hz, by_hz) > 0.95
        # "declines almost quadratically" (Fig. 29d): the decline accelerates from 0-25 % to 25-50 %
        res = [np.sum((by_loss - np.polyval(np.polyfit(losses, by_loss, k), losses)) ** 2) for k in (1, 2)]
        print(f"    residual sum of squares: linear {res[0]:.1f}, quadratic {res[1]:.1f}")
        assert by_loss[0] - by_loss[1] < by_loss[1] - by_loss[2] and res[1] < res[0]
    backward = [db.percent_inside("backward", 0.4, SL, x) for x in losses]
    assert all(a > b for a, b in pairwise(backward))


def _table(db, direct, method, field):
    rows = []
    for (m, h, loss), result in direct.items():
        for d in ("forward", "backward"):
            k = int(np.argmin(np.abs(db.horizons_s - 1.0)))
            assert result.horizons_s[k] == pytest.approx(1.0)
            direct_mask = getattr(result, d)[k] <= 0
            actual = np.count_nonzero(direct_mask)
            metric = db.percent_inside(d, m, h, loss, 1.0, method) / 100.0 * direct_mask.size
            v = db.value(d, m, h, loss, 1.0, method, source=field)
            disagree = np.count_nonzero((v <= 0) != direct_mask)
            rows.append(((m, h, loss), d, actual, metric, np.count_nonzero(v <= 0), disagree))
    return rows


def test_interpolated_grid_counts_against_direct_solves_N10_N11(lateral):
    """Tables 7 and 8 redone: counts of a direct solve at Mach 0.35 SL, Mach 0.4 at 7500 m (linear in
    the flight condition) and at 40 % and 60 % loss (quadratic in loss), against the database. Paper:
    errors -3.9 % .. +6.7 %. The "fit" rows use the paper's least-squares models; "local" rows the
    nearest-node interpolation the on-line queries use."""
    db, direct = lateral
    worst, median = {}, {}
    for mode in ("fit", "local"):
        for field in ("distance", "value"):
            rows = _table(db, direct, Method(damage_degree=2, flight_degree=1, mode=mode), field)
            print(f"\nN10/N11 ({mode}, {field} fields), lateral {db.grid.shape}, T = 1 s")
            print("case                  set       actual  metric-interp (err)   set-interp (err)   cell disagreement")
            e_metric, e_set, dis = [], [], []
            for key, d, actual, metric, from_fields, disagree in rows:
                e_metric.append(100.0 * (metric - actual) / actual)
                e_set.append(100.0 * (from_fields - actual) / actual)
                dis.append(100.0 * disagree / actual)
                print(
                    f"{str(key):21s} {d:9s} {actual:6d}  {metric:8.0f} ({e_metric[-1]:+6.2f} %)  {from_fields:6d} "
                    f"({e_set[-1]:+7.2f} %)  {100.0 * disagree / db.grid.shape[0] / db.grid.shape[1]:5.2f} % of grid, "
                    f"{dis[-1]:6.2f} % of the set"
                )
            worst[mode, field] = (max(map(abs, e_metric)), max(map(abs, e_set)), max(dis))
            median[mode, field] = (np.median(np.abs(e_metric)), np.median(np.abs(e_set)))
    for key, (m, s, c) in worst.items():
        print(
            f"largest |error| {key}: size metric {m:.2f} %, set from fields {s:.2f} %, cells {c:.2f} % "
            f"(paper, size metric: 6.68 %); median |error| {median[key][0]:.2f} %, {median[key][1]:.2f} %"
        )
    # The paper's worst size-metric error is 6.68 %; ours on the 81^2 test grid (README, N10/N11) is
    # 17.5 % under the least-squares fit (60 % loss forward) and 13.8 % under nearest-node
    # interpolation (Mach 0.4 at 7500 m backward); the median local errors, 6.0 % (size metric) and
    # 3.1 % (set from the fields), are of the paper's size. Asserted at 0.5 percentage points.
    assert worst["fit", "distance"][0] == pytest.approx(17.5, abs=0.5)
    assert worst["local", "distance"][0] == pytest.approx(13.8, abs=0.5)
    assert median["local", "distance"][0] == pytest.approx(6.0, abs=0.5)
    assert median["local", "distance"][1] == pytest.approx(3.1, abs=0.5)
    # sets from interpolated distance fields agree with the direct sets cell by cell: worst 15.6 %
    assert worst["local", "distance"][2] == pytest.approx(15.6, abs=0.5)
    # the raw tube values are no distances: interpolating them is markedly worse
    assert worst["local", "value"][2] > 1.5 * worst["local", "distance"][2]


def test_database_band_keeps_the_every_cell_masks_on_the_table_6_grid():
    """The database's narrow band (CitationCase.band_cells) on Table 6's 200^2 grid, where it freezes
    most nodes (it covers about everything on the reduced test grids): at every output time its
    forward and backward masks agree with the every-cell solve's to IoU >= 0.98, and it is faster.
    Measured: >= 0.994 except backward at 0.25 s, 0.985, where the two differ most from each other
    but not in accuracy: against a 598^2 reference (bench/citation_reach.py --lateral-reference 3)
    the band scores 0.942 there and every cell 0.928; at every output time the band is within 0.005
    IoU of every cell's score against that reference."""
    case = CitationCase("lateral", 0.4, 0.0, 0.0, horizon_s=1.0)
    assert case.band_cells > 0
    banded, banded_cpu = _cpu_timed(solve_citation_case, case)
    every, every_cpu = _cpu_timed(solve_citation_case, dataclasses.replace(case, band_cells=0))
    for d in ("forward", "backward"):
        scores = [iou(b <= 0, e <= 0) for b, e in zip(getattr(banded, d)[1:], getattr(every, d)[1:], strict=True)]
        print(f"lateral 200^2 {d}: band vs every cell IoU {np.round(scores, 4)}")
        assert min(scores) >= 0.98
    print(f"lateral 200^2 CPU time: band {banded_cpu:.2f} s, every cell {every_cpu:.2f} s")
    assert banded_cpu < every_cpu


def _cpu_timed(f, *args):
    """(f(*args), CPU seconds of this process's threads): the solver's work, without host steal."""
    t = time.process_time()
    out = f(*args)
    return out, time.process_time() - t


# ----------------------------------------------------------------------------- Monte Carlo (N12)


def test_monte_carlo_histories_from_the_backward_set_reach_the_trim_set_N12(longitudinal_db):
    """Fig. 20: from (18 deg, 31 deg, 0) at Mach 0.4 SL, inside the backward set, sampled flap and
    elevator histories (new values every 0.1 s, thrust holding V) reach the trim set within 1 s.
    Also from other nodes well inside; and from nodes just outside the set none of them does."""
    db, _ = longitudinal_db
    model = citation_model(0.0, 0.4, 0.0)
    key = (0.4, 0.0, 0.0)
    box = db.cases[key].attrs["metadata"]["trim_box"]
    k = int(np.argmin(np.abs(db.horizons_s - 1.0)))
    dist = db.snapshot(key, "backward_distance", k)
    start = np.radians([18.0, 31.0, 0.0])
    assert db.grid.interpolate(dist, start[:, None])[0] < 0
    reached, hit_t, inputs = reach.monte_carlo_longitudinal(model, start, box, 1.0, 2000, seed=20)
    print(
        f"N12: {reached.sum()} of 2000 sampled histories from (18, 31, 0) reach the trim set, "
        f"first after {hit_t[reached].min():.2f} s"
    )
    assert reached.any() and hit_t[reached].max() <= 1.0
    assert np.ptp(inputs[reached][0], axis=0).min() > 0  # the inputs really change along the history
    cell = np.min(db.grid.spacing / db.grid.span)
    states = np.stack(db.grid.states()).reshape(3, -1)
    rng = np.random.default_rng(0)
    for name, band in (("inside", (-np.inf, -2 * cell)), ("outside", (2 * cell, 4 * cell))):
        nodes = np.flatnonzero((dist.ravel() > band[0]) & (dist.ravel() < band[1]))
        counts = [
            reach.monte_carlo_longitudinal(model, states[:, i], box, 1.0, 1000, seed=int(i))[0].sum()
            for i in rng.choice(nodes, 8, replace=False)
        ]
        print(f"N12 {name} nodes: histories reaching the trim set {counts} (of 1000 each)")
        if name == "inside":
            assert min(counts) > 0
        else:
            assert max(counts) == 0


def test_coarse_to_fine_sets_agree_with_the_every_cell_solve():
    """reach.envelopes(two_level=...) (core/hj/refine.py: a 17^3 every-cell far field under a fine
    axis-scaled band) on the 33^3 test grid: forward and backward masks within IoU 0.99 of the
    every-cell solve at every output time (on 100^3, bench/citation_reach.py: 0.992-0.997)."""
    model = citation_model(0.0, 0.4, 0.0)
    settings = dataclasses.replace(CitationCase("longitudinal", 0.4, 0.0, 0.0).solver_settings(), band_cells=0)
    every = reach.envelopes(model, "longitudinal", LON, 1.0, 4, settings)
    two = reach.envelopes(model, "longitudinal", LON, 1.0, 4, settings, two_level=refine.TwoLevel())
    for d in ("forward", "backward"):
        scores = [
            iou(a <= 0, b <= 0) for a, b in zip(getattr(two, d).values[1:], getattr(every, d).values[1:], strict=True)
        ]
        print(f"33^3 {d}: coarse-to-fine vs every cell IoU {np.round(scores, 4)}")
        assert min(scores) >= 0.99
