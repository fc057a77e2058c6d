// Vertical-speed tape, nonlinear with breaks at 1000 and 2000 fpm (scales.js), with the frame's
// vertical-speed bands, the needle and the readout (shown from 400 fpm, rounded to 50 fpm, above the
// tape for climbs and below it for descents: the Boeing convention, the number sits where the
// needle points). The bands are drawn only for frames listing "vs_tape" in their instruments (not
// the Citation's: its reduced sets give no vertical-speed limits).

import "../scales.js";   // a plain script defining window.PFDScales (see its header)
import { hasInstrument } from "../frame.js";
import { clipRect, el, setText, show, textEl } from "../svg.js";
import { NO_BANDS, bandPool } from "./tape.js";

const S = window.PFDScales;
const V = S.VS;
export const VS_MAX_FPM = V.breaksFpm[V.breaksFpm.length - 1];
export const VS_TOP_Y = S.vsToY(VS_MAX_FPM);
const VS_BOTTOM_Y = S.vsToY(-VS_MAX_FPM);
// Readout baselines just outside the tape's outline, which runs 10 px beyond the scale ends.
const READOUT_CLIMB_Y = VS_TOP_Y - 16, READOUT_DESCENT_Y = VS_BOTTOM_Y + 28;

export class VsTape {
  build(svg, defs) {
    const g = el("g", { id: "vs-tape" }, svg);
    const top = VS_TOP_Y, bot = VS_BOTTOM_Y;
    el("path", { d: `M ${V.x} ${top - 10} h ${V.width - 16} l 16 30 v ${bot - top - 40} ` +
                    `l -16 30 h ${-(V.width - 16)} z`, fill: "#333a44", stroke: "#fff", "stroke-width": 1 }, g);
    for (const f of [-6000, -2000, -1500, -1000, -500, 0, 500, 1000, 1500, 2000, 6000]) {
      const y = S.vsToY(f);
      const major = f % 1000 === 0 && f !== 0;
      el("line", { x1: V.x + 12, y1: y, x2: V.x + (major ? 24 : 18), y2: y, stroke: "#fff", "stroke-width": 2 }, g);
      if (major) {
        textEl({ x: V.x + 28, y: y + 6, fill: "#fff", "font-size": 15 }, g, String(Math.abs(f) / 1000));
      }
    }
    this.bands = el("g", { id: "vs-bands" }, g);
    this.red = bandPool(this.bands, "barber-red", V.x, 10, "url(#barber-red)", 4);
    this.amber = bandPool(this.bands, "amber", V.x + 1, 4, "#ffbf00", 4);
    // Needle from a pivot right of the tape (A32NX style), clipped to the tape.
    this.needle = el("line", { id: "vs-needle", x1: V.x + V.width + 30, y1: V.yCenter, x2: V.x + 12,
                               y2: V.yCenter, stroke: "#00e000", "stroke-width": 3,
                               "clip-path": clipRect(defs, "vs-clip", V.x, top - 10, V.width, bot - top + 20) }, g);
    this.readout = textEl({ id: "vs-readout", x: V.x + V.width / 2, y: READOUT_CLIMB_Y, fill: "#00e000",
                            "font-size": 16, "text-anchor": "middle" }, g, "");
  }

  /** @param {import("../frame.js").Frame} frame */
  update(frame) {
    const vs = frame.state.vs_fpm;
    this.needle.setAttribute("y2", S.vsToY(vs).toFixed(2));
    setText(this.readout, Math.abs(vs) >= 400 ? String(Math.round(vs / 50) * 50) : "");
    const y = String(vs < 0 ? READOUT_DESCENT_Y : READOUT_CLIMB_Y);
    if (this.readout.getAttribute("y") !== y) this.readout.setAttribute("y", y);
    const listed = hasInstrument(frame, "vs_tape");
    this.red.update(listed ? frame.vs_tape.red : NO_BANDS, S.vsToY, -VS_MAX_FPM, VS_MAX_FPM);
    this.amber.update(listed ? frame.vs_tape.amber : NO_BANDS, S.vsToY, -VS_MAX_FPM, VS_MAX_FPM);
  }

  /** @param {import("../pfd.js").Validity} v */
  validity(v) {
    show(this.bands, v.limits);
  }
}
