"""Display server (issue 5): identified mode, the exact re-solve without a database, the control
token off loopback, graceful shutdown, and the rule that a failing computation never replaces a
good envelope."""

from __future__ import annotations

import math
import signal
import time

import numpy as np
import pytest
from test_server_api import low_edge, next_frame, running_server, trim_low_edge_kt

from core.atmosphere import tas_to_ias_kt
from core.condition import AircraftCondition
from core.estimator.air_data import AIRSPEED_SUSPECT
from core.estimator.envelope_manager import EnvelopeManager, EnvelopeRequest, envelope_problem
from core.estimator.estimate import coefficient_scales
from core.rcam.envelope import DEFAULT_GAMMA, DEFAULT_V, maneuvering_envelope
from core.rcam.parameters import load_rcam
from core.rcam.vgamma import vgamma_model
from server.security import resolve_token


def test_token_required_off_loopback_and_graceful_sigterm(tmp_path):
    """Bound to 0.0.0.0 without a token: one is generated and printed; control endpoints answer
    401 without it or with a wrong one, read-only endpoints stay open. SIGTERM stops cleanly."""
    with running_server(
        "--mode",
        "oracle",
        "--no-exact",
        host="0.0.0.0",
        wait_ok=False,
        env={"SFE_DB": str(tmp_path / "none.npz"), "SFE_TOKEN": ""},
    ) as s:
        line = [ln for ln in s.stdout.splitlines() if "control token" in ln]
        assert line, s.stdout
        token = line[0].rsplit(" ", 1)[-1]
        assert len(token) >= 24
        assert s.http.post("/api/reset").status_code == 401
        r = s.http.post(
            "/api/inject",
            json={"kind": "alpha_max", "alpha_max_deg": 8.0},
            headers={"Authorization": "Bearer " + "x" * len(token)},
        )
        assert r.status_code == 401
        assert s.http.get("/api/limits").status_code == 200 and s.http.get("/api/health").status_code == 200
        r = s.http.post("/api/reset", headers={"Authorization": f"Bearer {token}"})
        assert r.status_code == 200
        assert s.http.get("/api/health").json()["token_required"] is True
    # uvicorn finishes the shutdown, then re-raises the signal it caught (exit by SIGTERM)
    assert s.exit_code in (0, -signal.SIGTERM), s.stderr[-2000:]
    assert "runtime stopped" in s.stderr and "Application shutdown complete" in s.stderr


def test_resolve_token_rules(monkeypatch):
    monkeypatch.delenv("SFE_TOKEN", raising=False)
    assert resolve_token("127.0.0.1", None) == (None, False)
    assert resolve_token("::1", None) == (None, False)
    token, generated = resolve_token("0.0.0.0", None)
    assert generated and len(token) >= 24
    assert resolve_token("127.0.0.1", "given") == ("given", False)
    monkeypatch.setenv("SFE_TOKEN", "from-env")
    assert resolve_token("192.168.1.5", None) == ("from-env", False)


def test_coefficient_scales_recover_icing_factors():
    c0 = load_rcam().c
    model = vgamma_model(load_rcam(), AircraftCondition(lift_scale=0.8, drag_scale=1.2))
    assert coefficient_scales(model.c, c0, model.alpha_min, model.alpha_max) == pytest.approx((0.8, 1.2))


