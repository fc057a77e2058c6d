"""Change detection and adaptive identification (issue 15) on the product configuration: the
identifier the server builds (RuntimeConfig's window and rate, OnlineIdentifier's defaults),
updated every identification_period_s, on the product's scenarios, sensors and truth simulator."""

import os
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from core.identification import OnlineIdentifier, ProcessStats, gaussian_posterior, truth_fit
from core.identification.change import locate_change, split_log_bayes_factors
from core.identification.monitor import InnovationMonitor, SampleScreen, SampleTest, SequentialTest
from core.identification.online import MIN_WINDOW_S, UPDATE_PERIOD_S
from core.identification.posterior import CarriedGroup, CarriedPrior, with_carried_prior
from core.rcam.parameters import load_rcam
from core.rcam.truth.simulator import Simulator
from core.scenario import load_scenario
from core.sensor_log import write_sensor_log
from core.sensors import SAMPLE_FIELDS
from server.cli import main
from server.runtime import RuntimeConfig  # the server's settings (if it moves, follow it here)
from tests.core.effective import normalised_error

COL = {f: i for i, f in enumerate(SAMPLE_FIELDS)}
CONFIG = RuntimeConfig()


def _identifier(**overrides) -> OnlineIdentifier:
    """What Runtime._new_simulator builds in identified mode."""
    return OnlineIdentifier(
        load_rcam(), window_s=CONFIG.identification_window_s, rate_hz=CONFIG.sim_rate_hz, **overrides
    )


def _updates(
    rows: np.ndarray, ident: OnlineIdentifier | None = None, screens: list | None = None, samples: list | None = None
) -> list:
    """(t, result) of the server's periodic update over a recording; between updates the server's
    screen() every identification_screen_period_s (at real time), whose alarms go to `screens` as
    the time of the last sample screened; `samples` gets (t, max |z|) of every sample the server's
    per-sample screen (SampleScreen, referenced as Runtime._screen_samples_against does) tests."""
    ident = ident or _identifier()
    sample_screen = SampleScreen(ident.params)
    per = int(round(CONFIG.identification_period_s * CONFIG.sim_rate_hz))
    sub = int(round(CONFIG.identification_screen_period_s * CONFIG.sim_rate_hz))
    out = []
    for k in range(0, rows.shape[0], per):
        for j in range(k, min(k + per, rows.shape[0]), sub):
            if samples is not None and sample_screen._reference is not None:
                z = np.nan_to_num(np.abs(sample_screen.innovations(rows[j : j + sub])), nan=0.0).max(axis=1)
                samples.extend(zip(rows[j : j + sub, COL["t_s"]], z))
            ident.add_many(rows[j : j + sub])
            if ident.screen() is not None and screens is not None:
                screens.append(float(rows[min(j + sub, rows.shape[0]) - 1, COL["t_s"]]))
        try:
            out.append((float(rows[min(k + per, rows.shape[0]) - 1, COL["t_s"]]), ident.update()))
        except ValueError:  # the first blocks: too few yet
            continue
        reference = ident.settled_reference(out[-1][1])
        if reference is None:
            sample_screen.pause()
        else:
            sample_screen.compare_with(*reference)
    return out


def _record(name: str, seed: int, duration_s: float, step: bool = False):
    scenario = load_scenario(name)
    if step:  # the same event without its ramp
        scenario = scenario.model_copy(
            update={"events": [e.model_copy(update={"ramp_s": 0.0}) for e in scenario.events]}
        )
    return scenario, Simulator(scenario, seed=seed, rate_hz=CONFIG.sim_rate_hz).record(duration_s)


def _z_to_new_effective(rec, t_u: float, result, t_settled: float) -> np.ndarray:
    """(estimate - truth_fit) / sigma, the truth's fit over the window's data after t_settled."""
    t = rec.truth[:, COL["t_s"]]
    new = (t > max(t_settled, t_u - result.window_s)) & (t <= t_u)
    return np.array(list(normalised_error(load_rcam(), rec.truth[new], rec.CL[new], rec.CD[new], result).values()))


