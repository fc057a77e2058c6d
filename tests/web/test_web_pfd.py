"""Browser PFD (issue 6; seed 000 Sec. 3, Fig. 7) driven through Playwright on Debian's chromium
against the real `sfe serve` started on a free loopback port.

The page keeps the frame it last rendered in `window.__pfd.lastFrame` and its value -> pixel
mappings in `window.PFDScales`. The mappings are first checked against the tape specifications
(+-40 kt speed window, VSI +-6000 fpm with breaks at 1000 and 2000 fpm, bank arc), then the
rendered band rectangles and bank arcs are compared, in screen pixels, with the same mapping
applied in Python to the frame's own numbers.

One module on purpose: every check shares one `sfe serve` and one chromium (module-scoped
fixtures); a module per instrument would start each of them once per module.
"""

from __future__ import annotations

import json
import math
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx
import pytest
from playwright.sync_api import sync_playwright

pytestmark = pytest.mark.browser

REPO = Path(__file__).resolve().parents[2]
WEB = REPO / "web"
ARTIFACTS = Path(__file__).resolve().parents[1] / "artifacts"
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-quic",
]
VIEWPORT = {"width": 1180, "height": 1000}
PIXEL_TOL = 2.0
STALE_S = 1.0  # the page's staleness limit (issue 6)
ENVELOPE_WAIT_S = 30.0  # time allowed for the server to recompute an envelope after an event
FIRST_ENVELOPE_S = 90.0  # first envelope after start-up (cold numba caches on a loaded machine)
SERVER_START_S = 90.0
RENDER_WINDOW_FRAMES = 125  # streamed frames the per-frame handling cost is measured over


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class SfeServer:
    """`sfe serve` in its own process group, so that tests can stop, freeze and restart it.

    Oracle mode (coefficients from the simulated truth, labelled "oracle" in every frame): these
    tests are about the display, so an injected event must reach the envelope within seconds
    instead of waiting for the identification to converge."""

    def __init__(self, port: int, *extra_args: str):
        self.port, self.extra_args = port, extra_args
        self.viewer_port = free_port()  # the 3-D viewer started beside it (linked from the panel)
        self.url = f"http://127.0.0.1:{port}"
        self.proc: subprocess.Popen | None = None
        self.log = tempfile.TemporaryFile()  # a file, not a pipe: a full pipe would block the server

    def start(self) -> None:
        self.proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "server.cli",
                "serve",
                "--host",
                "127.0.0.1",
                "--port",
                str(self.port),
                "--mode",
                "oracle",
                "--no-db-build",
                "--viewer-port",
                str(self.viewer_port),
                *self.extra_args,
            ],
            cwd=REPO,
            start_new_session=True,
            stdout=self.log,
            stderr=subprocess.STDOUT,
        )
        deadline = time.monotonic() + SERVER_START_S
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                self.log.seek(0)
                raise RuntimeError(
                    f"sfe serve exited with {self.proc.returncode}: {self.log.read().decode(errors='replace')[-2000:]}"
                )
            try:
                if httpx.get(f"{self.url}/api/health", timeout=1.0).status_code == 200:
                    return
            except httpx.HTTPError:
                pass
            time.sleep(0.2)
        self.kill()
        raise RuntimeError(f"sfe serve did not answer /api/health within {SERVER_START_S} s")

    def signal(self, sig: int) -> None:
        os.killpg(self.proc.pid, sig)

    def kill(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.signal(signal.SIGKILL)
            self.proc.wait(timeout=10)

    def post(self, path: str, body: dict | None = None) -> dict:
        r = httpx.post(f"{self.url}{path}", json=body, timeout=30.0)
        assert r.status_code == 200, f"POST {path} {body}: {r.status_code} {r.text}"
        return r.json()


@pytest.fixture(scope="module")
def server():
    srv = SfeServer(free_port())
    srv.start()
    yield srv
    srv.kill()
    srv.log.close()


@pytest.fixture(scope="module")
def browser():
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield b
        b.close()


@pytest.fixture
def page(browser, server):
    server.post("/api/reset")
    pg = browser.new_page(viewport=VIEWPORT)
    errors: list[str] = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.goto(server.url + "/")
    pg.wait_for_function("window.__pfd && window.__pfd.connected && window.__pfd.frames > 5", timeout=15000)
    wait_frame(
        pg,
        "f.status !== 'failed' && f.envelope_age_s === 0 && f.scenario.events_applied.length === 0",
        timeout_s=FIRST_ENVELOPE_S,
    )
    yield pg
    pg.close()
    assert not errors, f"page errors: {errors}"


# ------------------------------------------------------------------ geometry read back from the page
SNAPSHOT_JS = """() => {
  const S = window.PFDScales, svg = document.getElementById('pfd'), m = svg.getScreenCTM();
  const rendered = (e) => { for (let x = e; x && x !== svg; x = x.parentNode)
                              if (getComputedStyle(x).display === 'none') return false; return true; };
  const toClient = (p) => ({x: m.a * p.x + m.c * p.y + m.e, y: m.b * p.x + m.d * p.y + m.f});
  const rects = (sel) => Array.from(document.querySelectorAll(sel)).map((e) => {
    const r = e.getBoundingClientRect();
    return {index: Number(e.dataset.index), shown: rendered(e), top: r.top, bottom: r.bottom}; });
  const arcs = Array.from(document.querySelectorAll('#bank-red .bank-arc')).map((g) => {
    const p = g.querySelector('path.barber-red'), has = p.hasAttribute('d');
    return {side: Number(g.dataset.side), shown: rendered(p),
            start: has ? toClient(p.getPointAtLength(0)) : null,
            end: has ? toClient(p.getPointAtLength(p.getTotalLength())) : null}; });
  const flags = {};
  for (const id of ['flag-env', 'flag-spd', 'flag-vs', 'caution-env'])
    flags[id] = rendered(document.getElementById(id));
  return {frame: window.__pfd.lastFrame, ctm: {d: m.d, f: m.f, a: m.a, e: m.e},
          speed: S.SPEED, vs: S.VS, bank: S.BANK, flags,
          bandsShown: window.__pfd.bandsShown, link: document.getElementById('link-status').textContent,
          ias: document.getElementById('ias-readout').textContent,
          speedAmber: rects('#speed-bands rect.amber'), speedRed: rects('#speed-bands rect.barber-red'),
          vsAmber: rects('#vs-bands rect.amber'), vsRed: rects('#vs-bands rect.barber-red'), arcs};
}"""


def snapshot(pg) -> dict:
    return pg.evaluate(SNAPSHOT_JS)


def speed_y(snap: dict, v_kt: float) -> float:
    sp, ias = snap["speed"], snap["frame"]["state"]["ias_kt"]
    return sp["yCenter"] - (v_kt - ias) * sp["halfHeight"] / sp["halfRangeKt"]


def vs_y(snap: dict, vs_fpm: float) -> float:
    vs = snap["vs"]
    f, p = vs["breaksFpm"], vs["breaksPx"]
    a = min(abs(vs_fpm), f[-1])
    off = next(p[i - 1] + (a - f[i - 1]) / (f[i] - f[i - 1]) * (p[i] - p[i - 1]) for i in range(1, len(f)) if a <= f[i])
    return vs["yCenter"] - math.copysign(off, vs_fpm)


def clamp(band, lo, hi):
    b0 = -math.inf if band[0] is None else band[0]
    b1 = math.inf if band[1] is None else band[1]
    if b1 <= lo or b0 >= hi or b1 <= b0:
        return None
    return max(b0, lo), min(b1, hi)


def check_bands(snap: dict, bands: list, elements: list, to_y, window) -> int:
    """Band i of the frame must be drawn by element i at the mapped position; returns how many."""
    ctm = snap["ctm"]
    by_index = {e["index"]: e for e in elements}
    assert len(by_index) >= len(bands)
    drawn = 0
    for i, e in by_index.items():
        c = clamp(bands[i], *window) if i < len(bands) else None
        assert e["shown"] == (c is not None), f"band {i} {bands[i] if i < len(bands) else None}: shown={e['shown']}"
        if c is None:
            continue
        top, bottom = ctm["d"] * to_y(snap, c[1]) + ctm["f"], ctm["d"] * to_y(snap, c[0]) + ctm["f"]
        assert abs(e["top"] - top) <= PIXEL_TOL and abs(e["bottom"] - bottom) <= PIXEL_TOL, (
            f"band {i} {bands[i]}: drawn {e['top']:.1f}..{e['bottom']:.1f} px, expected {top:.1f}..{bottom:.1f}"
        )
        drawn += 1
    return drawn


def check_frame_rendering(snap: dict) -> int:
    f = snap["frame"]
    ias = f["state"]["ias_kt"]
    win = (ias - snap["speed"]["halfRangeKt"], ias + snap["speed"]["halfRangeKt"])
    vs_win = (-snap["vs"]["breaksFpm"][-1], snap["vs"]["breaksFpm"][-1])
    drawn = check_bands(snap, f["speed_tape"]["amber"], snap["speedAmber"], speed_y, win)
    drawn += check_bands(snap, f["speed_tape"]["red"], snap["speedRed"], speed_y, win)
    drawn += check_bands(snap, f["vs_tape"]["amber"], snap["vsAmber"], vs_y, vs_win)
    drawn += check_bands(snap, f["vs_tape"]["red"], snap["vsRed"], vs_y, vs_win)
    bank, phi_max = snap["bank"], abs(f["bank"]["phi_max_deg"])
    ctm = snap["ctm"]
    for arc in snap["arcs"]:
        assert arc["shown"] == (phi_max < bank["scaleEndDeg"])
        if not arc["shown"]:
            continue
        for key, phi in (("start", phi_max), ("end", bank["scaleEndDeg"])):
            a = math.radians(arc["side"] * phi)
            x = ctm["a"] * (bank["cx"] - bank["radius"] * math.sin(a)) + ctm["e"]
            y = ctm["d"] * (bank["cy"] - bank["radius"] * math.cos(a)) + ctm["f"]
            assert math.hypot(arc[key]["x"] - x, arc[key]["y"] - y) <= PIXEL_TOL, (key, arc, x, y)
        drawn += 1
    return drawn


def wait_frame(pg, predicate_js: str, arg=None, timeout_s: float = ENVELOPE_WAIT_S) -> None:
    """Wait until the frame the page last rendered, `f`, satisfies the predicate (`arg` is `a`)."""
    pg.wait_for_function(
        f"(a) => {{ const f = window.__pfd.lastFrame; return f !== null && ({predicate_js}); }}",
        arg=arg,
        timeout=timeout_s * 1000,
        polling=100,
    )


def inject_and_wait(pg, server, event: dict) -> None:
    """Inject one event and wait for a frame whose envelope was computed for it (the event listed
    as applied, the envelope current: envelope_age_s == 0, sim time past the injection)."""
    t_inject = server.post("/api/inject", event)["t_s"]
    wait_frame(
        pg,
        "f.scenario.events_applied.some((e) => e.kind === a.kind) && f.envelope_age_s === 0 && f.t_s > a.t + 0.2",
        arg={"kind": event["kind"], "t": t_inject},
    )


def min_speed_kt(frame: dict) -> float:
    """Lowest speed the tape allows: the top of the highest band lying below the current IAS."""
    ias = frame["state"]["ias_kt"]
    return max(b[1] for kind in ("amber", "red") for b in frame["speed_tape"][kind] if b[1] <= ias)


# ------------------------------------------------------------------ mappings against the tape specs
def test_web_scales_match_tape_specifications(browser):
    pg = browser.new_page()
    pg.set_content("<html><body></body></html>")
    pg.add_script_tag(path=str(WEB / "scales.js"))
    r = pg.evaluate("""() => { const S = PFDScales;
      const vs = [0, 500, 1000, 1500, 2000, 4000, 6000, 9000, -1000, -2000, -6000, -9000];
      return {speed: S.SPEED, vsgeo: S.VS, bank: S.BANK,
              top: S.speedToY(140 + 40, 140), bottom: S.speedToY(140 - 40, 140), centre: S.speedToY(140, 140),
              win: S.speedWindow(140), vs: vs.map((v) => [v, S.vsOffsetPx(v), S.vsToY(v)]),
              b0: S.bankToPoint(0), b30: S.bankToPoint(30), bm45: S.bankToPoint(-45)}; }""")
    pg.close()
    sp = r["speed"]
    # +-40 kt fill the tape exactly; ticks 10 kt, labels 20 kt.
    assert r["centre"] == sp["yCenter"]
    assert r["top"] == pytest.approx(sp["yCenter"] - sp["halfHeight"])
    assert r["bottom"] == pytest.approx(sp["yCenter"] + sp["halfHeight"])
    assert r["win"] == [100, 180] and sp["tickKt"] == 10 and sp["labelKt"] == 20
    # VSI: +-6000 fpm, piecewise linear with breaks at 1000 and 2000 fpm, clamped beyond.
    g = r["vsgeo"]
    assert g["breaksFpm"] == [0, 1000, 2000, 6000]
    off = {v: o for v, o, _ in r["vs"]}
    p1, p2, p6 = g["breaksPx"][1:]
    assert off[0] == 0 and off[1000] == p1 and off[2000] == p2 and off[6000] == p6
    assert off[500] == pytest.approx(p1 / 2) and off[1500] == pytest.approx((p1 + p2) / 2)
    assert off[4000] == pytest.approx((p2 + p6) / 2)
    assert off[9000] == p6 and off[-9000] == -p6 and off[-1000] == -p1 and off[-2000] == -p2
    assert p1 / 1000 > (p2 - p1) / 1000 > (p6 - p2) / 4000 > 0  # finer near zero
    for _v, o, y in r["vs"]:
        assert y == pytest.approx(g["yCenter"] - o)
    # Bank arc: 0 deg at the top, a right bank left of it (sky pointer), radius kept.
    b = r["bank"]
    assert b["ticksDeg"] == [10, 20, 30, 45, 60] and b["scaleEndDeg"] == 60
    assert (r["b0"]["x"], r["b0"]["y"]) == pytest.approx((b["cx"], b["cy"] - b["radius"]))
    for p, phi in ((r["b30"], 30.0), (r["bm45"], -45.0)):
        assert math.hypot(p["x"] - b["cx"], p["y"] - b["cy"]) == pytest.approx(b["radius"])
        assert math.degrees(math.atan2(b["cx"] - p["x"], b["cy"] - p["y"])) == pytest.approx(phi)


# ------------------------------------------------------------------ against the live server
def test_web_page_connects_and_bands_match_frame(page):
    snap = snapshot(page)
    f = snap["frame"]
    assert f["schema"] == "sfe/limits/v1"
    assert snap["link"] == "LINK"
    assert f["status"] != "failed" and snap["bandsShown"]
    assert not any(snap["flags"][k] for k in ("flag-env", "flag-spd", "flag-vs"))
    drawn = check_frame_rendering(snap)
    assert drawn >= 2, f"nominal frame draws almost nothing: {f['speed_tape']} {f['vs_tape']} {f['bank']}"
    assert int(snap["ias"]) == math.floor(f["state"]["ias_kt"] + 0.5)  # JS Math.round


def test_web_icing_moves_bands(page, server):
    """Seed 000 Sec. 4.1: lift -20 %, drag +20 % raises the lowest speed on the tape."""
    before = snapshot(page)
    check_frame_rendering(before)
    inject_and_wait(page, server, {"kind": "aero_scale", "lift": 0.8, "drag": 1.2})
    page.wait_for_timeout(1500)
    after = snapshot(page)
    assert check_frame_rendering(after) >= 2
    f0, f1 = before["frame"], after["frame"]
    # Stall speed scales with 1/sqrt(CL): +11.8 % at lift x0.8; demand at least half of it.
    v_min0, v_min1 = min_speed_kt(f0), min_speed_kt(f1)
    assert v_min1 > v_min0 * (1 + 0.5 * (1 / math.sqrt(0.8) - 1)), (v_min0, v_min1)
    # Less lift, less load factor: the red bank arcs start at a smaller bank angle.
    assert f1["bank"]["phi_max_deg"] < f0["bank"]["phi_max_deg"] - 2.0
    # And on screen: the bank arcs' start points moved by more than the pixel tolerance.
    moved = [
        math.hypot(a["start"]["x"] - b["start"]["x"], a["start"]["y"] - b["start"]["y"])
        for a, b in zip(before["arcs"], after["arcs"])
        if a["shown"] and b["shown"]
    ]
    assert moved and min(moved) > PIXEL_TOL, moved


def test_web_panel_lists_scenarios_and_drives_the_server(page, server):
    """Side panel: the scenario list is GET /api/scenarios; its buttons start a scenario, inject
    an event and reset; the coefficient table and envelope source follow the frames."""
    body = httpx.get(f"{server.url}/api/scenarios", timeout=5.0).json()
    server_names = sorted(s["name"] for s in body["scenarios"])
    listed = sorted(page.eval_on_selector_all("#scenario-list button", "bs => bs.map((b) => b.dataset.scenario)"))
    assert listed == server_names
    # another aircraft's scenarios are listed disabled (this server would refuse them)
    disabled = sorted(
        page.eval_on_selector_all("#scenario-list button:disabled", "bs => bs.map((b) => b.dataset.scenario)")
    )
    assert disabled == sorted(s["name"] for s in body["scenarios"] if not s["flyable"]) and disabled
    page.click("#scenario-list button[data-scenario='icing']")
    wait_frame(page, "f.scenario.name === 'icing'")
    page.click("#inject-stab")
    wait_frame(page, "f.scenario.events_applied.some((e) => e.kind === 'stabilizer' && e.i_h_deg === -6)")
    page.click("#reset")
    wait_frame(page, "f.scenario.name === 'nominal' && f.scenario.events_applied.length === 0")
    page.wait_for_timeout(400)  # the panel refreshes at 5 Hz
    panel = page.evaluate("""() => ({frame: window.__pfd.lastFrame,
        rows: Array.from(document.querySelectorAll('#coef-table tbody tr')).map((r) => Array.from(r.cells).map((c) => c.textContent)),
        source: document.getElementById('env-source-panel').textContent})""")
    coefs = panel["frame"]["coefficients"]
    assert sorted(r[0] for r in panel["rows"]) == sorted(k for k in coefs if k != "sigma")
    for name, value, sigma in panel["rows"]:
        assert float(value) == pytest.approx(coefs[name], rel=2e-3, abs=1e-9)
        assert float(sigma) == pytest.approx(coefs["sigma"][name], rel=2e-3, abs=1e-9)
    assert panel["source"].startswith("oracle")


def test_web_panel_links_the_3d_viewer_the_server_started(page, server):
    """Issue 8: `sfe serve` starts the viser viewer beside it and the panel links to it."""
    page.wait_for_selector("#viewer-link:not([hidden])", timeout=30000)
    href = page.get_attribute("#viewer-link", "href")
    assert href == httpx.get(f"{server.url}/api/health", timeout=5.0).json()["viewer_url"]
    assert href == f"http://127.0.0.1:{server.viewer_port}/"
    viewer_page = httpx.get(href, timeout=10.0, trust_env=False)
    assert viewer_page.status_code == 200 and "<html" in viewer_page.text.lower()


def test_web_failure_flag_when_server_reports_failed(page, server):
    server.post("/api/inject", {"kind": "thrust_limit", "max_fraction": 0.05})
    wait_frame(page, "f.status === 'failed'")
    page.wait_for_timeout(200)
    snap = snapshot(page)
    assert snap["frame"]["status"] == "failed"
    assert all(snap["flags"][k] for k in ("flag-env", "flag-spd", "flag-vs"))
    assert not snap["bandsShown"]
    assert not any(e["shown"] for k in ("speedAmber", "speedRed", "vsAmber", "vsRed") for e in snap[k])
    assert not any(a["shown"] for a in snap["arcs"])
    server.post("/api/reset")
    wait_frame(page, "f.status !== 'failed'")
    page.wait_for_timeout(200)
    assert not snapshot(page)["flags"]["flag-env"]


def test_web_degraded_status_shows_amber_caution_and_keeps_bands(browser, server):
    """`degraded` frames: bands stay, the amber ENV DEGRADED caution shows. The real stream is
    relayed through Playwright's WebSocket route with only `status` rewritten, because the server
    reports `degraded` only transiently (envelope older than 1 s after an event)."""
    server.post("/api/reset")
    pg = browser.new_page(viewport=VIEWPORT)

    def relay(ws):
        upstream = ws.connect_to_server()

        def degrade(message):
            frame = json.loads(message)
            if frame["status"] == "ok":
                frame["status"] = "degraded"
            ws.send(json.dumps(frame))

        upstream.on_message(degrade)

    pg.route_web_socket("**/ws/pfd", relay)
    pg.goto(server.url + "/")
    wait_frame(pg, "f.status === 'degraded'")
    pg.wait_for_timeout(300)
    snap = snapshot(pg)
    pg.close()
    assert snap["flags"]["caution-env"] and not snap["flags"]["flag-env"] and snap["bandsShown"]
    assert check_frame_rendering(snap) >= 2


def test_web_ias_readout_shows_the_sensed_biased_airspeed(browser):
    """Issue 15, sensed state: an identified-mode server flying `airspeed_bias` (airspeed reads
    5 m/s high from t = 20 s). The IAS readout is the sensed speed, about 9 kt above the truth.
    The page keeps only the fields it reads (web/frame.js), so the stream is relayed through
    Playwright's WebSocket route and the truth read from the relayed frame of the same `t_s`. Its
    own server, since the module's flies oracle mode."""
    srv = SfeServer(free_port(), "--mode", "identified", "--scenario", "airspeed_bias", "--speed", "4", "--no-viewer")
    srv.start()
    relayed: dict[float, dict] = {}

    def relay(ws):
        upstream = ws.connect_to_server()

        def record(message):
            frame = json.loads(message)
            relayed[frame["t_s"]] = frame
            ws.send(message)

        upstream.on_message(record)

    try:
        pg = browser.new_page(viewport=VIEWPORT)
        errors: list[str] = []
        pg.on("pageerror", lambda e: errors.append(str(e)))
        pg.route_web_socket("**/ws/pfd", relay)
        pg.goto(srv.url + "/")
        wait_frame(pg, "f.t_s > 21.5", timeout_s=FIRST_ENVELOPE_S)
        snap = snapshot(pg)
        pg.close()
    finally:
        srv.kill()
        srv.log.close()
    assert not errors, f"page errors: {errors}"
    frame = relayed[snap["frame"]["t_s"]]
    state, truth = frame["state"], frame["truth_state"]
    assert int(snap["ias"]) == math.floor(state["ias_kt"] + 0.5)  # the sensed IAS is shown
    assert state["ias_kt"] - truth["ias_kt"] == pytest.approx(9.3, abs=0.6)
    assert int(snap["ias"]) != math.floor(truth["ias_kt"] + 0.5)


# ------------------------------------------------------------------ layout, fed frames through render
# The label rules of web/instruments/tape.js: a tape label is written only where it is whole, i.e.
# its tick lies at least LABEL_HALF_PX inside the tape's ends and LABEL_HALF_PX beyond the readout
# box's edge.
LABEL_HALF_PX, READOUT_HALF_PX = 11, 18

# Renders each frame of a list through window.__pfd.render and measures, in the same task (so no
# streamed frame comes between), what the layout tests check. Every flag is shown for the
# measurement (display forced, restored afterwards), so that where a flag would be drawn is measured
# against the labels drawn with it.
LAYOUT_JS = """(frames) => {
  const S = window.PFDScales, svg = document.getElementById('pfd'), m = svg.getScreenCTM();
  const rendered = (e) => { for (let x = e; x && x !== svg; x = x.parentNode)
                              if (getComputedStyle(x).display === 'none') return false; return true; };
  const box = (e) => { const r = e.getBoundingClientRect();
                       return {left: r.left, right: r.right, top: r.top, bottom: r.bottom}; };
  const texts = (sel) => Array.from(document.querySelectorAll(sel))
      .filter((t) => t.textContent !== '' && rendered(t))
      .map((t) => ({text: t.textContent, box: box(t), tick: (({e, f}) => ({e, f}))(t.parentNode.getScreenCTM()), inFlag: !!t.closest('.flag')}));
  const flags = Array.from(document.querySelectorAll('.flag'));
  const out = frames.map((f) => {
    window.__pfd.render(f);
    const before = flags.map((g) => g.getAttribute('display'));
    flags.forEach((g) => g.setAttribute('display', 'inline'));
    const ptr = document.getElementById('bank-pointer'), tip = ptr.getPointAtLength(0);
    const pc = ptr.getScreenCTM();
    const r = {
      pointer: {x: pc.a * tip.x + pc.c * tip.y + pc.e, y: pc.b * tip.x + pc.d * tip.y + pc.f},
      flags: flags.map((g) => ({id: g.id, box: box(g.querySelector('rect'))})),
      alt: texts('#alt-tape .tape-label').map((t) => ({text: t.text, box: t.box, y: t.tick.f})),
      speed: texts('#speed-tape .tape-label').map((t) => ({text: t.text, box: t.box, y: t.tick.f})),
      heading: texts('#heading-tape .heading-label').map((t) => ({text: t.text, box: t.box, x: t.tick.e})),
      ladder: texts('#pitch-ladder text'),
      labels: texts('#pfd text'),
      windows: Object.fromEntries(['alt-tape', 'speed-tape', 'heading-tape'].map(
          (id) => [id, box(document.querySelector('#' + id + ' > rect'))])),
      ai: (({x, y, width, height}) => ({left: m.a * x.baseVal.value + m.e, right: m.a * (x.baseVal.value + width.baseVal.value) + m.e,
                                       top: m.d * y.baseVal.value + m.f, bottom: m.d * (y.baseVal.value + height.baseVal.value) + m.f}))(
          document.querySelector('#ai-clip rect')),
      readouts: Object.fromEntries(['alt-readout', 'ias-readout'].map(
          (id) => [id, box(document.getElementById(id).previousSibling)])),
      text: Object.fromEntries(['fma-speed', 'fma-vertical', 'fma-lateral', 'fma-envelope', 'fma-status',
          'env-source', 'selected-alt', 'mach-readout', 'vs-readout', 'baro-setting'].map(
          (id) => [id, document.getElementById(id).textContent])),
      vsReadout: box(document.getElementById('vs-readout')),
      vsOutline: box(document.querySelector('#vs-tape > path')),
    };
    flags.forEach((g, i) => g.setAttribute('display', before[i]));
    r.groundShown = rendered(document.getElementById('flag-ground'));
    return r;
  });
  return {ctm: {a: m.a, d: m.d, e: m.e, f: m.f}, alt: S.ALT, hdg: S.HDG, bank: S.BANK, results: out};
}"""


def layout(pg, frames: list[dict]) -> dict:
    return pg.evaluate(LAYOUT_JS, frames)


def with_state(base: dict, **changes) -> dict:
    """A copy of a frame with state fields (and `modes` via modes=..) replaced."""
    f = json.loads(json.dumps(base))
    f["modes"].update(changes.pop("modes", {}))
    f["state"].update(changes)
    return f


def overlap(a: dict, b: dict) -> bool:
    return a["left"] < b["right"] and b["left"] < a["right"] and a["top"] < b["bottom"] and b["top"] < a["bottom"]


def inside(a: dict, w: dict, tol: float = 0.5) -> bool:
    return (
        a["left"] >= w["left"] - tol
        and a["right"] <= w["right"] + tol
        and a["top"] >= w["top"] - tol
        and a["bottom"] <= w["bottom"] + tol
    )


@pytest.fixture
def frozen_page(browser, server):
    """The PFD served by the live server, its WebSocket answered by a silent stand-in: no streamed
    frame overwrites what window.__pfd.render draws (a screenshot shows it), and, with no fresh frame,
    the page shows its NO DATA flags. Yields (page, a real frame from GET /api/limits)."""
    server.post("/api/reset")
    base = wait_limits(server, lambda f: f["status"] != "failed")
    pg = browser.new_page(viewport=VIEWPORT)
    errors: list[str] = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.route_web_socket("**/ws/pfd", lambda ws: None)
    pg.goto(server.url + "/")
    pg.wait_for_function("window.__pfd && window.__pfd.connected")
    yield pg, base
    pg.close()
    assert not errors, f"page errors: {errors}"


def wait_limits(server, predicate, timeout_s: float = FIRST_ENVELOPE_S) -> dict:
    deadline = time.monotonic() + timeout_s
    while True:
        r = httpx.get(f"{server.url}/api/limits", timeout=5.0)
        if r.status_code == 200 and predicate(f := r.json()):
            return f
        assert time.monotonic() < deadline, f"no such frame in {timeout_s} s: {r.text[:300]}"
        time.sleep(0.1)


def test_web_bank_pointer_stays_on_the_bank_scale_whatever_the_pitch(frozen_page):
    """Wings level over a pitch sweep from -15 to +15 deg: the pointer's tip stays at the top of the
    bank arc within 2 px (it was drawn in the pitch-shifted horizon: 6 px per deg of pitch); banked,
    it points at the bank on the arc, again whatever the pitch."""
    pg, base = frozen_page
    pitches = [p / 2 for p in range(-30, 31, 3)]
    frames = [with_state(base, phi_deg=phi, theta_deg=th) for phi in (0.0, 25.0, -40.0) for th in pitches]
    r = layout(pg, frames)
    ctm, bank = r["ctm"], r["bank"]
    for f, res in zip(frames, r["results"], strict=True):
        a = math.radians(f["state"]["phi_deg"])
        x = ctm["a"] * (bank["cx"] - (bank["radius"] - 2) * math.sin(a)) + ctm["e"]
        y = ctm["d"] * (bank["cy"] - (bank["radius"] - 2) * math.cos(a)) + ctm["f"]
        tip = res["pointer"]
        assert math.hypot(tip["x"] - x, tip["y"] - y) <= PIXEL_TOL, (
            f["state"]["phi_deg"],
            f["state"]["theta_deg"],
            tip,
            x,
            y,
        )
    level = [res["pointer"]["y"] for f, res in zip(frames, r["results"], strict=True) if f["state"]["phi_deg"] == 0.0]
    assert max(level) - min(level) <= PIXEL_TOL


def expected_alt_labels(alt_ft: float, geo: dict) -> set[str]:
    """The multiples of 200 ft whose label is whole (tape.js): inside the window, clear of the box."""
    px_per_ft = geo["halfHeight"] / geo["halfRangeFt"]
    lo = math.floor((alt_ft - geo["halfRangeFt"]) / geo["labelFt"]) * geo["labelFt"]
    out = set()
    for v in range(int(lo), int(alt_ft + geo["halfRangeFt"]) + geo["labelFt"], geo["labelFt"]):
        d = abs(v - alt_ft) * px_per_ft
        if READOUT_HALF_PX + LABEL_HALF_PX <= d <= geo["halfHeight"] - LABEL_HALF_PX:
            out.add(str(v))
    return out


def test_web_altitude_labels_at_every_altitude_the_flight_reaches(frozen_page):
    """From 1500 ft below the datum (a descent into terrain below sea level, as scenarios allow) to
    4000 ft, every 23 ft: the tape writes every whole label, negative ones included, each at its
    value's position (2 px); none is cut by the tape's ends or reaches under the readout box, and at
    least two are always written."""
    pg, base = frozen_page
    altitudes = [-1500.0 + 23.0 * k for k in range(240)]
    r = layout(pg, [with_state(base, altitude_ft=h) for h in altitudes])
    geo, ctm = r["alt"], r["ctm"]
    negatives = 0
    for h, res in zip(altitudes, r["results"], strict=True):
        labels = res["alt"]
        assert {lb["text"] for lb in labels} == expected_alt_labels(h, geo), h
        assert len(labels) >= 2, h
        for lb in labels:
            want = (
                ctm["d"] * (geo["yCenter"] - (int(lb["text"]) - h) * geo["halfHeight"] / geo["halfRangeFt"]) + ctm["f"]
            )
            assert abs(lb["y"] - want) <= PIXEL_TOL, (h, lb)
            assert inside(lb["box"], res["windows"]["alt-tape"]), (h, lb)
            assert not overlap(lb["box"], res["readouts"]["alt-readout"]), (h, lb)
        negatives += any(lb["text"].startswith("-") for lb in labels)
    assert negatives > 50


def test_web_flags_never_hide_labels_and_nothing_is_clipped(frozen_page):
    """Every flag (all shown at once) against every text drawn beside it (tape and heading labels,
    readouts, the mode row, the pitch ladder) over speeds, altitudes, climbs and descents, headings
    and attitudes: no bounding boxes overlap (a flag's own text aside). Tape and heading labels lie
    wholly inside their windows and clear of the readout boxes, ladder labels inside the attitude
    display."""
    pg, base = frozen_page
    frames = [
        with_state(base, ias_kt=ias, altitude_ft=alt, vs_fpm=vs, heading_deg=hdg, phi_deg=phi, theta_deg=th)
        for ias, alt, vs, hdg, phi, th in [
            (60.0, -480.0, -6500.0, 0.0, 0.0, 20.0),
            (143.0, 3000.0, 2500.0, 359.0, 60.0, -20.0),
            (251.0, 9990.0, 900.0, 181.5, -45.0, 12.5),
            (99.0, 20.0, -1200.0, 92.0, 30.0, -7.0),
            (180.0, 35000.0, 6000.0, 5.0, -60.0, 21.0),
            (140.0, -3000.0, -400.0, 270.0, 10.0, -21.0),
        ]
    ]
    r = layout(pg, frames)
    flag_ids = {"flag-env", "flag-spd", "flag-vs", "flag-att", "flag-ground", "caution-env"}
    for f, res in zip(frames, r["results"], strict=True):
        assert {fl["id"] for fl in res["flags"]} == flag_ids
        others = [t for t in res["labels"] if not t["inFlag"]]
        assert len(others) >= 30  # the labels measured: tapes, heading, readouts, mode row, ladder
        for t in others:
            for fl in res["flags"]:
                assert not overlap(t["box"], fl["box"]), (f["state"], fl["id"], t["text"], t["box"])
        for kind, window in (("alt", "alt-tape"), ("speed", "speed-tape"), ("heading", "heading-tape")):
            assert res[kind], (kind, f["state"])
            for lb in res[kind]:
                assert inside(lb["box"], res["windows"][window]), (kind, lb, f["state"])
        for kind, readout in (("alt", "alt-readout"), ("speed", "ias-readout")):
            assert not any(overlap(lb["box"], res["readouts"][readout]) for lb in res[kind]), (kind, f["state"])
        assert res["ladder"]
        for lb in res["ladder"]:
            assert inside(lb["box"], res["ai"]), (lb, f["state"])


def test_web_heading_tape_mode_row_and_readouts_follow_the_frame(frozen_page):
    """The heading labels (tens of degrees) sit at the frame's heading, wrapping through north; the
    mode row shows the frame's modes, envelope source and status; the selected altitude, Mach and
    the vertical-speed readout (above the tape climbing, below descending) follow it; GROUND
    CONTACT shows exactly while the frame says so."""
    pg, base = frozen_page
    frames = [
        with_state(base, heading_deg=358.0, vs_fpm=1500.0, mach=0.2264),
        with_state(
            base,
            heading_deg=93.3,
            vs_fpm=-2250.0,
            ground_contact=True,
            modes={"speed": "SPD PROT", "vertical": "FPA", "selected_altitude_ft": None},
        ),
        with_state(
            base,
            heading_deg=None,
            vs_fpm=100.0,
            modes={"speed": None, "vertical": None, "lateral": None, "selected_altitude_ft": None},
        ),
    ]
    frames[1]["status"], frames[1]["envelope_source"] = "degraded", "database"
    r = layout(pg, frames)
    hdg, ctm = r["hdg"], r["ctm"]
    for f, res in zip(frames[:2], r["results"][:2], strict=True):
        h = f["state"]["heading_deg"]
        labels = res["heading"]
        assert len(labels) >= 4
        for lb in labels:
            value = 10 * int(lb["text"])
            d = (value - h + 540) % 360 - 180
            assert abs(lb["x"] - (ctm["a"] * (hdg["xCenter"] + d * hdg["pxPerDeg"]) + ctm["e"])) <= PIXEL_TOL, (h, lb)
    assert {"35", "0", "1"} <= {lb["text"] for lb in r["results"][0]["heading"]}
    assert "36" not in {lb["text"] for lb in r["results"][0]["heading"]}
    assert {"8", "9", "10"} <= {lb["text"] for lb in r["results"][1]["heading"]}
    assert r["results"][2]["heading"] == []  # no heading known: no scale
    t0, t1, t2 = (res["text"] for res in r["results"])
    m = base["modes"]
    assert (t0["fma-speed"], t0["fma-vertical"], t0["fma-lateral"]) == (m["speed"], m["vertical"], m["lateral"])
    assert t0["selected-alt"] == str(round(m["selected_altitude_ft"] / 10) * 10)
    assert t0["mach-readout"] == ".226" and t0["baro-setting"] == "STD"
    assert (t1["fma-speed"], t1["fma-vertical"], t1["selected-alt"]) == ("SPD PROT", "FPA", "")
    assert (t1["fma-envelope"], t1["fma-status"]) == ("ENV DB", "ENV DEGRADED")
    assert t0["fma-status"] == {"ok": "ENV OK", "degraded": "ENV DEGRADED"}[base["status"]]
    assert t0["env-source"].startswith(base["source"].upper())
    assert (t2["fma-speed"], t2["fma-vertical"], t2["fma-lateral"]) == ("", "", "")
    v0, v1 = r["results"][0], r["results"][1]
    assert (t0["vs-readout"], t1["vs-readout"], t2["vs-readout"]) == ("1500", "-2250", "")
    assert v0["vsReadout"]["bottom"] <= v0["vsOutline"]["top"] and v1["vsReadout"]["top"] >= v1["vsOutline"]["bottom"]
    assert [res["groundShown"] for res in r["results"]] == [False, True, False]
    ARTIFACTS.mkdir(exist_ok=True)
    pg.evaluate("(f) => window.__pfd.render(f)", frames[1])
    pg.screenshot(path=str(ARTIFACTS / "pfd_layout_flags.png"), full_page=True)


def test_web_mode_row_and_heading_from_the_live_stream(page, server):
    """Fed by the server's frames: the mode row shows the autopilot's modes (nominal: SPD, ALT at
    the selected 3000 ft, ROLL), the heading tape the frame's heading; a descent into the terrain
    (an inline scenario, 14 m above it) ends with the GROUND CONTACT flag from the simulator."""
    wait_frame(page, "f.modes.vertical === 'ALT'")
    live = page.evaluate("""() => ({f: window.__pfd.lastFrame,
        speed: document.getElementById('fma-speed').textContent,
        vertical: document.getElementById('fma-vertical').textContent,
        lateral: document.getElementById('fma-lateral').textContent,
        selected: document.getElementById('selected-alt').textContent,
        labels: Array.from(document.querySelectorAll('#heading-tape .heading-label')).filter((t) => t.textContent)
                  .map((t) => [Number(t.textContent), t.parentNode.getScreenCTM().e]),
        ctm: document.getElementById('pfd').getScreenCTM().e, hdg: window.PFDScales.HDG})""")
    f = live["f"]
    assert (live["speed"], live["vertical"], live["lateral"]) == ("SPD", "ALT", "ROLL")
    assert live["selected"] == "3000" and f["modes"]["selected_altitude_ft"] == pytest.approx(3000.0, abs=0.1)
    assert live["labels"]
    for tens, x in live["labels"]:
        d = (10 * tens - f["state"]["heading_deg"] + 540) % 360 - 180
        assert abs(x - (live["ctm"] + live["hdg"]["xCenter"] + d * live["hdg"]["pxPerDeg"])) <= PIXEL_TOL
    assert not page.evaluate("getComputedStyle(document.getElementById('flag-ground')).display !== 'none'")
    server.post(
        "/api/scenario",
        {
            "scenario": {
                "name": "cfit",
                "duration_s": 60.0,
                "terrain_elevation_m": 900.0,
                "initial": {"tas_mps": 75.0, "altitude_m": 914.4},
                "events": [{"at_s": 0.5, "kind": "pilot", "gamma_deg": -5.0}],
            }
        },
    )
    wait_frame(page, "f.scenario.name === 'cfit' && f.state.ground_contact", timeout_s=30.0)
    page.wait_for_timeout(200)
    assert page.evaluate("getComputedStyle(document.getElementById('flag-ground')).display !== 'none'")
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "pfd_ground_contact.png"), full_page=True)


