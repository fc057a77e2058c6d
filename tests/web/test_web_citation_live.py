"""The damaged Citation II live (issue 20): `sfe serve --aircraft citation` flies its truth, streams
its limits, refuses what it does not fly, and the browser PFD shows a tail loss's narrower sideslip
limits where the frame puts them (Debian's chromium through Playwright; screenshots in
tests/artifacts).

One server for the module, as the product starts it (`--no-db-build`: exact solves only, so that
the test does not wait minutes for the background database; `--mode oracle` is what a Citation
server runs anyway), at 4x real time."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest
from playwright.sync_api import sync_playwright

from tests.server.test_server_api import running_server, stamped_rate_hz

pytestmark = pytest.mark.browser

ARTIFACTS = Path(__file__).resolve().parents[1] / "artifacts"
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--no-first-run"]
VIEWPORT = {"width": 1180, "height": 1000}
PIXEL_TOL = 2.0
ENVELOPE_S = 60.0  # first exact sets of a fresh worker (kernel load, or compile on a cold cache)


SPEED = 4.0  # simulated seconds per wall second: the damage estimate's 10 s of data in 2.5 s


@pytest.fixture(scope="module")
def server():
    args = ("--aircraft", "citation", "--scenario", "citation_nominal", "--speed", str(SPEED))
    with running_server(*args, wait_ok=False) as s:
        yield s


def wait_frame(server, predicate, timeout_s: float = ENVELOPE_S) -> dict:
    deadline = time.monotonic() + timeout_s
    while True:
        f = server.limits()
        if predicate(f):
            return f
        assert time.monotonic() < deadline, f"no such frame in {timeout_s} s: {json.dumps(f)[:400]}"
        time.sleep(0.05)


def width(limits: dict, lo: str, hi: str) -> float:
    return limits[hi] - limits[lo]


def test_citation_server_streams_its_own_limits_at_20_hz(server):
    f = wait_frame(
        server, lambda f: f["status"] == "ok" and f["envelope_source"] == "exact" and f["speed_tape"]["amber"]
    )
    assert f["aircraft"] == "citation" and f["instruments"] == ["speed_tape", "pitch", "sideslip", "yaw_rate"]
    assert (f["damage"]["tail_loss_percent"], f["damage"]["source"], f["source"]) == (0.0, "known", "oracle")
    pitch, slip, yaw = f["pitch_limits"], f["sideslip_limits"], f["yaw_rate_limits"]
    assert pitch["theta_min_deg"] < f["state"]["theta_deg"] < pitch["theta_max_deg"]
    assert slip["beta_min_deg"] < f["state"]["beta_deg"] < slip["beta_max_deg"]
    assert yaw["r_min_dps"] < f["state"]["yaw_rate_dps"] < yaw["r_max_dps"]
    # no V-gamma limits: the reduced sets are at fixed airspeed; the speed tape's trim limit only
    assert f["vs_tape"] == {"amber": [], "red": []} and f["bank"]["phi_max_deg"] is None
    assert f["speed_tape"]["red"] == [] and f["speed_tape"]["amber"][0][0] == 0.0
    assert f["speed_tape"]["amber"][0][1] < f["state"]["ias_kt"]
    frames = []
    with server.stream() as ws:
        while len(frames) < 60:
            frames.append(json.loads(ws.recv(timeout=2.0)))
    assert stamped_rate_hz(frames) >= 20.0


def test_citation_server_flies_citation_scenarios_only(server):
    listed = server.http.get("/api/scenarios").json()["scenarios"]
    flyable = {s["name"] for s in listed if s["flyable"]}
    assert flyable == {s["name"] for s in listed if s["aircraft"] == "citation"}
    assert {"citation_nominal", "citation_tail_loss_25", "citation_tail_loss_50", "citation_tail_loss_75"} <= flyable
    before = server.limits()["scenario"]["name"]
    r = server.post("/api/scenario", {"name": "icing"})
    assert r.status_code == 422 and "'rcam' scenarios fly on the RCAM and JSBSim servers" in r.text, r.text
    r = server.post("/api/scenario", {"scenario": {"name": "inline"}})
    assert r.status_code == 422 and "inline scenarios are rcam scenarios" in r.text, r.text
    r = server.post("/api/inject", {"kind": "aero_scale", "lift": 0.8, "drag": 1.2})
    assert r.status_code == 422 and "does not apply to aircraft 'citation'" in r.text, r.text
    assert r.json()["detail"][0]["allowed"] == "one of: pilot, sensor, tail_loss, thrust_limit, turbulence"
    assert server.limits()["scenario"]["name"] == before
    assert server.limits()["damage"]["tail_loss_percent"] == 0.0


SLIP_MARKS_JS = """() => {
  const f = window.__pfd.lastFrame, S = window.PFDScales, svg = document.getElementById('pfd');
  const rendered = (e) => { for (let x = e; x && x !== svg; x = x.parentNode)
                              if (getComputedStyle(x).display === 'none') return false; return true; };
  const map = (e, x, y) => { const c = e.getScreenCTM(); return {x: c.a * x + c.c * y + c.e, y: c.b * x + c.d * y + c.f}; };
  const top = svg.getScreenCTM();
  return {frame: f, marks: Array.from(document.querySelectorAll('#slip-limits .slip-limit')).map((g) => {
    const t = g.querySelector('.slip-tick');
    const a = map(t, t.x1.baseVal.value, t.y1.baseVal.value), b = map(t, t.x2.baseVal.value, t.y2.baseVal.value);
    const value = f.sideslip_limits[g.dataset.bound === 'min' ? 'beta_min_deg' : 'beta_max_deg'];
    const want = value === null ? null : S.slipToPoint(value, f.state.phi_deg);
    return {bound: g.dataset.bound, shown: rendered(t), value, tick: {x: (a.x + b.x) / 2, y: (a.y + b.y) / 2},
            want: want && {x: top.a * want.x + top.e, y: top.d * want.y + top.f}};
  }), rangeDeg: S.SLIP.rangeDeg};
}"""


def test_web_tail_loss_narrows_the_sideslip_limits_on_the_pfd(server):
    """Issue 20: after a 75 % fin loss the frame's sideslip limits narrow (beta-r set of seed 001
    Figs. 25-29) and the PFD marks them on the slip/skid index where the frame says (2 px);
    undamaged they lie beyond the index's +-15 deg and are not marked."""
    server.post("/api/scenario", {"name": "citation_nominal"})
    before = wait_frame(server, lambda f: f["status"] == "ok" and f["damage"]["tail_loss_percent"] == 0.0)
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        page = browser.new_page(viewport=VIEWPORT)
        errors: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(server.url + "/")
        page.wait_for_function("window.__pfd && window.__pfd.lastFrame && window.__pfd.lastFrame.status === 'ok'")
        shown = page.evaluate(SLIP_MARKS_JS)
        assert all(abs(m["value"]) >= shown["rangeDeg"] and not m["shown"] for m in shown["marks"]), shown["marks"]
        page.screenshot(path=str(ARTIFACTS / "pfd_citation_nominal.png"))
        r = server.post("/api/inject", {"kind": "tail_loss", "percent": 75.0})
        assert r.status_code == 200, r.text
        page.wait_for_function(
            "(() => { const f = window.__pfd.lastFrame; return f.damage.tail_loss_percent === 75"
            " && f.status === 'ok' && f.envelope_source === 'exact'; })()",
            timeout=ENVELOPE_S * 1000,
        )
        after = page.evaluate(SLIP_MARKS_JS)
        page.screenshot(path=str(ARTIFACTS / "pfd_citation_tail_loss_75.png"))
        page.close()
        browser.close()
    assert not errors, errors
    lim0, lim1 = before["sideslip_limits"], after["frame"]["sideslip_limits"]
    assert width(lim1, "beta_min_deg", "beta_max_deg") < 0.5 * width(lim0, "beta_min_deg", "beta_max_deg")
    assert lim1["beta_min_deg"] < after["frame"]["state"]["beta_deg"] < lim1["beta_max_deg"]
    assert len(after["marks"]) == 2
    for m in after["marks"]:
        assert m["shown"] and abs(m["value"]) < after["rangeDeg"], m
        assert abs(m["tick"]["x"] - m["want"]["x"]) <= PIXEL_TOL and abs(m["tick"]["y"] - m["want"]["y"]) <= 10, m
    y0, y1 = before["yaw_rate_limits"], after["frame"]["yaw_rate_limits"]
    assert width(y1, "r_min_dps", "r_max_dps") < 0.5 * width(y0, "r_min_dps", "r_max_dps")