def test_the_product_defaults_are_the_servers():
    assert CONFIG.identification_period_s == UPDATE_PERIOD_S
    ident = OnlineIdentifier(load_rcam())
    assert (ident.window_s, ident.per_block) == (CONFIG.identification_window_s, _identifier().per_block)
    assert ident.detection is not None


def _block(rng, d: int, P: int) -> ProcessStats:
    """Statistics of one random block (rows H, y, scale s)."""
    H, y, s = rng.normal(size=(3, d, P)), rng.normal(size=(3, d)), rng.uniform(0.5, 2.0, 3)
    w = 1 / s
    return ProcessStats(
        HtH=np.einsum("b,bip,bjq->ijpq", w, H, H),
        Hty=np.einsum("b,bip,bj->ijp", w, H, y),
        yy=np.einsum("b,bi,bj->ij", w, y, y),
        n=3,
        sum_log_s=float(np.log(s).sum()),
    )


def _sum(blocks: list[ProcessStats]) -> ProcessStats:
    return ProcessStats(
        sum(b.HtH for b in blocks),
        sum(b.Hty for b in blocks),
        sum(b.yy for b in blocks),
        sum(b.n for b in blocks),
        sum(b.sum_log_s for b in blocks),
    )


def test_split_bayes_factor_is_the_difference_of_closed_form_evidences():
    """log B(tau) = log p(before) + log p(after) - log p(window), each gaussian_posterior's evidence
    (literature 1.3) at the same precisions: two processes, a held coefficient, 6 candidates."""
    rng = np.random.default_rng(1)
    P, S = 4, [np.array([[2.0, 0.3], [0.3, 0.5]]), np.array([[1.5, 0.0], [0.0, 0.7]])]
    m0, L0, free = rng.normal(size=P), np.diag([0.5, 2.0, 1.0, 3.0]), np.array([True, True, False, True])
    blocks = [[_block(rng, 2, P) for _ in range(12)] for _ in S]  # [process][block]
    cuts = range(3, 9)

    def evidence(part):
        return gaussian_posterior(part, S, m0, L0, free)[2]

    expected = [
        evidence([_sum(b[:k]) for b in blocks])
        + evidence([_sum(b[k:]) for b in blocks])
        - evidence([_sum(b) for b in blocks])
        for k in cuts
    ]
    window = [(_sum(b).HtH, _sum(b).Hty) for b in blocks]
    after = [(np.stack([_sum(b[k:]).HtH for k in cuts]), np.stack([_sum(b[k:]).Hty for k in cuts])) for b in blocks]
    np.testing.assert_allclose(split_log_bayes_factors(window, after, S, m0, L0, free), expected, rtol=1e-9)


def test_sequential_test_alarms_where_the_cusum_of_the_innovations_crosses_its_threshold():
    """InnovationMonitor on one process with known rows: innovations z = (y - H c) / sd with sd the
    predictive one (noise s / S + H C H^T); a bias of 3 sd from block 10 on gives CUSUM increments
    of 3 - k = 2 per block, so h = 10 is crossed at the 5th biased block (2 x 5 = 10 is not above
    it: the 6th), and Page's change time is the end of block 9; unbiased noise of 0.5 sd never alarms."""
    test = SequentialTest(drift=1.0, threshold=10.0)
    monitor = InnovationMonitor(test)
    theta, cov, noise = np.array([0.5, 2.0]), np.diag([0.0, 0.0]), np.array([4.0])
    monitor.compare_with(theta, cov, theta, cov, (noise, noise, noise))
    t = 0.05 * np.arange(1, 31)
    H = np.tile(np.array([[[1.0, 0.1]]]), (30, 1, 1))
    sd = np.sqrt(noise[0])
    z = np.where(np.arange(30) >= 10, 3.0, 0.5 * np.cos(np.arange(30) * np.pi))
    y = (H @ theta) + sd * z[:, None]
    rows = (y, H, np.ones(30))
    monitor.push(t[:10], (tuple(x[:10] for x in rows),) * 3)
    assert monitor.alarm is None
    monitor.push(t[10:], (tuple(x[10:] for x in rows),) * 3)
    assert monitor.alarm is not None
    assert monitor.alarm.t_s == pytest.approx(t[15]) and monitor.alarm.onset_t_s == pytest.approx(t[9])
    assert monitor.alarm.model == "force"