def test_web_screenshots_nominal_icing_stabilizer(page, server):
    """Screenshots of the nominal, icing (seed 000 Sec. 4.1) and stabilizer-misalignment
    (Sec. 4.2, i_h = -8 deg) states for the closing note, saved in tests/artifacts/."""
    ARTIFACTS.mkdir(exist_ok=True)
    states = [
        ("nominal", None),
        ("icing", {"kind": "aero_scale", "lift": 0.8, "drag": 1.2}),
        ("stabilizer", {"kind": "stabilizer", "i_h_deg": -8.0}),
    ]
    for name, event in states:
        if event is not None:
            server.post("/api/reset")
            wait_frame(
                page, "f.status !== 'failed' && f.envelope_age_s === 0 && f.scenario.events_applied.length === 0"
            )
            inject_and_wait(page, server, event)
        page.wait_for_timeout(1000)
        check_frame_rendering(snapshot(page))
        path = ARTIFACTS / f"pfd_{name}.png"
        page.screenshot(path=str(path), full_page=True)
        assert path.stat().st_size > 10_000


def test_web_render_time_per_frame_under_4ms(page, browser):
    """What one streamed frame costs the page's main thread, judged on CPU time (thread time,
    which pre-emption and host steal do not inflate), over a window of 125 streamed frames (5 s at
    the server's 25 Hz; a count, so a slow host lengthens the window instead of thinning it):
    * per frame: the thread time of each `onmessage` call (JSON parse + DOM update) from a Chromium
      trace, 95th percentile < 4 ms;
    * on average: script + style recalculation + layout per frame (CDP Performance metrics in
      thread ticks) < 4 ms, so the rendering work the browser does after the handler counts too.
    The page's own performance.now() around the same handler is wall time and is printed only."""
    cdp = page.context.new_cdp_session(page)
    cdp.send("Performance.enable", {"timeDomain": "threadTicks"})

    def metrics():
        m = {x["name"]: x["value"] for x in cdp.send("Performance.getMetrics")["metrics"]}
        return m, page.evaluate("window.__pfd.frames")

    page.wait_for_timeout(1000)  # frames past the JIT warm-up before the window
    browser.start_tracing(page=page, categories=["devtools.timeline"])
    m0, f0 = metrics()
    page.wait_for_function(f"window.__pfd.frames >= {f0 + RENDER_WINDOW_FRAMES}", timeout=60000)
    m1, f1 = metrics()
    trace = json.loads(browser.stop_tracing())
    handler_cpu_ms = sorted(
        e["tdur"] / 1e3
        for e in trace["traceEvents"]
        if e.get("name") == "FunctionCall"
        and e["args"]["data"].get("functionName") == "ws.onmessage"
        and e["args"]["data"].get("url", "").endswith("/pfd.js")
    )
    assert len(handler_cpu_ms) >= 0.9 * (f1 - f0), f"{len(handler_cpu_ms)} traced handler calls, {f1 - f0} frames"
    cpu_p50, cpu_p95 = (handler_cpu_ms[int(q * (len(handler_cpu_ms) - 1))] for q in (0.5, 0.95))
    ring = page.evaluate("window.__pfd.renderTimesMs()")  # frame k's time at k % its length
    streamed = sorted(ring[k % len(ring)] for k in range(f0, f1))
    p50, p95, p99 = (streamed[int(q * (len(streamed) - 1))] for q in (0.5, 0.95, 0.99))
    per_frame = {
        k: (m1[k] - m0[k]) / (f1 - f0) * 1e3
        for k in ("ScriptDuration", "RecalcStyleDuration", "LayoutDuration", "TaskDuration")
    }
    render_cpu = per_frame["ScriptDuration"] + per_frame["RecalcStyleDuration"] + per_frame["LayoutDuration"]
    print(
        f"streamed handling: n={len(streamed)} median {p50:.2f} ms, p95 {p95:.2f} ms, p99 {p99:.2f} ms, "
        f"max {streamed[-1]:.2f} ms wall; handler thread time median {cpu_p50:.2f} ms, p95 {cpu_p95:.2f} ms, "
        f"max {handler_cpu_ms[-1]:.2f} ms; CPU per frame over {f1 - f0} frames: "
        + ", ".join(f"{k} {v:.2f} ms" for k, v in per_frame.items())
    )
    assert cpu_p95 < 4.0, f"per-frame handler thread time p95 {cpu_p95:.2f} ms"
    assert render_cpu < 4.0, f"script + style + layout {render_cpu:.2f} ms per frame"