def test_failing_computations_never_replace_a_good_envelope():
    """A database that starts returning NaN values or an empty safe set (or raises) leaves the last
    good envelope on display and records why."""
    params = load_rcam()
    good = maneuvering_envelope(vgamma_model(params), DEFAULT_V, DEFAULT_GAMMA)
    assert envelope_problem(good) is None

    class Database:
        V, gamma = DEFAULT_V, DEFAULT_GAMMA

        def __init__(self):
            self.answer = good

        def interpolate(self, condition, phi=0.0, sigma=None, rho=None):
            if isinstance(self.answer, Exception):
                raise self.answer
            return self.answer

    db = Database()
    mgr = EnvelopeManager(db, exact=False)

    def request(lift):
        cond = AircraftCondition(lift_scale=lift)
        return EnvelopeRequest(
            model=vgamma_model(params, cond), condition=cond, phi=0.0, beta=0.0, sigma=None, altitude_m=0.0
        )

    mgr.update(request(1.0), now=0.0)
    assert mgr.shown.envelope is good and mgr.shown.source == "database"
    nan = good.__class__(**{**good.__dict__, "forward_value": np.full_like(good.forward_value, np.nan)})
    empty = good.__class__(**{**good.__dict__, "safe": np.zeros_like(good.safe)})
    for lift, bad, reason in ((0.95, nan, "NaN"), (0.9, empty, "empty"), (0.85, RuntimeError("disk"), "disk")):
        db.answer = bad
        mgr.update(request(lift), now=1.0)
        assert mgr.shown.envelope is good
        assert reason in mgr.problems["database"]
        assert mgr.shown.matched_wall == 0.0  # and its age keeps growing


@pytest.mark.slow
def test_identified_mode_tracks_icing_within_the_identification_window(tmp_path):
    """Identified mode, exact re-solves only (no database). Identification fits the reduced model to
    the 6-DOF truth, whose lift includes the tail, so its nominal trim edge is not Table 1's; what
    must hold is the move: after icing + alpha_max 8 deg, once the 30 s window holds only iced data
    (5x real time: 6 s wall), the identified CL0 and CLa are about 0.8 of their earlier values and the
    low-speed amber edge has risen by the ratio the trim envelope predicts (L8: 53.3 -> 69.5 m/s)."""
    nominal_edge = trim_low_edge_kt(
        AircraftCondition(), {"state": {"altitude_ft": 0, "gamma_deg": 0, "phi_deg": 0, "beta_deg": 0}}
    )
    ice8 = AircraftCondition(lift_scale=0.8, drag_scale=1.2, alpha_max_rad=math.radians(8.0))
    iced_edge = trim_low_edge_kt(ice8, {"state": {"altitude_ft": 0, "gamma_deg": 0, "phi_deg": 0, "beta_deg": 0}})
    with running_server(
        "--mode", "identified", "--speed", "5", wait_ok=False, env={"SFE_DB": str(tmp_path / "none.npz")}
    ) as s:
        with s.stream() as ws:
            frame, _ = next_frame(  # the exact envelope's edge (a coarse one may be ok before it)
                ws,
                lambda f: (
                    f["source"] == "identified"
                    and f["status"] == "ok"
                    and f["envelope_source"] == "exact"
                    and abs(f["state"]["gamma_deg"]) < 1.0
                ),
                120.0,
            )
            assert frame["status_reasons"] == []
            a0 = low_edge(frame["speed_tape"]["amber"])
            c0 = frame["coefficients"]
            r = s.post("/api/inject", {"kind": "aero_scale", "lift": 0.8, "drag": 1.2})
            assert s.post("/api/inject", {"kind": "alpha_max", "alpha_max_deg": 8.0}).status_code == 200
            t_inject = r.json()["t_s"]
            t0 = time.monotonic()
            frame, _ = next_frame(
                ws,
                lambda f: (
                    f["t_s"] > t_inject + 32.0
                    and f["status"] == "ok"
                    and f["envelope_source"] == "exact"
                    and abs(f["state"]["gamma_deg"]) < 1.0
                ),
                40.0,
            )
            c1 = frame["coefficients"]
            assert c1["CL0"] / c0["CL0"] == pytest.approx(0.8, abs=0.05)
            assert c1["CLa"] / c0["CLa"] == pytest.approx(0.8, abs=0.08)
            a1 = low_edge(frame["speed_tape"]["amber"])
            assert a1 / a0 == pytest.approx(iced_edge / nominal_edge, rel=0.03)
            assert frame["speed_tape"]["red"] and frame["vs_tape"]["amber"]
            print(
                f"identified: amber low edge {a0:.1f} -> {a1:.1f} kt (ratio {a1 / a0:.3f}, trim envelope "
                f"predicts {iced_edge / nominal_edge:.3f}), {time.monotonic() - t0:.1f} s wall after the POST"
            )


