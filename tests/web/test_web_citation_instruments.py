"""The Citation's limit instruments on the browser PFD (seed 001: vertical-tail loss, reduced
alpha-theta-q and beta-r safe sets): the pitch-limit indicator on the ladder, the slip/skid index with
its sideslip limits, the yaw-rate indicator with its limits, and the per-aircraft choice of overlays
(`instruments` in the frame), measured in screen pixels in Debian's chromium through Playwright.

No `sfe serve` (no server flies the Citation yet): web/ is served by a static HTTP server in a
thread, the page's WebSocket is answered by Playwright's route (which streams the frames the tests
send: the validity of the limits follows the streamed frame, as in the live page), and the
frames are a real RCAM frame (`sfe limits --json`) with the Citation's fields added. Variants are
drawn with window.__pfd.render and measured in the same task, so no timer comes between.

Expected positions are computed here from the scale constants the page publishes
(window.PFDScales), after those are checked against the documented numbers: pitch 6 px per deg,
slip index 4 px per deg (one 24-px trapezoid width per 6 deg) clipped at +-15 deg, yaw rate 3.6 px
per deg/s clipped at +-25 deg/s.
"""

from __future__ import annotations

import copy
import functools
import http.server
import json
import math
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from playwright.sync_api import sync_playwright

pytestmark = pytest.mark.browser

REPO = Path(__file__).resolve().parents[2]
WEB = REPO / "web"
ARTIFACTS = Path(__file__).resolve().parents[1] / "artifacts"
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--no-first-run"]
VIEWPORT = {"width": 1180, "height": 1000}
PIXEL_TOL = 2.0
STALE_S = 1.0  # the page's staleness limit

CITATION_INSTRUMENTS = ["speed_tape", "pitch", "sideslip", "yaw_rate"]
RCAM_INSTRUMENTS = ["speed_tape", "vs_tape", "bank"]
# Limits like those of a 50 % fin-span loss (the frame contract's example numbers).
TAIL_LOSS_LIMITS = {
    "pitch_limits": {"theta_min_deg": -8.2, "theta_max_deg": 14.9},
    "sideslip_limits": {"beta_min_deg": -6.0, "beta_max_deg": 5.5},
    "yaw_rate_limits": {"r_min_dps": -4.0, "r_max_dps": 3.8},
}


# ------------------------------------------------------------------ fixtures
class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args) -> None:  # the test output is not the place for an access log
        pass


@pytest.fixture(scope="module")
def web_url():
    """web/ over HTTP on a free loopback port (ES modules do not load from file://)."""
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(_QuietHandler, directory=str(WEB)))
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}"
    httpd.shutdown()
    httpd.server_close()
    thread.join(timeout=5)