def test_a_total_tail_loss_fails_the_envelope_instead_of_showing_another(server):
    """100 % loss: no fin, no tailplane, no trim set at the flown condition (seed 001 eq. 12, N5: the
    paper's envelope is empty). The frame is `failed` with the reason and carries no limits; it
    never shows the 75 % sets it had before as if they were this aircraft's."""
    server.post("/api/scenario", {"name": "citation_nominal"})
    wait_frame(server, lambda f: f["status"] == "ok" and f["damage"]["tail_loss_percent"] == 0.0)
    assert server.post("/api/inject", {"kind": "tail_loss", "percent": 75.0}).status_code == 200
    wait_frame(server, lambda f: f["damage"]["tail_loss_percent"] == 75.0 and f["status"] == "ok")
    assert server.post("/api/inject", {"kind": "tail_loss", "percent": 100.0}).status_code == 200
    f = wait_frame(server, lambda f: f["damage"]["tail_loss_percent"] == 100.0 and f["status"] == "failed")
    assert any(r.startswith("no safe envelope: no longitudinal trim point") for r in f["status_reasons"]), f
    assert f["pitch_limits"] is None and f["sideslip_limits"] is None and f["yaw_rate_limits"] is None
    assert f["speed_tape"] == {"amber": [], "red": []}
    with server.stream() as ws:  # and so every frame from then on
        frames = [json.loads(ws.recv(timeout=2.0)) for _ in range(25)]
    assert all(g["status"] == "failed" and g["sideslip_limits"] is None for g in frames)


