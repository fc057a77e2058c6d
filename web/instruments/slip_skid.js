// Slip/skid index: the trapezoid right under the bank pointer (Airbus / Boeing PFD), driven by the
// frame's sideslip state.beta_deg on the scale of S.SLIP (4 px per deg, one trapezoid width per
// 6 deg, clipped at +-15 deg; beta > 0 moves it right, as the ball, so right rudder centres it).
// With "sideslip" in frame.instruments (Citation, seed 001) the sideslip limits of the beta-r safe
// set at the current yaw rate are marked on the same scale: a red tick at each bound and a red /
// black barber bar from it to the end of the scale, as the bank scale's phi_max arcs.
//
// Index and marks turn with the bank pointer about the attitude centre, by the bank alone, never
// with pitch; without attitude they keep the last bank (flags.js shows ATT). The index is a state
// and is drawn for every aircraft; it is hidden only while the frame has no sideslip.

import "../scales.js";   // a plain script defining window.PFDScales (see its header)
import { hasAttitude, hasInstrument } from "../frame.js";
import { el, show } from "../svg.js";

const S = window.PFDScales;
const B = S.BANK, SL = S.SLIP;
const WHITE = "#fff", RED = "#ff2020";
const Y = B.cy - SL.radius;                           // the index's centre line, pointer frame
const TOP = Y - SL.heightPx / 2, BOT = Y + SL.heightPx / 2;
const TOP_HALF_PX = SL.widthPx / 2 - 3;               // the narrow edge meets the pointer's base
const BAR_Y = BOT + 3;                                // the barber bar just under the index
const END_PX = SL.rangeDeg * SL.pxPerDeg;

export class SlipSkid {
  build(svg) {
    this.g = el("g", { id: "slip-skid" }, svg);
    this.limits = el("g", { id: "slip-limits" }, this.g);
    this.marks = [-1, 1].map((side) => {
      const g = el("g", { class: "slip-limit", "data-bound": side < 0 ? "min" : "max", display: "none" },
                   this.limits);
      const base = el("path", { fill: "none", stroke: "#000", "stroke-width": 4 }, g);
      const bar = el("path", { class: "slip-red", fill: "none", stroke: RED, "stroke-width": 4,
                               "stroke-dasharray": "4 4" }, g);
      const tick = el("line", { class: "slip-tick", y1: TOP - 2, y2: BAR_Y + 2, stroke: RED, "stroke-width": 3 }, g);
      return { side, g, base, bar, tick };
    });
    this.index = el("path", { id: "slip-index", d: `M ${B.cx - TOP_HALF_PX} ${TOP} h ${2 * TOP_HALF_PX} ` +
                                                   `L ${B.cx + SL.widthPx / 2} ${BOT} h ${-SL.widthPx} z`,
                              fill: "none", stroke: WHITE, "stroke-width": 2, "stroke-linejoin": "round" }, this.g);
  }

  /** @param {import("../frame.js").Frame} frame */
  update(frame) {
    if (hasAttitude(frame)) {
      this.g.setAttribute("transform", `rotate(${(-frame.state.phi_deg).toFixed(2)} ${B.cx} ${B.cy})`);
    }
    const beta = frame.state.beta_deg;
    show(this.index, beta !== null);
    if (beta !== null) this.index.setAttribute("transform", `translate(${S.slipOffsetPx(beta).toFixed(2)} 0)`);
    const lim = hasInstrument(frame, "sideslip") ? frame.sideslip_limits : null;
    this.mark(this.marks[0], lim === null ? null : lim.beta_min_deg);
    this.mark(this.marks[1], lim === null ? null : lim.beta_max_deg);
  }

  // A bound at or beyond the end of the scale is off the scale: nothing to mark.
  mark(m, betaLimDeg) {
    const visible = betaLimDeg !== null && Math.abs(betaLimDeg) < SL.rangeDeg;
    show(m.g, visible);
    if (!visible) return;
    const x = (B.cx + S.slipOffsetPx(betaLimDeg)).toFixed(2);
    const d = `M ${x} ${BAR_Y} H ${B.cx + m.side * END_PX}`;
    m.base.setAttribute("d", d);
    m.bar.setAttribute("d", d);
    m.tick.setAttribute("x1", x);
    m.tick.setAttribute("x2", x);
  }

  /** @param {import("../pfd.js").Validity} v */
  validity(v) {
    show(this.limits, v.limits);
  }
}
