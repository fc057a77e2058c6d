// Heading tape below the attitude indicator (Airbus layout): a scale moving under a fixed yellow
// lubber line, ticks every 5 deg and labels every 10 deg in tens of degrees. The heading is true
// heading (the simulator has no magnetic model), marked TRU as Airbus marks a true reference.

import "../scales.js";   // a plain script defining window.PFDScales (see its header)
import { clipRect, el, setText, show, textEl } from "../svg.js";

const S = window.PFDScales;
const H = S.HDG;
const N_TICKS = Math.ceil(H.width / (H.tickDeg * H.pxPerDeg)) + 2;
const LABEL_HALF_PX = 12;    // a label closer than this to the tape's ends would be cut: not written

export class HeadingTape {
  build(svg, defs) {
    const g = el("g", { id: "heading-tape" }, svg);
    el("rect", { x: H.x, y: H.y, width: H.width, height: H.height, fill: "#333a44", stroke: "#fff",
                 "stroke-width": 1 }, g);
    const inner = el("g", { "clip-path": clipRect(defs, "heading-clip", H.x, H.y, H.width, H.height) }, g);
    this.scale = el("g", {}, inner);
    this.ticks = [];
    for (let i = 0; i < N_TICKS; i++) {
      const tg = el("g", {}, this.scale);
      const line = el("line", { x1: 0, y1: H.y, x2: 0, y2: H.y + 8, stroke: "#fff", "stroke-width": 2 }, tg);
      const text = textEl({ class: "heading-label", x: 0, y: H.y + 30, fill: "#fff", "font-size": 17,
                            "text-anchor": "middle" }, tg, "");
      this.ticks.push({ g: tg, line, text });
    }
    el("line", { id: "heading-lubber", x1: H.xCenter, y1: H.y - 6, x2: H.xCenter, y2: H.y + 18,
                 stroke: "#ffd800", "stroke-width": 4 }, g);
    textEl({ x: H.x - 6, y: H.y + 30, fill: "#8fd8ff", "font-size": 13, "text-anchor": "end" }, g, "TRU");
  }

  /** @param {import("../frame.js").Frame} frame */
  update(frame) {
    const hdg = frame.state.heading_deg;
    show(this.scale, hdg !== null);      // null: no heading known (an `sfe limits` frame)
    if (hdg === null) return;
    const first = Math.floor(hdg / H.tickDeg) * H.tickDeg - H.tickDeg * Math.floor(N_TICKS / 2);
    for (let i = 0; i < N_TICKS; i++) {
      const tk = this.ticks[i];
      const v = ((first + i * H.tickDeg) % 360 + 360) % 360;
      const x = S.headingToX(v, hdg);
      tk.g.setAttribute("transform", `translate(${x.toFixed(2)} 0)`);
      const major = v % H.labelDeg === 0;
      tk.line.setAttribute("y2", H.y + (major ? 12 : 7));
      const whole = Math.abs(x - H.xCenter) <= H.width / 2 - LABEL_HALF_PX;
      setText(tk.text, major && whole ? String(v / 10) : "");
    }
  }
}