@pytest.mark.slow
def test_web_no_heap_or_dom_growth_over_30s(page, server):
    """JS heap (after forced GC, CDP Runtime.getHeapUsage) and DOM node / listener counts (CDP
    Memory.getDOMCounters) before and after 30 s of streaming (the suite's 15-minute budget; 60 s
    before, with the same per-frame limit). The page's functions are first run
    5000 times on the current frame, so that V8's tier-up (without this warm-up the heap rises by
    100-170 kB over the first minute, then stays flat) happens before the baseline. The limit of
    50 kB over about 750 frames is < 100 bytes per frame: less than retaining one frame object
    or one string per frame would take. The window's frames are counted on the server's stamps
    (seq and wall_time_s of GET /api/limits at both ends), not on this client's clock."""
    cdp = page.context.new_cdp_session(page)

    def measure():
        cdp.send("HeapProfiler.collectGarbage")
        heap = cdp.send("Runtime.getHeapUsage")["usedSize"]
        dom = cdp.send("Memory.getDOMCounters")
        published = httpx.get(f"{server.url}/api/limits", timeout=5.0).json()
        return heap, dom["nodes"], dom["jsEventListeners"], page.evaluate("window.__pfd.frames"), published

    page.wait_for_timeout(3000)
    page.evaluate("""() => { const text = JSON.stringify(window.__pfd.lastFrame);
        for (let i = 0; i < 5000; i++) { const f = JSON.parse(text); window.__pfd.render(f); window.PFDPanel.update(f); } }""")
    h0, n0, l0, f0, p0 = measure()
    page.wait_for_timeout(30000)
    h1, n1, l1, f1, p1 = measure()
    frames, published = f1 - f0, p1["seq"] - p0["seq"]
    rate_hz = published / (p1["wall_time_s"] - p0["wall_time_s"])  # real time, on the server's own stamps
    print(
        f"heap {h0 / 1e6:.3f} -> {h1 / 1e6:.3f} MB ({(h1 - h0) / max(frames, 1):.1f} B/frame), "
        f"DOM nodes {n0} -> {n1}, listeners {l0} -> {l1}, frames {frames} of {published} published ({rate_hz:.1f} Hz)"
    )
    assert rate_hz >= 20.0, "stream slower than 20 frames/s"
    assert frames >= 0.9 * published, "the page handled too few of the frames published"
    assert n1 <= n0 and l1 <= l0
    assert h1 - h0 < 50_000, f"heap grew {h0} -> {h1} bytes over {frames} frames"


