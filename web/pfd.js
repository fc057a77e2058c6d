// Primary flight display with safe-flight-envelope limits (seed 000 Sec. 3, Fig. 7).
//
// The SVG is built once at load; every element is then updated in place from the `limits`
// frames streamed at WS /ws/pfd (docs/INTERFACES.md), so a frame allocates no DOM nodes.
// Bands are ranges to avoid on the tape's own scale: amber = no equilibrium at the current
// flight-path angle, red/black barber = manoeuvring envelope left. When the envelope status is
// `failed`, or no frame arrived for STALE_MS, the bands are hidden and red flags shown.
"use strict";

(() => {
  const S = window.PFDScales;
  const SVGNS = "http://www.w3.org/2000/svg";
  const STALE_MS = 1000;
  const TREND_HORIZON_S = 10;     // trend vector: speed 10 s ahead (Airbus convention)
  const TREND_TAU_S = 1.0;        // low-pass on dIAS/dt so sensor noise does not flicker it
  const TREND_SHOW_KT = 2, TREND_HIDE_KT = 1;
  const PITCH_PX_PER_DEG = 6;
  const PANEL_PERIOD_MS = 200;
  const RENDER_SAMPLES = 4096;

  function el(tag, attrs, parent) {
    const e = document.createElementNS(SVGNS, tag);
    for (const k in attrs) e.setAttribute(k, attrs[k]);
    if (parent) parent.appendChild(e);
    return e;
  }

  function textEl(attrs, parent, text) {
    const t = el("text", attrs, parent);
    t.appendChild(document.createTextNode(text || ""));
    return t;
  }

  // Update a text element's string without replacing its text node.
  function setText(t, s) {
    const n = t.firstChild;
    if (n.nodeValue !== s) n.nodeValue = s;
  }

  // `display` rather than `visibility`: a hidden group must hide its children whatever they say.
  function show(e, visible) {
    const v = visible ? "inline" : "none";
    if (e.getAttribute("display") !== v) e.setAttribute("display", v);
  }

  // ---------------------------------------------------------------- static drawing
  const svg = document.getElementById("pfd");
  const defs = el("defs", {}, svg);

  function barberPattern(id, colour) {
    const p = el("pattern", { id, patternUnits: "userSpaceOnUse", width: 12, height: 12,
                              patternTransform: "rotate(45)" }, defs);
    el("rect", { x: 0, y: 0, width: 12, height: 12, fill: "#000" }, p);
    el("rect", { x: 0, y: 0, width: 6, height: 12, fill: colour }, p);
  }
  barberPattern("barber-red", "#ff2020");

  function clipRect(id, x, y, w, h) {
    const c = el("clipPath", { id }, defs);
    el("rect", { x, y, width: w, height: h }, c);
    return `url(#${id})`;
  }

  el("rect", { x: 0, y: 0, width: 760, height: 560, fill: "#000" }, svg);

  // Attitude indicator: sky/ground and pitch ladder turn with -phi and move with theta.
  const B = S.BANK;
  const ai = el("g", { "clip-path": clipRect("ai-clip", 206, 84, 348, 392) }, svg);
  const horizon = el("g", { id: "horizon" }, ai);
  el("rect", { x: B.cx - 1000, y: B.cy - 2000, width: 2000, height: 2000, fill: "#1f7ccf" }, horizon);
  el("rect", { x: B.cx - 1000, y: B.cy, width: 2000, height: 2000, fill: "#8a5a2b" }, horizon);
  el("line", { x1: B.cx - 1000, y1: B.cy, x2: B.cx + 1000, y2: B.cy, stroke: "#fff", "stroke-width": 2 }, horizon);
  // The ladder turns and moves like the horizon but is clipped to a window fixed to the aircraft.
  const ladderWindow = el("g", { "clip-path": clipRect("ladder-clip", B.cx - 100, B.cy - 125, 200, 250) }, ai);
  const ladder = el("g", {}, ladderWindow);
  for (let p = -60; p <= 60; p += 2.5) {
    if (p === 0 || (Math.abs(p) > 20 && p % 10 !== 0)) continue;
    const y = B.cy - p * PITCH_PX_PER_DEG;
    const half = p % 10 === 0 ? 40 : (p % 5 === 0 ? 22 : 10);
    el("line", { x1: B.cx - half, y1: y, x2: B.cx + half, y2: y, stroke: "#fff", "stroke-width": 2 }, ladder);
    if (p % 10 === 0) {
      for (const side of [-1, 1]) {
        textEl({ x: B.cx + side * (half + 14), y: y + 5, fill: "#fff", "font-size": 14,
                 "text-anchor": "middle" }, ladder, String(Math.abs(p)));
      }
    }
  }
  // Sky pointer: turns with the horizon, so it points at the current bank on the fixed scale.
  const bankPointer = el("path", { id: "bank-pointer",
    d: `M ${B.cx} ${B.cy - B.radius + 2} l -9 16 h 18 z`, fill: "none", stroke: "#fff",
    "stroke-width": 2 }, horizon);

  // Fixed bank scale: index at 0, ticks at +-10/20/30/45/60 deg (long at 30 and 60).
  const bankScale = el("g", { id: "bank-scale" }, svg);
  el("path", { d: `M ${B.cx} ${B.cy - B.radius} l -8 -14 h 16 z`, fill: "#fff" }, bankScale);
  for (const side of [-1, 1]) {
    const a = S.bankToPoint(side * B.scaleEndDeg), b = S.bankToPoint(0);
    el("path", { d: `M ${b.x} ${b.y} A ${B.radius} ${B.radius} 0 0 ${side > 0 ? 0 : 1} ${a.x} ${a.y}`,
                 fill: "none", stroke: "#fff", "stroke-width": 2 }, bankScale);
    for (const t of B.ticksDeg) {
      const len = t === 30 || t === 60 ? 18 : 11;
      const p0 = S.bankToPoint(side * t), p1 = S.bankToPoint(side * t, B.radius + len);
      el("line", { x1: p0.x, y1: p0.y, x2: p1.x, y2: p1.y, stroke: "#fff", "stroke-width": 3 }, bankScale);
    }
  }

  // Red barber arcs from +-phi_max to the end of the scale (stall in the turn, seed 000 Sec. 2.4).
  const bankRed = el("g", { id: "bank-red" }, svg);
  const bankArcs = [-1, 1].map((side) => {
    const g = el("g", { class: "bank-arc", "data-side": side }, bankRed);
    const base = el("path", { fill: "none", stroke: "#000", "stroke-width": 9 }, g);
    const red = el("path", { class: "barber-red", fill: "none", stroke: "#ff2020",
                             "stroke-width": 9, "stroke-dasharray": "5 5" }, g);
    return { side, g, base, red };
  });

  // Amber marks at +-bank.amber_deg of the frame (the static 35 deg of seed 000 Sec. 3).
  const bankAmber = el("g", { id: "bank-amber" }, svg);
  const bankAmberMarks = [-1, 1].map(
    () => el("line", { class: "amber bank-amber-mark", stroke: "#ffbf00", "stroke-width": 5 }, bankAmber));

  // Fixed aircraft symbol.
  const acft = el("g", { id: "aircraft-symbol", fill: "#000", stroke: "#ffd800", "stroke-width": 3 }, svg);
  el("path", { d: `M ${B.cx - 110} ${B.cy - 3} h 70 v 22 h -10 v -12 h -60 z` }, acft);
  el("path", { d: `M ${B.cx + 110} ${B.cy - 3} h -70 v 22 h 10 v -12 h 60 z` }, acft);
  el("rect", { x: B.cx - 5, y: B.cy - 5, width: 10, height: 10 }, acft);

  // Vertical tape with a recycled pool of ticks (FBW VerticalTape pattern).
  function buildTape(id, geo, nTicks, labelRight) {
    const g = el("g", { id }, svg);
    const top = geo.yCenter - geo.halfHeight;
    el("rect", { x: geo.x, y: top, width: geo.width, height: 2 * geo.halfHeight,
                 fill: "#333a44", stroke: "#fff", "stroke-width": 1 }, g);
    const inner = el("g", { "clip-path": clipRect(`${id}-clip`, geo.x, top, geo.width, 2 * geo.halfHeight) }, g);
    const ticks = [];
    for (let i = 0; i < nTicks; i++) {
      const tg = el("g", {}, inner);
      const x0 = labelRight ? geo.x : geo.x + geo.width;
      const dx = labelRight ? 12 : -12;
      el("line", { x1: x0, y1: 0, x2: x0 + dx, y2: 0, stroke: "#fff", "stroke-width": 2 }, tg);
      // Labels sit inside the readout box's width so that the box hides the one behind it.
      const t = textEl({ x: labelRight ? geo.x + 18 : geo.x + geo.width - 24, y: 6, fill: "#fff",
                         "font-size": 17, "text-anchor": labelRight ? "start" : "end" }, tg, "");
      ticks.push({ g: tg, text: t, value: NaN });
    }
    return { g, inner, ticks };
  }

  function updateTicks(tape, centre, step, labelStep, toY) {
    const first = Math.floor(centre / step) * step - step * Math.floor(tape.ticks.length / 2);
    for (let i = 0; i < tape.ticks.length; i++) {
      const tk = tape.ticks[i];
      const v = first + i * step;
      tk.g.setAttribute("transform", `translate(0 ${toY(v, centre).toFixed(2)})`);
      if (tk.value !== v) {
        tk.value = v;
        setText(tk.text, v % labelStep === 0 && v >= 0 ? String(v) : "");
      }
    }
  }

  // A pool of band rectangles; band i of the frame is drawn by element i (data-index).
  function bandPool(parent, cls, x, width, fill, size) {
    const els = [];
    const grow = () => els.push(el("rect", { class: `band ${cls}`, "data-index": els.length, x, width,
                                             y: 0, height: 0, fill, display: "none" }, parent));
    while (els.length < size) grow();
    return {
      update(bands, toY, wLo, wHi) {
        while (els.length < bands.length) grow();   // only up to the largest band count ever seen
        for (let i = 0; i < els.length; i++) {
          const c = i < bands.length ? S.clampBand(bands[i], wLo, wHi) : null;
          if (c === null) { show(els[i], false); continue; }
          const yTop = toY(c[1]), yBot = toY(c[0]);
          els[i].setAttribute("y", yTop.toFixed(2));
          els[i].setAttribute("height", (yBot - yTop).toFixed(2));
          show(els[i], true);
        }
      },
    };
  }

  function flag(id, x, y, w, label, colour) {
    const g = el("g", { id, class: "flag", display: "none" }, svg);
    el("rect", { x, y, width: w, height: 24, fill: "#000", stroke: colour, "stroke-width": 2 }, g);
    textEl({ x: x + w / 2, y: y + 18, fill: colour, "font-size": 17, "font-weight": "bold",
             "text-anchor": "middle" }, g, label);
    return g;
  }

  // Speed tape.
  const SP = S.SPEED;
  const speedTape = buildTape("speed-tape", SP, 11, false);
  const spdBands = el("g", { id: "speed-bands" }, speedTape.inner);
  const spdAmber = bandPool(spdBands, "amber", SP.x + SP.width - 10, 10, "#ffbf00", 4);
  const spdRed = bandPool(spdBands, "barber-red", SP.x + SP.width - 10, 10, "url(#barber-red)", 4);
  const trend = el("path", { id: "speed-trend", fill: "none", stroke: "#00e000", "stroke-width": 3,
                             display: "none" }, speedTape.inner);
  const spdBox = el("g", {}, speedTape.g);
  el("path", { d: `M ${SP.x - 4} ${SP.yCenter - 18} h 70 v 10 l 10 8 l -10 8 v 10 h -70 z`,
               fill: "#000", stroke: "#fff", "stroke-width": 2 }, spdBox);
  const iasText = textEl({ id: "ias-readout", x: SP.x + 58, y: SP.yCenter + 8, fill: "#fff",
                           "font-size": 24, "text-anchor": "end" }, spdBox, "---");

  // Altitude tape.
  const AL = S.ALT;
  const altTape = buildTape("alt-tape", AL, 11, true);
  const altBox = el("g", {}, altTape.g);
  el("path", { d: `M ${AL.x + AL.width + 4} ${AL.yCenter - 18} h -80 l -10 18 l 10 18 h 80 z`,
               fill: "#000", stroke: "#fff", "stroke-width": 2 }, altBox);
  const altText = textEl({ id: "alt-readout", x: AL.x + AL.width - 2, y: AL.yCenter + 8, fill: "#fff",
                           "font-size": 22, "text-anchor": "end" }, altBox, "----");

  // Vertical-speed tape, nonlinear with breaks at 1000 and 2000 fpm.
  const V = S.VS;
  const vsG = el("g", { id: "vs-tape" }, svg);
  const VS_MAX = V.breaksFpm[V.breaksFpm.length - 1];
  const vsTop = S.vsToY(VS_MAX), vsBot = S.vsToY(-VS_MAX);
  el("path", { d: `M ${V.x} ${vsTop - 10} h ${V.width - 16} l 16 30 v ${vsBot - vsTop - 40} ` +
                  `l -16 30 h ${-(V.width - 16)} z`, fill: "#333a44", stroke: "#fff", "stroke-width": 1 }, vsG);
  for (const f of [-6000, -2000, -1500, -1000, -500, 0, 500, 1000, 1500, 2000, 6000]) {
    const y = S.vsToY(f);
    const major = f % 1000 === 0 && f !== 0;
    el("line", { x1: V.x + 12, y1: y, x2: V.x + (major ? 24 : 18), y2: y, stroke: "#fff", "stroke-width": 2 }, vsG);
    if (major) {
      textEl({ x: V.x + 28, y: y + 6, fill: "#fff", "font-size": 15 }, vsG, String(Math.abs(f) / 1000));
    }
  }
  const vsBands = el("g", { id: "vs-bands" }, vsG);
  const vsRed = bandPool(vsBands, "barber-red", V.x, 10, "url(#barber-red)", 4);
  const vsAmber = bandPool(vsBands, "amber", V.x + 1, 4, "#ffbf00", 4);
  // Needle from a pivot right of the tape (A32NX style), clipped to the tape.
  const vsNeedle = el("line", { id: "vs-needle", x1: V.x + V.width + 30, y1: V.yCenter, x2: V.x + 12,
                                y2: V.yCenter, stroke: "#00e000", "stroke-width": 3,
                                "clip-path": clipRect("vs-clip", V.x, vsTop - 10, V.width, vsBot - vsTop + 20) }, vsG);
  const vsText = textEl({ id: "vs-readout", x: V.x + V.width / 2, y: vsTop - 16, fill: "#00e000",
                          "font-size": 16, "text-anchor": "middle" }, vsG, "");

  // Flags, caution and link state.
  const flagEnv = flag("flag-env", B.cx - 150, 96, 60, "ENV", "#ff2020");
  const flagSpd = flag("flag-spd", SP.x + 4, SP.yCenter - SP.halfHeight + 6, SP.width - 8, "SPD LIM", "#ff2020");
  const flagVs = flag("flag-vs", V.x - 16, vsTop + 2, V.width + 22, "V/S LIM", "#ff2020");
  const flagAtt = flag("flag-att", B.cx + 90, 96, 60, "ATT", "#ff2020");
  const cautionEnv = flag("caution-env", B.cx - 70, 486, 140, "ENV DEGRADED", "#ffbf00");
  const linkText = textEl({ id: "link-status", x: 12, y: 32, fill: "#ff2020", "font-size": 16 }, svg, "NO LINK");
  const sourceText = textEl({ id: "env-source", x: 748, y: 32, fill: "#8fd8ff", "font-size": 14,
                              "text-anchor": "end" }, svg, "");

  // ---------------------------------------------------------------- frame rendering
  const state = {
    lastFrame: null, lastFrameAt: -Infinity, frames: 0, connected: false, reconnects: 0,
    bandsShown: false, trendShown: false, trendRateKtps: 0, prevT: NaN, prevIas: NaN,
    lastPanelAt: -Infinity,
  };
  const renderMs = new Float64Array(RENDER_SAMPLES);

  // Low-passed dIAS/dt from successive frames; the trend vector shows IAS 10 s ahead, with
  // hysteresis so that it does not flicker near zero (appears above 2 kt, goes below 1 kt).
  function updateTrend(s, t) {
    const dt = t - state.prevT;
    if (dt > 0 && dt < 0.5) {
      const rate = (s.ias_kt - state.prevIas) / dt;
      state.trendRateKtps += (rate - state.trendRateKtps) * dt / (TREND_TAU_S + dt);
    } else {
      state.trendRateKtps = 0;   // first frame or a scenario restart: no history
    }
    state.prevT = t; state.prevIas = s.ias_kt;
    const dv = state.trendRateKtps * TREND_HORIZON_S;
    state.trendShown = Math.abs(dv) > (state.trendShown ? TREND_HIDE_KT : TREND_SHOW_KT);
  }

  function drawTrend(ias) {
    show(trend, state.trendShown);
    if (!state.trendShown) return;
    const dv = state.trendRateKtps * TREND_HORIZON_S;
    const w = S.speedWindow(ias);
    const tip = S.speedToY(Math.max(w[0], Math.min(w[1], ias + dv)), ias);
    const x = SP.x + SP.width - 16, dir = dv > 0 ? 1 : -1;
    trend.setAttribute("d", `M ${x} ${SP.yCenter} V ${tip.toFixed(1)} M ${x - 6} ${(tip + 8 * dir).toFixed(1)} ` +
                            `L ${x} ${tip.toFixed(1)} L ${x + 6} ${(tip + 8 * dir).toFixed(1)}`);
  }

  function arcPath(fromDeg, toDeg) {
    const a = S.bankToPoint(fromDeg), b = S.bankToPoint(toDeg);
    const sweep = toDeg > fromDeg ? 0 : 1;
    return `M ${a.x.toFixed(2)} ${a.y.toFixed(2)} A ${B.radius} ${B.radius} 0 0 ${sweep} ${b.x.toFixed(2)} ${b.y.toFixed(2)}`;
  }

  function updateBank(bank) {
    for (let i = 0; i < 2; i++) {
      const side = i === 0 ? -1 : 1;
      const p0 = S.bankToPoint(side * bank.amber_deg), p1 = S.bankToPoint(side * bank.amber_deg, B.radius + 14);
      const m = bankAmberMarks[i];
      m.setAttribute("x1", p0.x.toFixed(2)); m.setAttribute("y1", p0.y.toFixed(2));
      m.setAttribute("x2", p1.x.toFixed(2)); m.setAttribute("y2", p1.y.toFixed(2));
    }
    // phi_max_deg is null while no bank limit is known; the arcs are then not drawn.
    const phiMax = bank.phi_max_deg === null ? Infinity : Math.abs(bank.phi_max_deg);
    for (const arc of bankArcs) {
      const visible = phiMax < B.scaleEndDeg;
      show(arc.g, visible);
      if (visible) {
        const d = arcPath(arc.side * phiMax, arc.side * B.scaleEndDeg);
        arc.base.setAttribute("d", d);
        arc.red.setAttribute("d", d);
      }
    }
  }

  function bandsValid(now) {
    const f = state.lastFrame;
    return f !== null && f.status !== "failed" && now - state.lastFrameAt <= STALE_MS;
  }

  // Show or hide the envelope overlays and the flags; called per frame and by the stale timer.
  function applyValidity(now) {
    const valid = bandsValid(now);
    state.bandsShown = valid;
    show(spdBands, valid); show(vsBands, valid); show(bankRed, valid);
    show(flagEnv, !valid); show(flagSpd, !valid); show(flagVs, !valid);
    show(cautionEnv, valid && state.lastFrame.status === "degraded");
    const fresh = state.lastFrame !== null && now - state.lastFrameAt <= STALE_MS;
    const link = !state.connected ? "NO LINK" : (fresh ? "LINK" : "NO DATA");
    setText(linkText, link);
    const colour = link === "LINK" ? "#00e000" : "#ff2020";
    if (linkText.getAttribute("fill") !== colour) linkText.setAttribute("fill", colour);
  }

  function render(f) {
    const s = f.state;
    const phi = s.phi_deg, theta = s.theta_deg;
    // No attitude in the frame (sensor dropout): keep the last horizon and flag it.
    const attitude = phi !== null && theta !== null;
    show(flagAtt, !attitude);
    if (attitude) {
      const tf = `rotate(${(-phi).toFixed(2)} ${B.cx} ${B.cy}) translate(0 ${(theta * PITCH_PX_PER_DEG).toFixed(2)})`;
      horizon.setAttribute("transform", tf);
      ladder.setAttribute("transform", tf);
    }
    const pointerColour = attitude && Math.abs(phi) >= f.bank.amber_deg ? "#ffbf00" : "#fff";
    if (bankPointer.getAttribute("stroke") !== pointerColour) {
      bankPointer.setAttribute("stroke", pointerColour);
      bankPointer.setAttribute("fill", pointerColour === "#fff" ? "none" : pointerColour);
    }

    const ias = s.ias_kt;
    updateTicks(speedTape, ias, SP.tickKt, SP.labelKt, S.speedToY);
    setText(iasText, String(Math.round(ias)));
    const w = S.speedWindow(ias);
    const toY = (v) => S.speedToY(v, ias);
    spdAmber.update(f.speed_tape.amber, toY, w[0], w[1]);
    spdRed.update(f.speed_tape.red, toY, w[0], w[1]);
    drawTrend(ias);

    const alt = s.altitude_ft;
    updateTicks(altTape, alt, AL.tickFt, AL.labelFt, S.altToY);
    setText(altText, String(Math.round(alt / 10) * 10));

    const vs = s.vs_fpm;
    vsNeedle.setAttribute("y2", S.vsToY(vs).toFixed(2));
    setText(vsText, Math.abs(vs) >= 400 ? String(Math.round(vs / 50) * 50) : "");
    vsRed.update(f.vs_tape.red, S.vsToY, -VS_MAX, VS_MAX);
    vsAmber.update(f.vs_tape.amber, S.vsToY, -VS_MAX, VS_MAX);

    updateBank(f.bank);
    const age = f.envelope_age_s === null ? "--" : `${f.envelope_age_s.toFixed(1)} s`;
    setText(sourceText, `${f.source} ${f.envelope_source || ""} ${age}`);
  }

  function onFrame(text) {
    const t0 = performance.now();
    const f = JSON.parse(text);
    state.lastFrame = f;
    state.lastFrameAt = t0;
    updateTrend(f.state, f.t_s);
    render(f);
    applyValidity(t0);
    if (t0 - state.lastPanelAt >= PANEL_PERIOD_MS && window.PFDPanel) {
      state.lastPanelAt = t0;
      window.PFDPanel.update(f);
    }
    renderMs[state.frames % RENDER_SAMPLES] = performance.now() - t0;
    state.frames += 1;
  }

  // ---------------------------------------------------------------- stream and reconnect
  let retryMs = 250;

  function connect() {
    const proto = location.protocol === "https:" ? "wss" : "ws";
    const ws = new WebSocket(`${proto}://${location.host}/ws/pfd`);
    ws.onopen = () => {
      state.connected = true;
      retryMs = 250;
      applyValidity(performance.now());
      if (window.PFDPanel) window.PFDPanel.loadScenarios();   // the server may have restarted
    };
    ws.onmessage = (ev) => onFrame(ev.data);
    ws.onclose = () => {
      state.connected = false;
      applyValidity(performance.now());
      state.reconnects += 1;
      setTimeout(connect, retryMs);
      retryMs = Math.min(2 * retryMs, 2000);
    };
  }

  setInterval(() => applyValidity(performance.now()), 100);
  applyValidity(performance.now());
  connect();

  // Test and debugging hooks: the frame last rendered, link state, per-frame handling times
  // (parse + DOM update, ms) and render(frame), which redraws a frame without touching the stream state.
  window.__pfd = {
    scales: S,
    get lastFrame() { return state.lastFrame; },
    get frames() { return state.frames; },
    get connected() { return state.connected; },
    get bandsShown() { return state.bandsShown; },
    get reconnects() { return state.reconnects; },
    render,
    renderTimesMs() {
      const n = Math.min(state.frames, RENDER_SAMPLES);
      return Array.from(renderMs.subarray(0, n));
    },
  };
})();