def test_marginal_bayes_factor_and_restart_quantile():
    flat = np.zeros(10)
    assert locate_change(flat, 0.9) == (pytest.approx(0.0), 8)  # B = 1 everywhere: mean 1, 90 % at the 9th
    peak = np.full(10, -50.0)
    peak[3] = 20.0
    marginal, k = locate_change(peak, 0.9)
    assert k == 3 and marginal == pytest.approx(20.0 - np.log(10), abs=1e-9)


@pytest.fixture(scope="module")
def icing_step():
    return _record("icing", 0, 35.0, step=True)


@pytest.mark.slow
def test_step_is_detected_within_1_s_and_estimate_reaches_the_new_aircraft_within_3_s(icing_step):
    scenario, rec = icing_step
    at = scenario.events[0].at_s
    screens: list[float] = []
    samples: list[tuple[float, float]] = []
    updates = _updates(rec.sensors, screens=screens, samples=samples)
    before = next(r for t, r in reversed(updates) if t <= at)
    detected = next((t, r) for t, r in updates if r.change_t_s is not None)
    t_det, r_det = detected
    print(
        f"icing step at {at:g} s: sequential alarm at {screens}, detected at {t_det:.2f} s (change placed at "
        f"{r_det.change_t_s:.2f} s), window {before.window_s:.1f} -> {r_det.window_s:.2f} s, CLa sigma "
        f"{before.c_sigma[4]:.3f} -> {r_det.c_sigma[4]:.3f}"
    )
    # the sequential test flags the step at the first screen after the first block that holds it,
    # the Bayes-factor test confirms it at the next update
    block_s = _identifier().per_block / CONFIG.sim_rate_hz
    assert len(screens) == 1 and 0.0 < screens[0] - at <= block_s + CONFIG.identification_screen_period_s + 1e-9
    # the per-sample screen (the frame's `identification adapting` before any block is complete): the
    # first sample after the step, at many times its threshold
    first_z = next((t, z) for t, z in samples if z > SampleTest().threshold)
    print(f"per-sample screen: |z| = {first_z[1]:.1f} at {first_z[0]:.2f} s")
    assert 0.0 < first_z[0] - at <= 1.5 / CONFIG.sim_rate_hz and first_z[1] > 1.5 * SampleTest().threshold
    assert 0.0 < t_det - at <= 1.0
    assert abs(r_det.change_t_s - at) <= 0.1
    assert r_det.adapting and r_det.window_s < 1.0
    # the widened posterior of fewer data: both polars restart from the carried prior (CarriedPrior),
    # wider than before the change and narrower than a restart from the aircraft prior (measured: drag
    # 1.9-2.0x and lift 7-10x before, 0.2-0.5x an aircraft-prior restart's)
    broad = dict(_updates(rec.sensors, _identifier(carry=None)))[t_det]
    print(
        f"sigma after / before the step {np.round(r_det.c_sigma / before.c_sigma, 2)}, "
        f"after / an aircraft-prior restart {np.round(r_det.c_sigma / broad.c_sigma, 2)}"
    )
    assert np.all(r_det.c_sigma > 1.5 * before.c_sigma) and np.all(r_det.c_sigma < 0.8 * broad.c_sigma)
    reached = next(t for t, r in updates if t > at and np.all(np.abs(_z_to_new_effective(rec, t, r, at)) < 2.0))
    r = dict(updates)[reached]
    print(f"within 2 sigma of the new effective coefficients {reached - at:.1f} s after the step")
    assert reached - at <= 3.0
    assert before.c[3] - r.c[3] > 3 * r.c_sigma[3]  # and it is not the stale estimate
    # adapting until settled: window back to MIN_WINDOW_S and the estimate steady within its sigma
    settled = next(t for t, r in updates if t > t_det and not r.adapting)
    print(f"settled {settled - at:.1f} s after the step")
    assert all(r.adapting for t, r in updates if t_det <= t < settled)
    # measured 11.5 s: the carried drag posterior is narrower than a restart's, so the estimate's
    # drift as the alpha excursions grow (and one update's structure widening at 7.5 s) exceed its
    # 1-sigma for longer (a restart from the aircraft prior settled after 9.5 s)
    assert at + MIN_WINDOW_S <= settled <= at + 2.5 * MIN_WINDOW_S
    assert all(not r.adapting and r.change_t_s == r_det.change_t_s for t, r in updates if t >= settled)