def adapting(frame: dict) -> bool:
    """The frame names `identification adapting` (held past the hysteresis it reads "... (held X s)")."""
    return any(r.startswith("identification adapting") for r in frame["status_reasons"])


@pytest.mark.slow
def test_identified_mode_flags_adapting_within_1s_of_an_icing_step(tmp_path):
    """Issue 15 on the product configuration (`sfe serve --mode identified`, real time, the
    server's own identifier): after a step in lift and drag the stream says `degraded` with the
    reason `identification adapting` within 1 s of simulated time (detection, core.identification.
    change), keeps saying it until the estimate settles, and then the identified CL0 has moved by the
    step (lift 0.8); no `ok` frame comes between the detection and the settled estimate."""
    with running_server("--mode", "identified", wait_ok=False, env={"SFE_DB": str(tmp_path / "none.npz")}) as s:
        with s.stream() as ws:
            frame, _ = next_frame(ws, lambda f: f["source"] == "identified" and f["status"] == "ok", 90.0)
            c0 = frame["coefficients"]["CL0"]
            r = s.post("/api/inject", {"kind": "aero_scale", "lift": 0.8, "drag": 1.2})
            assert r.status_code == 200
            t_inject = r.json()["t_s"]
            flagged, _ = next_frame(ws, adapting, 10.0)
            assert flagged["status"] == "degraded"
            assert flagged["t_s"] - t_inject <= 1.0, f"adapting shown {flagged['t_s'] - t_inject:.2f} s after the step"
            frames = []
            settled, _ = next_frame(ws, lambda f: frames.append(f) or not adapting(f), 30.0)
            assert all(f["status"] != "ok" for f in frames[:-1])
            print(
                f"adapting from {flagged['t_s'] - t_inject:.2f} s to {settled['t_s'] - t_inject:.2f} s after the step"
            )
            # the estimate after the change: CL0 scaled by the step (within the tail-term's share)
            final, _ = next_frame(ws, lambda f: f["t_s"] > settled["t_s"] + 2.0, 10.0)
            assert final["coefficients"]["CL0"] / c0 == pytest.approx(0.8, abs=0.06)


def sensed_minus_truth_kt(frame: dict, bias_mps: float) -> tuple[float, float]:
    """(shown IAS - true IAS, what a TAS bias of bias_mps makes of it at the frame's state)."""
    s, t = frame["state"], frame["truth_state"]
    alt_m = s["altitude_ft"] * 0.3048
    expected = float(tas_to_ias_kt(t["tas_mps"] + bias_mps, alt_m) - tas_to_ias_kt(t["tas_mps"], alt_m))
    return s["ias_kt"] - t["ias_kt"], expected


