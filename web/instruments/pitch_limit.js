// Pitch-limit indicator (cf. the Boeing PLI): red symbols on the pitch ladder at the highest and
// lowest pitch attitudes of the alpha-theta-q safe set at the current alpha and q (seed 001, the
// frame's pitch_limits). They are drawn in the ladder's own frame, so they turn and move with it,
// and beside the aircraft symbol's wings (68-92 px off the centreline, outboard of the rung labels),
// so that the gap between a wing and a symbol is the pitch margin left. Each symbol is a bar with
// three ticks on its unsafe side (up at theta_max, down at theta_min). A symbol is drawn only
// within the ladder's window (S.PITCH.ladderHalfPx of the centre, where rungs are drawn), and not at
// all without "pitch" in frame.instruments, while the limits are not valid, or for a null bound.

import "../scales.js";   // a plain script defining window.PFDScales (see its header)
import { hasAttitude, hasInstrument } from "../frame.js";
import { el, show } from "../svg.js";
import { AI_CLIP_ID, ladderTransform } from "./attitude.js";

const S = window.PFDScales;
const P = S.PITCH;
const RED = "#ff2020";
const INNER_PX = 68, OUTER_PX = 92, TICK_PX = 7;

// One symbol about the local y = 0 (the group's translate puts it at its pitch); up = -1 draws the
// ticks upward.
function symbol(parent, bound, up) {
  const g = el("g", { class: "pli", "data-bound": bound, display: "none" }, parent);
  for (const side of [-1, 1]) {
    const x0 = P.cx + side * INNER_PX, x1 = P.cx + side * OUTER_PX, xm = (x0 + x1) / 2;
    el("path", { class: "pli-bar", d: `M ${x0} 0 H ${x1}`, stroke: RED, "stroke-width": 3, fill: "none" }, g);
    const ticks = [x0, xm, x1].map((x) => `M ${x} 0 v ${up * TICK_PX}`).join(" ");
    el("path", { d: ticks, stroke: RED, "stroke-width": 2, fill: "none" }, g);
  }
  return g;
}

export class PitchLimit {
  build(svg) {
    // In the attitude display's window, above the ladder and under the aircraft symbol.
    const clip = el("g", { "clip-path": `url(#${AI_CLIP_ID})` }, svg);
    this.g = el("g", { id: "pitch-limits" }, clip);
    this.max = symbol(this.g, "max", -1);
    this.min = symbol(this.g, "min", 1);
    this.theta = 0;   // the ladder's pitch: the last known one during an attitude dropout, as attitude.js
  }

  /** @param {import("../frame.js").Frame} frame */
  update(frame) {
    if (hasAttitude(frame)) {
      this.theta = frame.state.theta_deg;
      this.g.setAttribute("transform", ladderTransform(this.theta, frame.state.phi_deg));
    }
    const lim = hasInstrument(frame, "pitch") ? frame.pitch_limits : null;
    this.place(this.max, lim === null ? null : lim.theta_max_deg);
    this.place(this.min, lim === null ? null : lim.theta_min_deg);
  }

  place(sym, thetaLimDeg) {
    const visible = thetaLimDeg !== null && Math.abs(thetaLimDeg - this.theta) * P.pxPerDeg <= P.ladderHalfPx;
    show(sym, visible);
    if (visible) sym.setAttribute("transform", `translate(0 ${(P.cy - thetaLimDeg * P.pxPerDeg).toFixed(2)})`);
  }

  /** @param {import("../pfd.js").Validity} v */
  validity(v) {
    show(this.g, v.limits);
  }
}