def _ramp_reach(name: str, seed: int):
    scenario, rec = _record(name, seed, 40.0)
    ev = next(e for e in scenario.events if e.kind == "aero_scale")
    end = ev.at_s + ev.ramp_s
    screens: list[float] = []
    updates = _updates(rec.sensors, screens=screens)
    first = next(t for t, r in updates if r.change_t_s is not None)
    reached = next(t for t, r in updates if t >= end and np.all(np.abs(_z_to_new_effective(rec, t, r, end)) < 2.0))
    print(
        f"{name} seed {seed}: ramp {ev.at_s:g}-{end:g} s: sequential alarm at {screens[0]:.2f} s, change "
        f"confirmed at {first:.1f} s, within 2 sigma of the new effective coefficients {reached - end:.1f} s "
        "after the ramp ended"
    )
    return ev.at_s, screens[0], first, reached - end


@pytest.mark.slow
@pytest.mark.parametrize("name, seed", [("icing", 0), ("icing", 5), ("icing_stall", 1)])
def test_a_ramp_is_flagged_within_1_s_and_the_estimate_reaches_the_new_aircraft_within_3_s_of_its_end(name, seed):
    start, alarm, first, after_end = _ramp_reach(name, seed)
    assert start < alarm <= start + 1.0
    assert alarm < first <= start + 2.0
    assert after_end <= 3.0


HIGH_SPEED_ALPHA_RAD = 0.01  # the alpha of the high-speed red limit (about 0.6 deg at 200 kt)
RAMP_SEEDS = (0, 1, 2, 3, 4, 5)


def _drag_after_the_ramp(seed: int) -> list[tuple[float, float, float]]:
    """(t - the ramp's end, sigma, z) of CD(alpha) at HIGH_SPEED_ALPHA_RAD for every update in the
    10 s after an icing ramp's end, z = (CD - the truth's fit) / sigma; the fit over the flight from
    1 s after the end on (the iced aircraft)."""
    scenario, rec = _record("icing", seed, 50.0)
    ev = scenario.events[0]
    end = ev.at_s + ev.ramp_s
    t = rec.truth[:, COL["t_s"]]
    iced = t > end + 1.0
    fit = truth_fit(load_rcam(), rec.truth[iced], rec.CL[iced], rec.CD[iced])
    a = HIGH_SPEED_ALPHA_RAD
    out = []
    for t_u, r in _updates(rec.sensors):
        if end < t_u <= end + 10.0:
            w = np.zeros(r.theta.size)
            w[:3] = 1.0, a, a * a
            sigma = float(np.sqrt(w @ r.theta_cov @ w))
            out.append((t_u - end, sigma, float(w @ (r.theta - fit)) / sigma))
    return out


@pytest.fixture(scope="module")
def drag_after_the_ramp() -> list[np.ndarray]:
    with ProcessPoolExecutor(max_workers=os.cpu_count()) as pool:  # the seeds are independent
        return [np.array(u) for u in pool.map(_drag_after_the_ramp, RAMP_SEEDS)]


