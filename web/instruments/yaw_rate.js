// Yaw-rate indicator for aircraft whose frames carry yaw-rate limits ("yaw_rate" in
// frame.instruments: the Citation's beta-r safe set, seed 001): a fixed horizontal scale between
// the mode row and the attitude display (S.YAW: +-25 deg/s over +-90 px, ticks every 5 deg/s, long
// ones at 0, 10 and 20, the range written beside the ends: the band is too low for labels over the
// ticks), a white pointer under it at state.yaw_rate_dps (nose right to the right, clipped at
// the ends) and red / black barber bars, as the bank scale's, from r_min_dps / r_max_dps to the
// ends of the scale. The whole instrument is hidden for other aircraft; the bars while the limits
// are not valid or where a bound is null or off the scale; the pointer while the rate is unknown.

import "../scales.js";   // a plain script defining window.PFDScales (see its header)
import { hasInstrument } from "../frame.js";
import { el, show, textEl } from "../svg.js";

const S = window.PFDScales;
const Y = S.YAW;
const WHITE = "#fff", RED = "#ff2020", LABEL = "#c8d0da";

export class YawRate {
  build(svg) {
    this.g = el("g", { id: "yaw-rate", display: "none" }, svg);
    const lo = S.yawRateToX(-Y.rangeDps), hi = S.yawRateToX(Y.rangeDps);
    el("line", { x1: lo, y1: Y.y, x2: hi, y2: Y.y, stroke: WHITE, "stroke-width": 2 }, this.g);
    for (let r = -Y.rangeDps; r <= Y.rangeDps; r += Y.tickDps) {
      const x = S.yawRateToX(r), major = r % Y.majorDps === 0;
      el("line", { x1: x, y1: Y.y, x2: x, y2: Y.y - (major ? 8 : 4), stroke: WHITE, "stroke-width": 2 }, this.g);
    }
    for (const [x, anchor] of [[lo - 5, "end"], [hi + 5, "start"]]) {
      textEl({ class: "yaw-label", x, y: Y.y + 4, fill: LABEL, "font-size": 12, "text-anchor": anchor },
             this.g, String(Y.rangeDps));
    }
    textEl({ class: "yaw-label", x: lo - 30, y: Y.y + 4, fill: "#8fd8ff", "font-size": 13, "text-anchor": "end" },
           this.g, "YAW °/s");
    this.red = el("g", { id: "yaw-rate-red" }, this.g);
    this.bars = [-1, 1].map((side) => {
      const g = el("g", { class: "yaw-limit", "data-bound": side < 0 ? "min" : "max", display: "none" }, this.red);
      const base = el("path", { fill: "none", stroke: "#000", "stroke-width": 6 }, g);
      const bar = el("path", { class: "yaw-red", fill: "none", stroke: RED, "stroke-width": 6,
                               "stroke-dasharray": "5 5" }, g);
      return { side, g, base, bar };
    });
    // Tip on the scale line, pointing up at it.
    this.pointer = el("path", { id: "yaw-rate-pointer", d: `M ${Y.xCenter} ${Y.y + 1} l -7 11 h 14 z`,
                                fill: WHITE }, this.g);
  }

  /** @param {import("../frame.js").Frame} frame */
  update(frame) {
    const shown = hasInstrument(frame, "yaw_rate");
    show(this.g, shown);
    if (!shown) return;
    const r = frame.state.yaw_rate_dps;
    show(this.pointer, r !== null);
    if (r !== null) this.pointer.setAttribute("transform", `translate(${(S.yawRateToX(r) - Y.xCenter).toFixed(2)} 0)`);
    const lim = frame.yaw_rate_limits;
    this.bar(this.bars[0], lim === null ? null : lim.r_min_dps);
    this.bar(this.bars[1], lim === null ? null : lim.r_max_dps);
  }

  // A bound at or beyond the end of the scale is off the scale: no bar.
  bar(b, rLimDps) {
    const visible = rLimDps !== null && Math.abs(rLimDps) < Y.rangeDps;
    show(b.g, visible);
    if (!visible) return;
    const d = `M ${S.yawRateToX(rLimDps).toFixed(2)} ${Y.y - 3} H ${S.yawRateToX(b.side * Y.rangeDps)}`;
    b.base.setAttribute("d", d);
    b.bar.setAttribute("d", d);
  }

  /** @param {import("../pfd.js").Validity} v */
  validity(v) {
    show(this.red, v.limits);
  }
}
