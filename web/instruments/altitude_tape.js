// Altitude tape (right of the attitude indicator) with its readout rounded to 10 ft, the selected
// altitude above it (cyan, as a selected target on Airbus) and the baro setting below it: STD,
// because the simulator flies the ISA, whose sea-level pressure is 1013.25 hPa, and the altitude
// in the frame is that ISA altitude.

import "../scales.js";   // a plain script defining window.PFDScales (see its header)
import { el, setText, textEl } from "../svg.js";
import { READOUT_HALF_PX, buildTape, updateTicks } from "./tape.js";

const S = window.PFDScales;
const AL = S.ALT;
const CYAN = "#8fd8ff";
const TOP = AL.yCenter - AL.halfHeight, BOTTOM = AL.yCenter + AL.halfHeight;

export class AltitudeTape {
  build(svg, defs) {
    this.tape = buildTape(svg, defs, "alt-tape", AL, 11, true);
    const box = el("g", {}, this.tape.g);
    const h = READOUT_HALF_PX;
    el("path", { d: `M ${AL.x + AL.width + 4} ${AL.yCenter - h} h -80 l -10 ${h} l 10 ${h} h 80 z`,
                 fill: "#000", stroke: "#fff", "stroke-width": 2 }, box);
    this.readout = textEl({ id: "alt-readout", x: AL.x + AL.width - 2, y: AL.yCenter + 8, fill: "#fff",
                            "font-size": 22, "text-anchor": "end" }, box, "----");
    const mid = AL.x + AL.width / 2;
    this.selected = textEl({ id: "selected-alt", x: mid, y: TOP - 12, fill: CYAN, "font-size": 20,
                             "text-anchor": "middle" }, this.tape.g, "");
    el("rect", { x: mid - 24, y: BOTTOM + 8, width: 48, height: 24, fill: "#000", stroke: CYAN,
                 "stroke-width": 1.5 }, this.tape.g);
    textEl({ id: "baro-setting", x: mid, y: BOTTOM + 27, fill: CYAN, "font-size": 18, "text-anchor": "middle" },
           this.tape.g, "STD");
    textEl({ id: "baro-note", x: mid, y: BOTTOM + 50, fill: "#9aa6b4", "font-size": 12, "text-anchor": "middle" },
           this.tape.g, "ISA 1013 hPa");
  }

  /** @param {import("../frame.js").Frame} frame */
  update(frame) {
    const alt = frame.state.altitude_ft;
    updateTicks(this.tape, alt, AL.tickFt, AL.labelFt, S.altToY);
    setText(this.readout, String(Math.round(alt / 10) * 10));
    const sel = frame.modes.selected_altitude_ft;
    setText(this.selected, sel === null ? "" : String(Math.round(sel / 10) * 10));   // null: FPA, nothing selected
  }
}