@pytest.mark.slow
def test_the_drag_posterior_after_a_ramp_is_not_overconfident(drag_after_the_ramp):
    """The window restarted at an icing ramp's end holds 1-3 s of data: its drag at the high-speed
    limit's alpha lies within 2 sigma of the truth's fit in every update of those 3 s (6 seeds).
    Widened in its drag by the short window's own model-structure disagreements (now its lift only,
    core.identification.online._with_drag_weight), 22-33 % of those updates lay beyond (rms z 1.65, up
    to 3.7; the high-speed limit up to 5 kt optimistic while adapting, bench/impairment.py)."""
    z = np.concatenate([u[u[:, 0] <= 3.0, 2] for u in drag_after_the_ramp])
    print(
        f"drag z at alpha {HIGH_SPEED_ALPHA_RAD} rad, 0-3 s after the ramp: rms {np.sqrt(np.mean(z**2)):.2f}, "
        f"max |z| {np.abs(z).max():.2f} over {z.size} updates"
    )
    assert z.size >= 6 * 5 and np.all(np.abs(z) < 2.0)
    assert np.sqrt(np.mean(z**2)) <= 1.0  # calibrated, not just inside


@pytest.mark.slow
def test_the_drag_sigma_does_not_jump_when_the_restarted_window_reaches_min_window(drag_after_the_ramp):
    """When the window restarted at the ramp's end first spans min_window_s (5 s), its drag is
    widened by the smoothed structure disagreements again; they come in over STRUCTURE_SMOOTHING_S
    (the short windows' updates count with no drag disagreement), so the drag sigma grows by at
    most 1.5x from one update to the next over the 10 s after the end (measured at most 1.32x;
    from one update's disagreement it jumped 6.4x, 2.3x and 2.0x in 3 of the 6 seeds, the high-speed
    red limit 5 kt lower for a second in bench/impairment.py), and the drag stays within 2 sigma of
    the truth's fit from 3 to 10 s (measured rms z 0.37-0.39, at most 0.74)."""
    ratios = np.concatenate([u[1:, 1] / u[:-1, 1] for u in drag_after_the_ramp])
    z = np.concatenate([u[u[:, 0] > 3.0, 2] for u in drag_after_the_ramp])
    print(
        f"drag sigma, update to update over 0-10 s after the ramp: at most x{ratios.max():.2f}; 3-10 s max |z| {np.abs(z).max():.2f}"
    )
    assert ratios.size >= 6 * 15 and ratios.max() <= 1.5
    assert np.all(np.abs(z) < 2.0)


@pytest.fixture(scope="module")
def nominal_60s():
    return _record("nominal", 0, 60.0)[1]


@pytest.mark.slow
def test_steady_state_sigma_within_1_5_of_the_plain_30_s_window(nominal_60s):
    adaptive = _updates(nominal_60s.sensors)
    plain = dict(_updates(nominal_60s.sensors, _identifier(detection=None)))
    ratio = max(np.max(r.c_sigma / plain[t].c_sigma) for t, r in adaptive if t >= CONFIG.identification_window_s)
    print(f"steady-state force sigma, adaptive / plain 30 s window: at most {ratio:.3f}")
    assert ratio <= 1.5
    assert all(r.change_t_s is None and not r.adapting for _, r in adaptive)


def _detections(seed: int) -> tuple[list[float], list[float], float]:
    """(changes detected, sequential alarms, the per-sample screen's largest |z|) over one nominal flight."""
    scenario = load_scenario("nominal")
    rec = Simulator(scenario, seed=seed, rate_hz=CONFIG.sim_rate_hz).record(scenario.duration_s)
    screens: list[float] = []
    samples: list[tuple[float, float]] = []
    updates = _updates(rec.sensors, screens=screens, samples=samples)
    changes = sorted({r.change_t_s for _, r in updates if r.change_t_s is not None})
    return changes, screens, max(z for _, z in samples)