def test_the_damage_is_estimated_from_the_data_beside_the_known_one(server):
    """Beyond seed 001 (which assumes the loss known): the loss estimated from the flight data
    (core/citation/damage_estimate.py) is in the frame beside the known one. After a 50 % loss the
    estimate restarts at the change and, from 13 s of data after it, lies within 3 sigma of the
    truth with a sigma under 5 points. Measured on this flight (noise seed 0): 52.6-53.3 +- 1.3-1.4,
    95 % interval 50-55 (once 51-56), the truth on its lower edge (README: its coverage over seeds)."""
    server.post("/api/scenario", {"name": "citation_nominal"})
    f = wait_frame(server, lambda f: f["t_s"] >= 11.0 and f["damage"]["estimated_percent"] is not None)
    d = f["damage"]
    assert d["estimated_interval_percent"][0] <= 0.0 + 1.0 and d["estimated_sigma_percent"] < 5.0, d
    assert server.post("/api/inject", {"kind": "tail_loss", "percent": 50.0}).status_code == 200
    t_loss = server.limits()["t_s"]
    # the window restarts at the change: no estimate of the mixed data
    wait_frame(server, lambda f: f["damage"]["tail_loss_percent"] == 50.0 and f["damage"]["estimated_percent"] is None)
    f = wait_frame(server, lambda f: f["t_s"] >= t_loss + 13.0 and f["damage"]["estimated_percent"] is not None)
    d = f["damage"]
    assert abs(d["estimated_percent"] - 50.0) <= 3.0 * d["estimated_sigma_percent"] < 15.0, d
    assert d["estimated_interval_percent"][0] <= d["estimated_percent"] <= d["estimated_interval_percent"][1]