@pytest.fixture(scope="module")
def rcam_frame() -> dict:
    """A real `limits` object as the server's code writes it (an RCAM frame)."""
    out = subprocess.run(
        [sys.executable, "-m", "server.cli", "limits", "--V-mps", "75", "--gamma-deg", "0", "--json"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    )
    f = json.loads(out.stdout)
    assert f["status"] != "failed" and f["bank"]["phi_max_deg"] < 60 and f["vs_tape"]["red"]
    f["state"]["heading_deg"] = 93.0
    return f


@pytest.fixture(scope="module")
def citation_frame(rcam_frame) -> dict:
    """The RCAM frame with the Citation's fields: its own vertical-speed and bank limits are left in
    on purpose, so that hiding them is the page's doing (they are not listed in `instruments`)."""
    f = copy.deepcopy(rcam_frame)
    f.update(
        aircraft="citation",
        instruments=list(CITATION_INSTRUMENTS),
        damage={"tail_loss_percent": 50.0, "source": "known"},
        **copy.deepcopy(TAIL_LOSS_LIMITS),
    )
    f["state"].update(ias_kt=180.0, theta_deg=4.0, phi_deg=0.0, beta_deg=1.5, yaw_rate_dps=1.2, altitude_ft=12000.0)
    f["speed_tape"] = {"amber": [[0.0, 152.0], [214.0, 400.0]], "red": []}  # trim limits: amber only
    return f


@pytest.fixture(scope="module")
def browser():
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield b
        b.close()


class Pfd:
    """The page with its WebSocket route: stream(frame) sends one frame as the server would."""

    def __init__(self, page):
        self.page = page
        self.routes: list = []

    def stream(self, frame: dict) -> None:
        n = self.page.evaluate("window.__pfd.frames")
        self.routes[-1].send(json.dumps(frame))
        self.page.wait_for_function(f"window.__pfd.frames > {n}", timeout=5000)

    def measure(self, frames: list[dict]) -> dict:
        return self.page.evaluate(MEASURE_JS, frames)


@pytest.fixture
def pfd(browser, web_url):
    page = browser.new_page(viewport=VIEWPORT)
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    # what the panel asks of the server: no token, no viewer, no scenario
    page.route("**/api/health", lambda r: r.fulfill(json={"token_required": False, "viewer_url": None}))
    page.route("**/api/scenarios", lambda r: r.fulfill(json={"scenarios": []}))
    p = Pfd(page)
    page.route_web_socket("**/ws/pfd", p.routes.append)
    page.goto(web_url + "/index.html")
    page.wait_for_function("window.__pfd && window.__pfd.connected", timeout=10000)
    assert p.routes
    yield p
    page.close()
    assert not errors, f"page errors: {errors}"


# ------------------------------------------------------------------ measured in the page
# Per frame: render it, then read back every mark of the new instruments (in screen pixels, through
# each element's own getScreenCTM), the existing limit overlays, and the oriented boxes (four screen
# corners of the local bounding box, strokes included) of the new instruments' parts and of every
# other text, readout box and flag (flags forced visible while measured, as test_web_pfd.py does).
MEASURE_JS = """(frames) => {
  const svg = document.getElementById('pfd'), m = svg.getScreenCTM();
  const rendered = (e) => { for (let x = e; x && x !== svg; x = x.parentNode)
                              if (getComputedStyle(x).display === 'none') return false; return true; };
  const map = (e, x, y) => { const c = e.getScreenCTM(); return {x: c.a * x + c.c * y + c.e, y: c.b * x + c.d * y + c.f}; };
  const quad = (e) => {
    const b = e.getBBox(), sw = e.tagName === 'text' ? 0 : (parseFloat(getComputedStyle(e).strokeWidth) || 0) / 2;
    return [[b.x - sw, b.y - sw], [b.x + b.width + sw, b.y - sw], [b.x + b.width + sw, b.y + b.height + sw],
            [b.x - sw, b.y + b.height + sw]].map(([x, y]) => map(e, x, y)); };
  const ends = (p) => ({shown: rendered(p), start: rendered(p) ? map(p, p.getPointAtLength(0).x, p.getPointAtLength(0).y) : null,
                        end: rendered(p) ? (() => { const q = p.getPointAtLength(p.getTotalLength()); return map(p, q.x, q.y); })() : null});
  const NEW = ['pitch-limits', 'slip-skid', 'yaw-rate'];
  const isNew = (e) => NEW.some((id) => e.closest('#' + id));
  const flags = Array.from(document.querySelectorAll('.flag'));
  const results = frames.map((f) => {
    window.__pfd.render(f);
    const before = flags.map((g) => g.getAttribute('display'));
    flags.forEach((g) => g.setAttribute('display', 'inline'));
    const ladder = document.getElementById('pitch-ladder');
    const pli = Array.from(document.querySelectorAll('#pitch-limits .pli')).map((g) => {
      const bars = Array.from(g.querySelectorAll('.pli-bar'));
      const points = bars.flatMap((bar) => Array.from(bar.getAttribute('d').matchAll(/M ([-\\d.]+) 0 H ([-\\d.]+)/g))
          .flatMap((a) => [Number(a[1]), Number(a[2])]).map((x) => ({dx: x - window.PFDScales.PITCH.cx, screen: map(bar, x, 0)})));
      return {bound: g.dataset.bound, shown: bars.every(rendered), points,
              ladderY: (() => { const t = g.transform.baseVal.consolidate(); return t ? t.matrix.f : null; })()};
    });
    const idx = document.getElementById('slip-index'), ib = idx.getBBox();
    const slipLimits = Array.from(document.querySelectorAll('#slip-limits .slip-limit')).map((g) => {
      const t = g.querySelector('.slip-tick');
      const x1 = t.x1.baseVal.value, y1 = t.y1.baseVal.value, x2 = t.x2.baseVal.value, y2 = t.y2.baseVal.value;
      return {bound: g.dataset.bound, shown: rendered(t), tick: [map(t, x1, y1), map(t, x2, y2)],
              bar: ends(g.querySelector('.slip-red'))}; });
    const ptr = document.getElementById('yaw-rate-pointer'), tip = ptr.getPointAtLength(0);
    const bank = document.getElementById('bank-pointer'), btip = bank.getPointAtLength(0);
    const shownCount = (sel) => Array.from(document.querySelectorAll(sel)).filter(rendered).length;
    const parts = NEW.flatMap((id) => Array.from(document.querySelectorAll('#' + id + ' path, #' + id + ' line, #' + id + ' text')))
        .filter(rendered).map((e) => ({id: NEW.find((id) => e.closest('#' + id)), cls: e.getAttribute('class') || e.tagName, quad: quad(e)}));
    const others = Array.from(document.querySelectorAll('#pfd text')).filter((t) => !isNew(t) && t.textContent !== '' && rendered(t))
        .map((t) => ({what: t.textContent, flag: !!t.closest('.flag'), quad: quad(t)}))
        .concat(['alt-readout', 'ias-readout'].map((id) => ({what: id + ' box', flag: false, quad: quad(document.getElementById(id).previousSibling)})))
        .concat(flags.map((g) => ({what: g.id, flag: true, quad: quad(g.querySelector('rect'))})));
    const r = {
      bandsShown: window.__pfd.bandsShown,
      pli, pliLadder: pli.map((s) => s.ladderY === null ? null : map(ladder, window.PFDScales.PITCH.cx, s.ladderY)),
      slipIndex: {shown: rendered(idx), centre: map(idx, ib.x + ib.width / 2, ib.y + ib.height / 2), width: ib.width},
      slipLimits,
      yaw: {shown: rendered(document.getElementById('yaw-rate')), pointerShown: rendered(ptr), tip: map(ptr, tip.x, tip.y),
            bars: Array.from(document.querySelectorAll('#yaw-rate-red .yaw-limit')).map((g) => ({bound: g.dataset.bound,
                  ...ends(g.querySelector('.yaw-red'))})),
            box: (() => { const b = document.getElementById('yaw-rate').getBoundingClientRect();
                          return {left: b.left, right: b.right, top: b.top, bottom: b.bottom}; })()},
      bankPointer: map(bank, btip.x, btip.y),
      existing: {bankArcs: shownCount('#bank-red .bank-arc path.barber-red'), bankAmber: shownCount('#bank-amber line'),
                 speedBands: shownCount('#speed-bands rect'), vsBands: shownCount('#vs-bands rect'),
                 bankPointerFill: bank.getAttribute('fill')},
      parts, others,
    };
    flags.forEach((g, i) => g.setAttribute('display', before[i]));
    return r;
  });
  const bankScale = document.getElementById('bank-scale').getBoundingClientRect();
  const fma = document.getElementById('fma').getBoundingClientRect();
  const ai = document.querySelector('#ai-clip rect');
  return {ctm: {a: m.a, d: m.d, e: m.e, f: m.f}, S: {PITCH: PFDScales.PITCH, SLIP: PFDScales.SLIP, YAW: PFDScales.YAW,
          BANK: PFDScales.BANK}, bankScaleTop: bankScale.top, fmaBottom: fma.bottom,
          aiTop: m.d * ai.y.baseVal.value + m.f, results};
}"""


# ------------------------------------------------------------------ expected positions (Python)
def rotate(x: float, y: float, phi_deg: float, c: dict) -> tuple[float, float]:
    """(x, y) turned by -phi about the attitude centre, as the horizon turns at bank phi."""
    a = math.radians(-phi_deg)
    dx, dy = x - c["cx"], y - c["cy"]
    return c["cx"] + math.cos(a) * dx - math.sin(a) * dy, c["cy"] + math.sin(a) * dx + math.cos(a) * dy


def screen(r: dict, p: tuple[float, float]) -> tuple[float, float]:
    ctm = r["ctm"]
    return ctm["a"] * p[0] + ctm["e"], ctm["d"] * p[1] + ctm["f"]


def near(point: dict, want: tuple[float, float], tol: float = PIXEL_TOL) -> bool:
    return math.hypot(point["x"] - want[0], point["y"] - want[1]) <= tol


def pitch_point(r: dict, p_deg: float, theta: float, phi: float, dx: float) -> tuple[float, float]:
    P = r["S"]["PITCH"]
    return screen(r, rotate(P["cx"] + dx, P["cy"] - (p_deg - theta) * P["pxPerDeg"], phi, P))


def slip_x_offset(r: dict, beta: float) -> float:
    sl = r["S"]["SLIP"]
    return max(-sl["rangeDeg"], min(sl["rangeDeg"], beta)) * sl["pxPerDeg"]


def slip_point(r: dict, beta: float, phi: float, radius: float | None = None) -> tuple[float, float]:
    B, sl = r["S"]["BANK"], r["S"]["SLIP"]
    rad = sl["radius"] if radius is None else radius
    return screen(r, rotate(B["cx"] + slip_x_offset(r, beta), B["cy"] - rad, phi, B))


def track_offset(r: dict, point: dict, beta: float, phi: float) -> tuple[float, float]:
    """A screen point relative to the slip index's centre at sideslip beta, in the pointer's turned
    frame: (along the index's track, right positive; below it, towards the attitude centre)."""
    want = slip_point(r, beta, phi)
    dx, dy = point["x"] - want[0], point["y"] - want[1]
    a = math.radians(-phi)
    return dx * math.cos(a) + dy * math.sin(a), -dx * math.sin(a) + dy * math.cos(a)


def yaw_x(r: dict, rate: float) -> float:
    y = r["S"]["YAW"]
    return (
        r["ctm"]["a"] * (y["xCenter"] + max(-y["rangeDps"], min(y["rangeDps"], rate)) * y["pxPerDps"]) + r["ctm"]["e"]
    )


def variant(base: dict, limits: dict | None = None, **state) -> dict:
    f = copy.deepcopy(base)
    f["state"].update(state)
    for k, v in (limits or {}).items():
        f[k] = v
    return f


def quads_overlap(a: list[dict], b: list[dict]) -> bool:
    """Separating-axis test of two convex quadrilaterals (screen corners in order)."""
    for quad in (a, b):
        for i in range(4):
            p, q = quad[i], quad[(i + 1) % 4]
            ax, ay = q["y"] - p["y"], p["x"] - q["x"]
            if ax == 0 and ay == 0:
                continue
            pa = [ax * c["x"] + ay * c["y"] for c in a]
            pb = [ax * c["x"] + ay * c["y"] for c in b]
            if max(pa) <= min(pb) or max(pb) <= min(pa):
                return False
    return True


# ------------------------------------------------------------------ the scales
def test_web_citation_scales_match_their_specifications(browser):
    """The new mappings of scales.js in an empty page: the ladder's 6 px per deg turned with the
    horizon, the slip index's 4 px per deg (a 24-px trapezoid per 6 deg) clipped at 15 deg, right
    for beta > 0, the yaw rate's 3.6 px per deg/s clipped at 25 deg/s, right for r > 0."""
    pg = browser.new_page()
    pg.set_content("<html><body></body></html>")
    pg.add_script_tag(path=str(WEB / "scales.js"))
    r = pg.evaluate("""() => { const S = PFDScales;
      return {P: S.PITCH, SL: S.SLIP, Y: S.YAW, B: S.BANK,
              p10: S.pitchToPoint(10, 0, 0), p10t4: S.pitchToPoint(10, 4, 0, 80), p5b90: S.pitchToPoint(5, 0, 90),
              slip: [-20, -15, -6, 0, 3, 6, 15, 22].map((b) => [b, S.slipOffsetPx(b)]),
              slip30: S.slipToPoint(6, 30),
              yaw: [-30, -25, -5, 0, 10, 25, 27].map((v) => [v, S.yawRateToX(v)])}; }""")
    pg.close()
    P, SL, Y, B = r["P"], r["SL"], r["Y"], r["B"]
    assert (P["cx"], P["cy"], P["pxPerDeg"]) == (B["cx"], B["cy"], 6)
    assert (r["p10"]["x"], r["p10"]["y"]) == pytest.approx((P["cx"], P["cy"] - 60))
    assert (r["p10t4"]["x"], r["p10t4"]["y"]) == pytest.approx((P["cx"] + 80, P["cy"] - 36))
    # banked 90 deg right the ladder's "up" points left on the screen (the horizon turns by -phi)
    assert (r["p5b90"]["x"], r["p5b90"]["y"]) == pytest.approx((P["cx"] - 30, P["cy"]))
    assert SL["pxPerDeg"] == 4 and SL["widthPx"] / SL["pxPerDeg"] == 6 and SL["rangeDeg"] == 15
    assert dict(map(tuple, r["slip"])) == pytest.approx(
        {-20: -60, -15: -60, -6: -24, 0: 0, 3: 12, 6: 24, 15: 60, 22: 60}
    )
    a = math.radians(-30)
    want = (
        B["cx"] - math.sin(a) * -SL["radius"] + math.cos(a) * 24,
        B["cy"] + math.cos(a) * -SL["radius"] + math.sin(a) * 24,
    )
    assert (r["slip30"]["x"], r["slip30"]["y"]) == pytest.approx(want)
    assert Y["pxPerDps"] == 3.6 and Y["rangeDps"] == 25
    assert dict(map(tuple, r["yaw"])) == pytest.approx({-30: 290, -25: 290, -5: 362, 0: 380, 10: 416, 25: 470, 27: 470})


# ------------------------------------------------------------------ the Citation's instruments
def test_web_pitch_limit_symbols_sit_on_the_ladder_and_move_with_it(pfd, citation_frame):
    """Both symbols at theta_max / theta_min of the ladder (2 px) beside the wings, over pitches and
    banks; where the limit is outside the ladder's window (the rungs' 125 px) or null, not drawn."""
    pfd.stream(citation_frame)
    attitudes = [(th, phi) for th in (-12.0, -4.0, 0.0, 4.0, 9.5, 16.0) for phi in (0.0, 20.0, -35.0, 60.0)]
    frames = [variant(citation_frame, theta_deg=th, phi_deg=phi) for th, phi in attitudes]
    frames.append(variant(citation_frame, {"pitch_limits": {"theta_min_deg": None, "theta_max_deg": 6.0}}))
    r = pfd.measure(frames)
    window_deg = r["S"]["PITCH"]["ladderHalfPx"] / r["S"]["PITCH"]["pxPerDeg"]
    drawn = 0
    for f, res in zip(frames, r["results"], strict=True):
        assert res["bandsShown"]
        st, lim = f["state"], f["pitch_limits"]
        by_bound = {s["bound"]: (s, at) for s, at in zip(res["pli"], res["pliLadder"], strict=True)}
        for bound, value in (("max", lim["theta_max_deg"]), ("min", lim["theta_min_deg"])):
            sym, ladder_at = by_bound[bound]
            visible = value is not None and abs(value - st["theta_deg"]) <= window_deg
            assert sym["shown"] == visible, (bound, value, st)
            if not visible:
                continue
            drawn += 1
            assert len(sym["points"]) == 4  # a bar each side of the centreline
            for pt in sym["points"]:
                assert 60 <= abs(pt["dx"]) <= 100  # beside the wings of the aircraft symbol
                want = pitch_point(r, value, st["theta_deg"], st["phi_deg"], pt["dx"])
                assert near(pt["screen"], want), (bound, value, st, pt, want)
            # the same point the ladder itself puts at that pitch (its own transform)
            assert near(ladder_at, pitch_point(r, value, st["theta_deg"], st["phi_deg"], 0.0)), (bound, st)
    assert drawn >= 30
    # moving with pitch: 1 deg more pitch moves the symbols 6 px down the screen (wings level)
    a = {s["bound"]: s for s in r["results"][2 * 4]["pli"]}["max"]["points"][0]["screen"]  # theta 0, wings level
    b = {s["bound"]: s for s in r["results"][3 * 4]["pli"]}["max"]["points"][0]["screen"]  # theta 4, wings level
    assert b["y"] - a["y"] == pytest.approx(4 * 6 * r["ctm"]["d"], abs=PIXEL_TOL)


def test_web_slip_index_and_sideslip_limits_on_their_scale(pfd, citation_frame):
    """The trapezoid's centre at the scale's offset for several sideslips (clipped at 15 deg) under
    the bank pointer, turning with the bank only; the red ticks and bars at beta_min / beta_max."""
    pfd.stream(citation_frame)
    cases = [
        (b, phi, th)
        for b in (-18.0, -9.0, -3.0, 0.0, 2.25, 6.0, 13.5, 21.0)
        for phi, th in ((0.0, 4.0), (25.0, -8.0), (-40.0, 15.0))
    ]
    limits = [
        {"beta_min_deg": -9.0, "beta_max_deg": 8.25},
        {"beta_min_deg": -3.75, "beta_max_deg": None},
        {"beta_min_deg": -16.5, "beta_max_deg": 4.5},  # min off the scale: not marked
    ]
    frames = [
        variant(citation_frame, {"sideslip_limits": limits[i % 3]}, beta_deg=b, phi_deg=phi, theta_deg=th)
        for i, (b, phi, th) in enumerate(cases)
    ]
    r = pfd.measure(frames)
    sl = r["S"]["SLIP"]
    marks = 0
    for f, res in zip(frames, r["results"], strict=True):
        st, lim = f["state"], f["sideslip_limits"]
        idx = res["slipIndex"]
        assert idx["shown"] and idx["width"] == pytest.approx(sl["widthPx"])
        assert near(idx["centre"], slip_point(r, st["beta_deg"], st["phi_deg"])), (st, idx)
        # right under the bank pointer, whatever the pitch: the pointer's tip is 21 px further out
        assert near(res["bankPointer"], slip_point(r, 0.0, st["phi_deg"], r["S"]["BANK"]["radius"] - 2))
        for m in res["slipLimits"]:
            value = lim["beta_min_deg" if m["bound"] == "min" else "beta_max_deg"]
            visible = value is not None and abs(value) < sl["rangeDeg"]
            assert m["shown"] == visible, (m["bound"], value)
            if not visible:
                continue
            marks += 1
            for end in m["tick"]:  # the tick stands across the index's track at the bound
                along, _ = track_offset(r, end, value, st["phi_deg"])
                assert abs(along) <= PIXEL_TOL, (m, value, st)
            side = -1 if m["bound"] == "min" else 1
            bar = m["bar"]
            for point, beta in ((bar["start"], value), (bar["end"], side * sl["rangeDeg"])):
                along, below = track_offset(r, point, beta, st["phi_deg"])
                assert abs(along) <= PIXEL_TOL and 0 < below <= 10, (m["bound"], beta, st)  # just under the index
    assert marks >= 30


def test_web_yaw_rate_pointer_and_limit_bars_on_their_scale(pfd, citation_frame):
    """Pointer tip on the scale line at the yaw rate (clipped at 25 deg/s), red bars from each bound
    to the end of the scale; a null or off-scale bound has none; between the mode row and the
    attitude display (so above the bank scale), clear of both."""
    pfd.stream(citation_frame)
    rates = [-32.5, -25.0, -11.25, -2.5, 0.0, 3.0, 9.25, 20.0, 30.0]
    limits = [
        {"r_min_dps": -10.0, "r_max_dps": 9.5},
        {"r_min_dps": None, "r_max_dps": 5.0},
        {"r_min_dps": -18.75, "r_max_dps": 26.25},
    ]
    frames = [variant(citation_frame, {"yaw_rate_limits": limits[i % 3]}, yaw_rate_dps=v) for i, v in enumerate(rates)]
    frames.append(variant(citation_frame, yaw_rate_dps=None))
    r = pfd.measure(frames)
    Y, ctm = r["S"]["YAW"], r["ctm"]
    line_y = ctm["d"] * Y["y"] + ctm["f"]
    bars = 0
    for f, res in zip(frames, r["results"], strict=True):
        rate, lim, yaw = f["state"]["yaw_rate_dps"], f["yaw_rate_limits"], res["yaw"]
        assert yaw["shown"]
        assert yaw["pointerShown"] == (rate is not None)
        if rate is not None:
            assert abs(yaw["tip"]["x"] - yaw_x(r, rate)) <= PIXEL_TOL and abs(yaw["tip"]["y"] - line_y) <= PIXEL_TOL
        for b in yaw["bars"]:
            value = lim["r_min_dps" if b["bound"] == "min" else "r_max_dps"]
            visible = value is not None and abs(value) < Y["rangeDps"]
            assert b["shown"] == visible, (b, value)
            if not visible:
                continue
            bars += 1
            side = -1 if b["bound"] == "min" else 1
            assert abs(b["start"]["x"] - yaw_x(r, value)) <= PIXEL_TOL
            assert abs(b["end"]["x"] - yaw_x(r, side * Y["rangeDps"])) <= PIXEL_TOL
            assert abs(b["start"]["y"] - line_y) <= 4  # on the scale line
        assert r["fmaBottom"] < yaw["box"]["top"] and yaw["box"]["bottom"] <= r["aiTop"] < r["bankScaleTop"], yaw["box"]
    assert bars == 2 + 1 + 1 + 2 + 1 + 1 + 2 + 1 + 1 + 2  # the ten frames' listed, on-scale bounds


def test_web_citation_frame_keeps_only_its_own_overlays(pfd, citation_frame):
    """Citation: pitch, sideslip and yaw-rate limits and the speed tape's (amber) bands; its frame's
    bank and vertical-speed limits are not listed, so no phi_max arc, amber bank mark or V/S band
    (the bank pointer stays white past 35 deg), while both scales and pointers stay. Without
    `speed_tape` the speed bands go too."""
    pfd.stream(citation_frame)
    no_speed = variant(citation_frame, phi_deg=40.0)
    no_speed["instruments"] = ["pitch", "sideslip", "yaw_rate"]
    r = pfd.measure([variant(citation_frame, phi_deg=40.0), no_speed])
    ex = r["results"][0]["existing"]
    assert ex["bankArcs"] == 0 and ex["bankAmber"] == 0 and ex["vsBands"] == 0
    assert ex["speedBands"] == 2 and ex["bankPointerFill"] == "none"
    assert r["results"][1]["existing"]["speedBands"] == 0
    for res in r["results"]:
        assert all(s["shown"] for s in res["pli"]) and all(m["shown"] for m in res["slipLimits"])
        assert res["yaw"]["shown"] and all(b["shown"] for b in res["yaw"]["bars"])


def test_web_rcam_frame_draws_its_overlays_and_none_of_the_citations(pfd, rcam_frame, citation_frame):
    """An RCAM frame (its instruments speed_tape, vs_tape, bank; null limit objects), and an RCAM
    frame that carries the Citation's limit objects but does not list them: bank arcs, amber marks,
    speed and V/S bands as before, no pitch-limit symbol, no sideslip mark, no yaw-rate indicator
    (the slip index itself shows the frame's sideslip)."""
    assert rcam_frame["instruments"] == RCAM_INSTRUMENTS and rcam_frame["aircraft"] == "rcam"
    assert all(rcam_frame[k] is None for k in ("pitch_limits", "sideslip_limits", "yaw_rate_limits", "damage"))
    pfd.stream(rcam_frame)
    unlisted = variant(rcam_frame, dict(copy.deepcopy(TAIL_LOSS_LIMITS)), yaw_rate_dps=1.0, beta_deg=2.0)
    r = pfd.measure([rcam_frame, unlisted, variant(citation_frame, phi_deg=40.0)])
    for res in r["results"][:2]:
        assert res["bandsShown"]
        ex = res["existing"]
        assert ex["bankArcs"] == 2 and ex["bankAmber"] == 2 and ex["speedBands"] >= 2 and ex["vsBands"] >= 2
        assert not any(s["shown"] for s in res["pli"])
        assert not any(m["shown"] for m in res["slipLimits"])
        assert not res["yaw"]["shown"]
        assert res["slipIndex"]["shown"]
    assert near(r["results"][1]["slipIndex"]["centre"], slip_point(r, 2.0, 0.0))
    ex = r["results"][2]["existing"]
    assert ex["bankArcs"] == 0 and ex["vsBands"] == 0  # the same bank and V/S limits, not listed


def test_web_citation_limits_hidden_when_failed_or_stale(pfd, citation_frame):
    """The new limit marks follow the envelope's validity as the bands do: a `failed` frame (even
    one still carrying limits) and a stale stream hide them; the pointers stay."""
    pfd.stream(citation_frame)
    assert all(s["shown"] for s in pfd.measure([citation_frame])["results"][0]["pli"])
    failed = variant(citation_frame)
    failed["status"] = "failed"
    pfd.stream(failed)
    res = pfd.measure([failed])["results"][0]
    assert not res["bandsShown"]
    assert not any(s["shown"] for s in res["pli"]) and not any(m["shown"] for m in res["slipLimits"])
    assert not any(b["shown"] for b in res["yaw"]["bars"])
    assert res["yaw"]["pointerShown"] and res["slipIndex"]["shown"]
    pfd.stream(citation_frame)
    assert pfd.measure([citation_frame])["results"][0]["bandsShown"]
    pfd.page.wait_for_timeout((STALE_S + 0.4) * 1000)
    res = pfd.measure([citation_frame])["results"][0]
    assert not res["bandsShown"] and not any(s["shown"] for s in res["pli"])
    assert not any(b["shown"] for b in res["yaw"]["bars"]) and not any(m["shown"] for m in res["slipLimits"])


def test_web_citation_instruments_overlap_no_label_readout_or_flag(pfd, citation_frame):
    """Every drawn part of the new instruments (oriented boxes, strokes included) against every
    other text (tape, heading, ladder and mode-row labels, readouts), the readout boxes and every
    flag (all shown at once), over attitudes that put the ladder's labels and the limit symbols at
    the edges of the ladder's window, sideslips and yaw rates to the ends of their scales. The
    pitch-limit symbols are marks on the ladder: like its rungs they may pass under a flag, which is
    drawn over them (that is what a flag is for), but never under a label."""
    pfd.stream(citation_frame)
    frames = []
    for th, phi, beta, rate in [
        (4.0, 0.0, 1.5, 1.2),
        (-4.9, 0.0, -18.0, -30.0),  # theta_max at the top of the window, beta and r clipped left
        (35.7, 0.0, 18.0, 30.0),  # theta_min at the bottom of the window
        (10.0, 30.0, 9.0, 10.0),
        (-10.0, -45.0, -9.0, -10.0),
        (0.0, 60.0, 14.9, 24.9),
        (20.0, -60.0, -14.9, -24.9),
        (-20.0, 15.0, 0.0, 0.0),
    ]:
        f = variant(citation_frame, theta_deg=th, phi_deg=phi, beta_deg=beta, yaw_rate_dps=rate)
        frames.append(f)
        wide = variant(
            f,
            {
                "pitch_limits": {"theta_min_deg": th - 20.5, "theta_max_deg": th + 20.5},
                "sideslip_limits": {"beta_min_deg": -14.5, "beta_max_deg": 14.5},
                "yaw_rate_limits": {"r_min_dps": -24.5, "r_max_dps": 24.5},
            },
        )
        frames.append(wide)
    r = pfd.measure(frames)
    for f, res in zip(frames, r["results"], strict=True):
        assert len(res["others"]) >= 30 and res["parts"]
        assert {p["id"] for p in res["parts"]} >= {"slip-skid", "yaw-rate"}
        for part in res["parts"]:
            for other in res["others"]:
                if part["id"] == "pitch-limits" and other["flag"]:
                    continue
                assert not quads_overlap(part["quad"], other["quad"]), (
                    f["state"],
                    part["id"],
                    part["cls"],
                    other["what"],
                )
        pli_parts = [p for p in res["parts"] if p["id"] == "pitch-limits"]
        slip_parts = [p for p in res["parts"] if p["id"] == "slip-skid"]
        for a in pli_parts:  # the two instruments on the attitude display keep clear of each other
            for b in slip_parts:
                assert not quads_overlap(a["quad"], b["quad"]), (f["state"], a["cls"], b["cls"])
    assert sum(1 for res in r["results"] for p in res["parts"] if p["id"] == "pitch-limits") >= 8


def test_web_panel_shows_aircraft_and_damage(pfd, rcam_frame, citation_frame):
    """The side panel names the aircraft and its damage; phi_max only where the frame lists bank."""
    pfd.stream(citation_frame)
    text = lambda: pfd.page.evaluate(  # noqa: E731
        "() => ['aircraft', 'damage', 'phi-max'].map((id) => document.getElementById(id).textContent)"
    )
    assert text() == ["Cessna Citation II", "tail loss 50 % (known); estimate: no data yet", "–"]
    pfd.page.wait_for_timeout(250)  # the panel refreshes at 5 Hz
    estimated = {"estimated_percent": 50.3, "estimated_sigma_percent": 1.3, "estimated_interval_percent": [48.0, 53.0]}
    pfd.stream(variant(citation_frame, {"damage": {**citation_frame["damage"], **estimated}}))
    assert text()[1] == "tail loss 50 % (known); estimated 50.3 ± 1.3 % (48-53)"
    pfd.page.wait_for_timeout(250)
    pfd.stream(variant(rcam_frame))
    assert text() == ["RCAM", "none", f"{rcam_frame['bank']['phi_max_deg']:.1f} deg"]


def test_web_citation_render_cost_per_frame(pfd, citation_frame):
    """Drawing a Citation frame (all new instruments shown) costs well under the 4 ms a frame may
    take (test_web_pfd.py times the live stream): mean page time over 400 renders, after warm-up."""
    pfd.stream(citation_frame)
    ms = pfd.page.evaluate(
        """(f) => { const text = JSON.stringify(f);
        const run = (n) => { const t0 = performance.now();
          for (let i = 0; i < n; i++) { const g = JSON.parse(text); g.state.theta_deg += (i % 40) / 4;
            g.state.phi_deg = (i % 30) - 15; g.state.beta_deg = (i % 20) / 2 - 5; g.state.yaw_rate_dps = (i % 16) / 2 - 4;
            window.__pfd.render(g); }
          return (performance.now() - t0) / n; };
        run(400); return run(400); }""",
        citation_frame,
    )
    print(f"Citation frame: {ms:.3f} ms per render (mean of 400, parse included)")
    assert ms < 4.0


def test_web_citation_screenshot(pfd, citation_frame):
    """The PFD of a 50 % tail-loss Citation frame, for review: tests/artifacts/pfd_citation_instruments.png."""
    ARTIFACTS.mkdir(exist_ok=True)
    path = ARTIFACTS / "pfd_citation_instruments.png"
    f = variant(citation_frame, phi_deg=12.0, theta_deg=6.0, beta_deg=2.5, yaw_rate_dps=1.8, heading_deg=93.0)
    for _ in range(3):  # the limits must still be valid when the picture is taken (1 s staleness)
        pfd.stream(f)
        t0 = time.monotonic()
        pfd.page.screenshot(path=str(path), full_page=True)
        if time.monotonic() - t0 < 0.8 * STALE_S and pfd.page.evaluate("window.__pfd.bandsShown"):
            break
    else:
        pytest.fail("the screenshot took longer than the staleness limit three times")
    assert path.stat().st_size > 10_000