@pytest.mark.slow
def test_no_false_detection_on_nominal_flight():
    seeds = range(1, 6)  # 5 x 120 s: 10 minutes of nominal flight
    with ProcessPoolExecutor(max_workers=min(5, os.cpu_count() or 1)) as pool:
        found = dict(zip(seeds, pool.map(_detections, seeds)))
    print("(detections, sequential alarms, per-sample max |z|) on nominal flight per seed:", found)
    assert all(not changes and not alarms for changes, alarms, _ in found.values())
    # the per-sample screen (SampleTest): no sample near its threshold (measured 4.2-4.4)
    assert max(z for *_, z in found.values()) < SampleTest().threshold / 1.5


@pytest.mark.slow
def test_identify_finds_the_ramp_start_and_end_in_an_icing_log(identified_log, capsys):
    out, log = identified_log("icing", 60.0, 0)
    ev = load_scenario("icing").events[0]
    changes = out["change_points_s"]
    print(
        "change points", changes, "segments", [(s["t_start_s"], s["t_end_s"], s["transition"]) for s in out["segments"]]
    )
    assert out["schema"] == "sfe/identify/v1"
    assert min(abs(c - ev.at_s) for c in changes) <= 1.0
    assert min(abs(c - (ev.at_s + ev.ramp_s)) for c in changes) <= 1.0
    assert min(changes) >= ev.at_s - 1.0  # nothing in the nominal part
    first, last = out["segments"][0], out["segments"][-1]
    assert [first["t_start_s"], last["t_end_s"]] == pytest.approx([0.01, 60.0], abs=0.02)
    assert {k: out[k] for k in ("c", "c_sigma", "m", "converged")} == {
        k: last[k] for k in ("c", "c_sigma", "m", "converged")
    }
    # the iced aircraft lifts less: the last segment's CL0 is many sigma below the first one's
    assert first["c"]["CL0"] - last["c"]["CL0"] > 20 * last["c_sigma"]["CL0"]
    assert main(["identify", str(log)]) == 0  # the text report says the same
    text = capsys.readouterr().out
    assert f"changes detected at t = {', '.join(f'{c:.2f}' for c in changes)} s" in text
    assert text.count("segment ") == len(out["segments"]) and "(transition: under" in text
    # the ramp is a run of transitions between the segments of the clean and the iced aircraft
    kinds = [s["transition"] for s in out["segments"]]
    assert not kinds[0] and not kinds[-1] and any(kinds)
    assert all(s["transition"] for s in out["segments"] if ev.at_s < s["t_start_s"] < ev.at_s + ev.ramp_s - 1.0)


def test_identify_refuses_a_log_too_short_in_time(tmp_path, capsys):
    rec = Simulator(load_scenario("nominal"), seed=0).record(0.5)  # 50 rows, 0.49 s
    path = tmp_path / "short.csv"
    write_sensor_log(path, rec.sensors, {"scenario": "nominal"})
    assert main(["identify", str(path)]) == 2
    err = capsys.readouterr().err
    assert "spans 0.49 s" in err and f"at least {MIN_WINDOW_S:g} s" in err


