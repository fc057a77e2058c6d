// Speed tape (IAS, left of the attitude indicator) with the frame's speed bands, the speed trend
// vector, the IAS readout and the Mach number below the tape (green, written .226 as on Airbus and
// Boeing PFDs). The bands are drawn only for frames listing "speed_tape" in their instruments.

import "../scales.js";   // a plain script defining window.PFDScales (see its header)
import { hasInstrument } from "../frame.js";
import { el, setText, show, textEl } from "../svg.js";
import { NO_BANDS, READOUT_HALF_PX, bandPool, buildTape, updateTicks } from "./tape.js";

const S = window.PFDScales;
const SP = S.SPEED;
const TREND_HORIZON_S = 10;     // trend vector: speed 10 s ahead (Airbus convention)
const TREND_TAU_S = 1.0;        // low-pass on dIAS/dt so sensor noise does not flicker it
const TREND_SHOW_KT = 2, TREND_HIDE_KT = 1;

// Low-passed dIAS/dt from successive streamed frames; the trend vector shows IAS 10 s ahead, with
// hysteresis so that it does not flicker near zero (appears above 2 kt, goes below 1 kt).
class SpeedTrend {
  constructor() {
    this.rateKtps = 0; this.shown = false; this.prevT = NaN; this.prevIas = NaN;
  }

  advance(t, ias) {
    const dt = t - this.prevT;
    if (dt > 0 && dt < 0.5) {
      const rate = (ias - this.prevIas) / dt;
      this.rateKtps += (rate - this.rateKtps) * dt / (TREND_TAU_S + dt);
    } else {
      this.rateKtps = 0;   // first frame or a scenario restart: no history
    }
    this.prevT = t; this.prevIas = ias;
    this.shown = Math.abs(this.aheadKt) > (this.shown ? TREND_HIDE_KT : TREND_SHOW_KT);
  }

  get aheadKt() {
    return this.rateKtps * TREND_HORIZON_S;
  }
}

export class SpeedTape {
  build(svg, defs) {
    this.tape = buildTape(svg, defs, "speed-tape", SP, 11, false);
    this.bands = el("g", { id: "speed-bands" }, this.tape.inner);
    this.amber = bandPool(this.bands, "amber", SP.x + SP.width - 10, 10, "#ffbf00", 4);
    this.red = bandPool(this.bands, "barber-red", SP.x + SP.width - 10, 10, "url(#barber-red)", 4);
    this.trendPath = el("path", { id: "speed-trend", fill: "none", stroke: "#00e000", "stroke-width": 3,
                                  display: "none" }, this.tape.inner);
    const box = el("g", {}, this.tape.g);
    const h = READOUT_HALF_PX;
    el("path", { d: `M ${SP.x - 4} ${SP.yCenter - h} h 70 v ${h - 8} l 10 8 l -10 8 v ${h - 8} h -70 z`,
                 fill: "#000", stroke: "#fff", "stroke-width": 2 }, box);
    this.readout = textEl({ id: "ias-readout", x: SP.x + 58, y: SP.yCenter + 8, fill: "#fff",
                            "font-size": 24, "text-anchor": "end" }, box, "---");
    this.mach = textEl({ id: "mach-readout", x: SP.x + SP.width / 2, y: SP.yCenter + SP.halfHeight + 28,
                         fill: "#00e000", "font-size": 20, "text-anchor": "middle" }, this.tape.g, "");
    this.trend = new SpeedTrend();
  }

  /** Streamed frames only: steps the trend filter (a redraw of an old frame leaves it). */
  advance(frame) {
    this.trend.advance(frame.t_s, frame.state.ias_kt);
  }

  /** @param {import("../frame.js").Frame} frame */
  update(frame) {
    const ias = frame.state.ias_kt;
    updateTicks(this.tape, ias, SP.tickKt, SP.labelKt, S.speedToY);
    setText(this.readout, String(Math.round(ias)));
    const mach = frame.state.mach;
    setText(this.mach, mach === null ? "" : mach.toFixed(3).replace(/^0/, ""));
    const w = S.speedWindow(ias);
    const toY = (v) => S.speedToY(v, ias);
    const listed = hasInstrument(frame, "speed_tape");
    this.amber.update(listed ? frame.speed_tape.amber : NO_BANDS, toY, w[0], w[1]);
    this.red.update(listed ? frame.speed_tape.red : NO_BANDS, toY, w[0], w[1]);
    this.drawTrend(ias, w);
  }

  drawTrend(ias, w) {
    show(this.trendPath, this.trend.shown);
    if (!this.trend.shown) return;
    const dv = this.trend.aheadKt;
    const tip = S.speedToY(Math.max(w[0], Math.min(w[1], ias + dv)), ias);
    const x = SP.x + SP.width - 16, dir = dv > 0 ? 1 : -1;
    this.trendPath.setAttribute("d", `M ${x} ${SP.yCenter} V ${tip.toFixed(1)} M ${x - 6} ${(tip + 8 * dir).toFixed(1)} ` +
                                     `L ${x} ${tip.toFixed(1)} L ${x + 6} ${(tip + 8 * dir).toFixed(1)}`);
  }

  /** @param {import("../pfd.js").Validity} v */
  validity(v) {
    show(this.bands, v.limits);
  }
}
