// Fixed aircraft symbol at the attitude centre; drawn over the bank scale, static.

import "../scales.js";   // a plain script defining window.PFDScales (see its header)
import { el } from "../svg.js";

const B = window.PFDScales.BANK;

export class AircraftSymbol {
  build(svg) {
    const acft = el("g", { id: "aircraft-symbol", fill: "#000", stroke: "#ffd800", "stroke-width": 3 }, svg);
    el("path", { d: `M ${B.cx - 110} ${B.cy - 3} h 70 v 22 h -10 v -12 h -60 z` }, acft);
    el("path", { d: `M ${B.cx + 110} ${B.cy - 3} h -70 v 22 h 10 v -12 h 60 z` }, acft);
    el("rect", { x: B.cx - 5, y: B.cy - 5, width: 10, height: 10 }, acft);
  }
}