def test_the_carried_prior_adds_to_the_data_as_a_gaussian_prior():
    """with_carried_prior on a posterior without structure widening is the closed-form posterior
    (literature 1.3) under the aircraft prior times the carried one: prior precision Lambda0 + P,
    mean (Lambda0 + P)^-1 (Lambda0 mean0 + P m); CarriedPrior.step carries its groups only, each
    with its inflated covariance plus the scale direction."""
    rng = np.random.default_rng(3)
    P, S = 5, [np.array([[2.0, 0.3], [0.3, 0.5]]), np.array([[1.5, 0.0], [0.0, 0.7]])]
    stats = [_sum([_block(rng, 2, P) for _ in range(8)]) for _ in S]
    m0, L0 = rng.normal(size=P), np.diag([0.5, 2.0, 1.0, 3.0, 0.2])
    theta, cov, _ = gaussian_posterior(stats, S, m0, L0)
    carry = CarriedPrior(groups=(CarriedGroup((0, 1, 2), 2.0),), scale_sigma=0.3)
    before_c, before_cov = rng.normal(size=P), np.diag(rng.uniform(0.01, 0.1, P))
    mean, precision = carry.step(before_c, before_cov)
    d = before_c[:3]
    np.testing.assert_allclose(np.linalg.inv(precision[:3, :3]), 4.0 * before_cov[:3, :3] + 0.09 * np.outer(d, d))
    assert np.all(precision[3:] == 0.0) and np.all(precision[:, 3:] == 0.0)
    got_theta, got_cov = with_carried_prior(theta, cov, m0, L0, (mean, precision))
    L = L0 + precision
    want_theta, want_cov, _ = gaussian_posterior(stats, S, np.linalg.solve(L, L0 @ m0 + precision @ mean), L)
    np.testing.assert_allclose(got_theta, want_theta, rtol=1e-8)
    np.testing.assert_allclose(got_cov, want_cov, rtol=1e-8)


DRAG_SIGMA_SEEDS = (0, 1, 2, 3, 4, 5)


def _drag_sigmas(seed: int) -> list[tuple[float, np.ndarray, bool]]:
    """(t, sigma of CD0 CDa CDa2, adapting) of every update from 21 s on, 100 s of the icing step."""
    _, rec = _record("icing", seed, 100.0, step=True)
    return [(t, r.c_sigma[:3].copy(), r.adapting) for t, r in _updates(rec.sensors) if t >= 21.0]


@pytest.fixture(scope="module")
def drag_sigma_updates() -> dict[int, list]:
    with ProcessPoolExecutor(max_workers=os.cpu_count()) as pool:  # the seeds are independent
        return dict(zip(DRAG_SIGMA_SEEDS, pool.map(_drag_sigmas, DRAG_SIGMA_SEEDS)))


@pytest.mark.slow
@pytest.mark.parametrize("seed", DRAG_SIGMA_SEEDS)
def test_the_drag_sigma_moves_without_one_update_jumps_after_an_icing_step(seed, drag_sigma_updates):
    """Two sources of one-update jumps of the drag posterior, both removed:

    * core.identification.online.carried_prior_weight: the prior carried across a restart fades out
      over the second window after it. Dropped at once when the restarted window spanned window_s,
      the drag polar's sigma doubled in one update 30 s after the step (per-update ratio 1.87-1.99
      in seeds 1-3; the high-speed red limit 5 kt lower for 4 s); faded, at most 6-8 % from 30 s on.
    * STRUCTURE_SMOOTHING_S: the model-structure disagreements of the last 2 s of updates are
      averaged before their positive part widens the posterior. From one update alone, CD0's sigma
      (the drag at the high-speed limit's alpha near 0) rose by up to 2.58x in one update between
      settled updates in the first 10 s after the step (seeds 0-5: 2.58, 1.13, 1.06, 1.42, 1.51,
      1.06); averaged, by at most 1.17x. CDa and CDa2 still double in one update of seed 0 (26 s, a
      disagreement 15x their variance), which the averaging does not hide."""
    updates = drag_sigma_updates[seed]
    settled = [(a, b) for a, b in zip(updates, updates[1:]) if not a[2] and not b[2]]
    level = max(b[1][0] / a[1][0] for a, b in settled)
    late = np.array([b[1] / a[1] for a, b in zip(updates, updates[1:]) if a[0] >= 30.0])
    assert not any(u[2] for u in updates if u[0] >= 30.0)
    print(f"seed {seed}: CD0 sigma ratio between settled updates {level:.3f}, from 30 s on {late.max(axis=0).round(3)}")
    assert level <= 1.25
    assert late.max() <= 1.15