# In the page, on its own clock (the one its staleness limit runs on): the time from the last frame
# the page handled to the first moment it hides the bands, sampled every 10 ms.
STALE_PROBE = """() => { const probe = window.__staleProbe = {framesAt: performance.now(), flaggedAfterMs: null};
    let frames = window.__pfd.frames;
    const poll = setInterval(() => {
        const now = performance.now();
        if (window.__pfd.frames !== frames) { frames = window.__pfd.frames; probe.framesAt = now; }
        else if (!window.__pfd.bandsShown) { probe.flaggedAfterMs = now - probe.framesAt; clearInterval(poll); }
    }, 10); }"""


def test_web_flag_when_stream_stops_and_reconnect_after_restart(page, server):
    """Last in the file: the restarted server starts without an envelope."""
    # Frozen server: the socket stays open but no frame arrives -> flags after 1 s.
    page.wait_for_function("window.__pfd.bandsShown === true", timeout=10000)
    page.evaluate(STALE_PROBE)
    server.signal(signal.SIGSTOP)
    try:
        page.wait_for_function("window.__staleProbe.flaggedAfterMs !== null", timeout=5000)
        flagged_after = page.evaluate("window.__staleProbe.flaggedAfterMs") / 1e3
        print(f"bands hidden {flagged_after:.3f} s after the page's last frame (its own clock)")
        snap = snapshot(page)
        assert snap["flags"]["flag-env"] and snap["flags"]["flag-spd"] and snap["link"] == "NO DATA"
        # the 1 s limit is a real-time requirement, so wall time: the page's, from its last frame
        assert STALE_S - 0.2 <= flagged_after <= STALE_S + 0.6, flagged_after
    finally:
        server.signal(signal.SIGCONT)
    page.wait_for_function("window.__pfd.bandsShown === true", timeout=10000)
    # Killed server: link lost; restarted on the same port: the page reconnects by itself.
    server.kill()
    page.wait_for_function("window.__pfd.connected === false", timeout=5000)
    page.wait_for_timeout(1200)
    snap = snapshot(page)
    assert snap["link"] == "NO LINK" and snap["flags"]["flag-env"] and not snap["bandsShown"]
    frames_before = page.evaluate("window.__pfd.frames")
    server.start()
    page.wait_for_function(
        f"window.__pfd.connected && window.__pfd.frames > {frames_before} + 5", timeout=SERVER_START_S * 1000
    )
    snap = snapshot(page)
    assert snap["link"] == "LINK"  # and the frames counted since the kill come from the new server
    # Until the new server's first envelope the frames say `failed` and the flag stays up.
    assert snap["bandsShown"] == (snap["frame"]["status"] != "failed") != snap["flags"]["flag-env"]
