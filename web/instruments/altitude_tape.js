// Altitude tape (right of the attitude indicator) with its readout, rounded to 10 ft.

import "../scales.js";   // a plain script defining window.PFDScales (see its header)
import { el, setText, textEl } from "../svg.js";
import { buildTape, updateTicks } from "./tape.js";

const S = window.PFDScales;
const AL = S.ALT;

export class AltitudeTape {
  build(svg, defs) {
    this.tape = buildTape(svg, defs, "alt-tape", AL, 11, true);
    const box = el("g", {}, this.tape.g);
    el("path", { d: `M ${AL.x + AL.width + 4} ${AL.yCenter - 18} h -80 l -10 18 l 10 18 h 80 z`,
                 fill: "#000", stroke: "#fff", "stroke-width": 2 }, box);
    this.readout = textEl({ id: "alt-readout", x: AL.x + AL.width - 2, y: AL.yCenter + 8, fill: "#fff",
                            "font-size": 22, "text-anchor": "end" }, box, "----");
  }

  /** @param {import("../frame.js").Frame} frame */
  update(frame) {
    const alt = frame.state.altitude_ft;
    updateTicks(this.tape, alt, AL.tickFt, AL.labelFt, S.altToY);
    setText(this.readout, String(Math.round(alt / 10) * 10));
  }
}