def test_identified_mode_shows_the_sensed_state_with_the_airspeed_bias(tmp_path):
    """Issue 15, sensed state: `sfe serve --mode identified --scenario airspeed_bias` (airspeed reads
    5 m/s high from t = 20 s). Every frame after the step is degraded, the first one already with the
    air-data monitor's `airspeed suspect`. Before the fault the sensed state (`state`) is the truth
    (`truth_state`) to within the filtered sensor noise; 1 s after it (5 time constants of the
    airspeed filter) the shown IAS is the truth's plus the bias. In oracle mode `state` is the truth and
    `truth_state` null."""
    with running_server(
        "--mode",
        "identified",
        "--scenario",
        "airspeed_bias",
        "--speed",
        "4",
        wait_ok=False,
        env={"SFE_DB": str(tmp_path / "none.npz")},
    ) as s:
        with s.stream() as ws:
            before, _ = next_frame(ws, lambda f: f["truth_state"] is not None and 15.0 < f["t_s"] < 19.5, 60.0)
            around: list[dict] = []
            after, _ = next_frame(ws, lambda f: around.append(f) or f["t_s"] > 21.0, 60.0)
    # the air-data monitor (core/estimator/air_data.py): degraded from the first frame after the step
    faulted = [f for f in around if f["t_s"] > 20.0]
    assert any(r.startswith(AIRSPEED_SUSPECT) for r in faulted[0]["status_reasons"]), faulted[0]
    assert all(f["status"] == "degraded" for f in faulted)
    diff0, _ = sensed_minus_truth_kt(before, 0.0)
    diff1, expected = sensed_minus_truth_kt(after, 5.0)
    print(f"IAS sensed - truth: {diff0:+.2f} kt before the bias, {diff1:+.2f} kt after (expected {expected:.2f})")
    assert abs(diff0) < 0.5
    assert expected > 9.0 and diff1 == pytest.approx(expected, abs=0.5)
    assert after["state"]["altitude_ft"] == pytest.approx(after["truth_state"]["altitude_ft"], abs=5.0)
    assert after["state"]["sensors_held"] == []
    with running_server(
        "--mode",
        "oracle",
        "--scenario",
        "airspeed_bias",
        "--speed",
        "4",
        "--no-exact",
        wait_ok=False,
        env={"SFE_DB": str(tmp_path / "none.npz")},
    ) as s:
        with s.stream() as ws:
            oracle, _ = next_frame(ws, lambda f: f["t_s"] > 21.0, 60.0)
    assert oracle["truth_state"] is None and oracle["source"] == "oracle"


# -- issue 15: the bench's goals on the product configuration (bench/impairment.py, the same code)
BENCH_CASES = ("icing_step", "icing_ramp", "stabilizer_-8", "airspeed_bias")


@pytest.fixture(scope="module")
def impairment_runs(tmp_path_factory):
    """The bench's measures of BENCH_CASES: each flown by an oracle and an identified `sfe serve`
    with the server's defaults and seed, at the bench's 2x speed, exact solves only (no database)."""
    import os
    from concurrent.futures import ThreadPoolExecutor

    from bench.impairment import CASES, Series, Server, inline_scenario, measure

    cases = [c for c in CASES if c.name in BENCH_CASES]
    old = os.environ.get("SFE_DB")
    os.environ["SFE_DB"] = str(tmp_path_factory.mktemp("db") / "none.npz")
    flown: dict[str, dict[str, Series]] = {c.name: {} for c in cases}

    def fly_all(mode: str) -> None:
        server = Server(mode, 2.0)
        try:
            for case in cases:
                scenario, _, t_end = inline_scenario(case, 30.0)
                flown[case.name][mode] = Series.of(server.fly(scenario, t_end + 30.0))
        finally:
            server.stop()

    try:
        # the two servers fly side by side (one per core): the measures are on each one's sim time
        with ThreadPoolExecutor(2) as pool:
            for done in [pool.submit(fly_all, mode) for mode in ("oracle", "identified")]:
                done.result()
    finally:
        if old is None:
            os.environ.pop("SFE_DB")
        else:
            os.environ["SFE_DB"] = old
    out = {}
    for case in cases:
        _, t_event, t_end = inline_scenario(case, 30.0)
        out[case.name] = measure(flown[case.name]["identified"], flown[case.name]["oracle"], t_event, t_end)
    print(
        {
            k: {m: v[m] for m in ("detect", "within_after_end", "optimistic_s", "optimistic_fp_s")}
            for k, v in out.items()
        }
    )
    return out


