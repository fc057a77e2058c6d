// Primary flight display with safe-flight-envelope limits (seed 000 Sec. 3, Fig. 7; for the damaged
// Citation, the pitch, sideslip and yaw-rate limits of seed 001's reduced sets).
//
// This module holds the connection to WS /ws/pfd (docs/INTERFACES.md), the frame bus and the
// render loop. The instruments (instruments/*.js) draw their SVG once at load and are then updated
// in place from the typed frames of frame.js, so a frame allocates no DOM nodes. Bands are ranges
// to avoid on the tape's own scale: amber = no equilibrium at the current flight-path angle,
// red/black barber = manoeuvring envelope left. When the envelope status is `failed`, or no frame
// arrived for STALE_MS, the bands are hidden and red flags shown. A frame draws the limits of the
// instruments its `instruments` lists only (frame.js hasInstrument); the others keep their scales.
//
// An instrument is an object with build(svg, defs), called once, and any of
//   advance(frame)  streamed frames only: steps state that filters over time (speed trend);
//   update(frame)   every frame drawn, streamed or redrawn through window.__pfd.render;
//   validity(v)     every frame and every VALIDITY_POLL_MS: shows or hides the limits and flags.
// They are built, and so stacked in the SVG, in the order of INSTRUMENTS.

import "./scales.js";   // a plain script defining window.PFDScales (see its header)
import { parseFrame, readFrame } from "./frame.js";
import { AircraftSymbol } from "./instruments/aircraft_symbol.js";
import { AltitudeTape } from "./instruments/altitude_tape.js";
import { Attitude } from "./instruments/attitude.js";
import { BankScale } from "./instruments/bank_scale.js";
import { Flags } from "./instruments/flags.js";
import { Fma } from "./instruments/fma.js";
import { HeadingTape } from "./instruments/heading_tape.js";
import { PitchLimit } from "./instruments/pitch_limit.js";
import { SlipSkid } from "./instruments/slip_skid.js";
import { SpeedTape } from "./instruments/speed_tape.js";
import { VsTape } from "./instruments/vs_tape.js";
import { YawRate } from "./instruments/yaw_rate.js";
import { barberPattern, el } from "./svg.js";

const STALE_MS = 1000;
const VALIDITY_POLL_MS = 100;
const PANEL_PERIOD_MS = 200;
const RENDER_SAMPLES = 4096;

/**
 * What the instruments show besides the frame's own numbers.
 * @typedef {object} Validity
 * @property {boolean} limits    the envelope overlays are valid (a fresh frame whose status is not `failed`)
 * @property {boolean} degraded  they are valid and the status is `degraded`
 * @property {"LINK"|"NO DATA"|"NO LINK"} link  connected with fresh frames / connected, none fresh / not connected
 */

const svg = document.getElementById("pfd");
const defs = el("defs", {}, svg);
barberPattern(defs, "barber-red", "#ff2020");
el("rect", { x: 0, y: 0, width: 760, height: 532, fill: "#000" }, svg);

// Back to front: the pitch limits over the ladder, the slip index over the bank scale, the aircraft
// symbol over both, the flags over everything they replace or annotate.
const INSTRUMENTS = [new Attitude(), new PitchLimit(), new BankScale(), new SlipSkid(), new AircraftSymbol(),
                     new SpeedTape(), new AltitudeTape(), new VsTape(), new HeadingTape(), new YawRate(),
                     new Flags(), new Fma()];
for (const inst of INSTRUMENTS) inst.build(svg, defs);

// ---------------------------------------------------------------- frame bus
const state = {
  lastFrame: null, lastFrameAt: -Infinity, frames: 0, connected: false, reconnects: 0,
  bandsShown: false, lastPanelAt: -Infinity,
};
/** @type {Validity} */
const validity = { limits: false, degraded: false, link: "NO LINK" };
const renderMs = new Float64Array(RENDER_SAMPLES);

/** @param {import("./frame.js").Frame} frame */
function draw(frame) {
  for (const inst of INSTRUMENTS) inst.update?.(frame);
}

// Show or hide the envelope overlays and the flags; called per frame and by the stale timer.
function applyValidity(now) {
  const f = state.lastFrame;
  const fresh = f !== null && now - state.lastFrameAt <= STALE_MS;
  validity.limits = fresh && f.status !== "failed";
  validity.degraded = validity.limits && f.status === "degraded";
  validity.link = !state.connected ? "NO LINK" : (fresh ? "LINK" : "NO DATA");
  state.bandsShown = validity.limits;
  for (const inst of INSTRUMENTS) inst.validity?.(validity);
}

function onMessage(text) {
  const t0 = performance.now();
  const frame = parseFrame(text);
  state.lastFrame = frame;
  state.lastFrameAt = t0;
  for (const inst of INSTRUMENTS) inst.advance?.(frame);
  draw(frame);
  applyValidity(t0);
  if (t0 - state.lastPanelAt >= PANEL_PERIOD_MS && window.PFDPanel) {
    state.lastPanelAt = t0;
    window.PFDPanel.update(frame);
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
  ws.onmessage = (ev) => onMessage(ev.data);
  ws.onclose = () => {
    state.connected = false;
    applyValidity(performance.now());
    state.reconnects += 1;
    setTimeout(connect, retryMs);
    retryMs = Math.min(2 * retryMs, 2000);
  };
}

setInterval(() => applyValidity(performance.now()), VALIDITY_POLL_MS);
applyValidity(performance.now());
connect();

// Test and debugging hooks: the typed frame last drawn, link state, per-frame handling times
// (parse + DOM update, ms) and render(message), which redraws a decoded `limits` message (or a
// frame) without touching the stream state.
window.__pfd = {
  scales: window.PFDScales,
  get lastFrame() { return state.lastFrame; },
  get frames() { return state.frames; },
  get connected() { return state.connected; },
  get bandsShown() { return state.bandsShown; },
  get reconnects() { return state.reconnects; },
  render(message) { draw(readFrame(message)); },
  renderTimesMs() {
    const n = Math.min(state.frames, RENDER_SAMPLES);
    return Array.from(renderMs.subarray(0, n));
  },
};