@pytest.mark.slow
def test_icing_is_flagged_within_1_s_and_no_ok_frame_is_optimistic(impairment_runs):
    """Detection (`identification adapting`) within 1 s of an icing step and of the start of a 10 s
    icing ramp, and no `ok` frame whose envelope allows a speed 5 kt or a flight path 1 deg beyond
    the reference (bench/impairment.py's definitions) from the detection on; before it, at most the
    frames until the first block holding the step has been screened (0.05 s of data plus one
    screen period, 0.1 s at 2x: one frame, 0.08 s, in a CI run that detected the step 0.24 s after
    it; the goal of none is not met there, issue 15)."""
    for name in ("icing_step", "icing_ramp"):
        m = impairment_runs[name]
        assert 0.0 <= m["detect"] <= 1.0, (name, m["detect"])
        assert m["optimistic_after_detect_s"] == 0.0, (name, m)
        assert m["optimistic_s"] + m["optimistic_fp_s"] <= m["detect"], (name, m)


@pytest.mark.slow
def test_an_airspeed_bias_is_flagged_at_once_and_the_limits_stay_within_3_kt(impairment_runs):
    """A +5 m/s airspeed bias (bench/impairment.py airspeed_bias): the air-data monitor flags it in
    its first frame (`airspeed suspect`), sizes it against the inertial airspeed, and the limits,
    looked up at the corrected airspeed and placed against the reading, stay within 3 kt of the
    reference within 3 s (measured 0.0 s, every frame, at 1x; before the sizing the biased dynamic
    pressure biased the identified model: 22.7-22.8 s), with no optimistic frame."""
    m = impairment_runs["airspeed_bias"]
    assert 0.0 <= m["detect"] <= 0.1 and 0.0 <= m["degraded"] <= 0.1, m
    assert m["within_after_end"] <= 3.0 and m["within_share"] == 1.0, m
    assert m["optimistic_s"] == 0.0 and m["optimistic_fp_s"] == 0.0, m


@pytest.mark.slow
def test_no_ok_frame_is_optimistic_on_the_flight_path_after_a_stabilizer_ramp(impairment_runs):
    assert impairment_runs["stabilizer_-8"]["optimistic_fp_s"] == 0.0


@pytest.mark.slow
def test_no_ok_frame_is_optimistic_on_speed_after_a_stabilizer_ramp(impairment_runs):
    """The frame is degraded ('envelope re-solving for a new configuration') from the first frame whose
    stabilizer differs from the shown envelope's until an envelope for it is shown."""
    m = impairment_runs["stabilizer_-8"]
    assert m["optimistic_s"] == 0.0 and 0.0 <= m["degraded"] <= 0.2, m


@pytest.mark.slow
def test_red_limits_within_3_kt_of_the_reference_after_a_step_and_a_stabilizer_ramp(impairment_runs):
    """The stabilizer ramp: within 3 kt of the reference for good 3 s after its end at the latest
    (measured -0.1-0.2 s, bench/impairment.py). The icing step: from 3 s after it on, at least 95 %
    of the frames within 3 kt (measured 98-100 %: at 1x in three bench runs 100 %, within 3 kt for
    good from 2.3-2.6 s; 3.6 s in one run of this test at 2x, where each update's and solve's wall
    time counts twice)."""
    stabilizer = impairment_runs["stabilizer_-8"]
    assert stabilizer["within_after_end"] <= 3.0, stabilizer
    step = impairment_runs["icing_step"]
    print(
        f"icing step: within 3 kt from {step['within_after_end']:.1f} s after it, {step['within_share']:.0%} of frames"
    )
    assert step["within_share"] >= 0.95, step


@pytest.mark.slow
def test_red_limits_mostly_within_3_kt_of_the_reference_after_an_icing_ramp(impairment_runs):
    """From 3 s after the icing ramp's end on, the red limits are within 3 kt of the reference in at
    least 80 % of the frames (measured 100 % in three bench runs at 1x, within 3 kt for good from
    2.1-2.4 s after the end; at this test's 2x the identification updates every 1 s of simulated
    time and the goal of every frame from 3 s on is not asserted)."""
    m = impairment_runs["icing_ramp"]
    print(
        f"icing ramp: within 3 kt from {m['within_after_end']:.1f} s after its end, {m['within_share']:.0%} of frames"
    )
    assert m["within_share"] >= 0.8, m
