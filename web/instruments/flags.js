// Red failure flags and the amber caution (seed 000 Sec. 3): ENV, SPD LIM and V/S LIM replace the
// envelope overlays while they are not valid (status `failed`, or no frame for the staleness
// limit), ATT while the frame has no attitude, ENV DEGRADED over valid but `degraded` limits, and
// GROUND CONTACT once the flight has ended on the terrain. Every flag sits where no scale label
// can be: the tape flags above their tapes (between the mode row and the tapes), the others in the
// attitude area clear of the bank scale and of the pitch ladder's drawn rungs (attitude.js).

import "../scales.js";   // a plain script defining window.PFDScales (see its header)
import { hasAttitude } from "../frame.js";
import { el, show, textEl } from "../svg.js";

const S = window.PFDScales;
const B = S.BANK, SP = S.SPEED, V = S.VS;
const RED = "#ff2020", AMBER = "#ffbf00";
const ABOVE_TAPES_Y = 54;     // below the mode row (ends at 50), above the V/S readout of a climb

function flag(svg, id, x, y, w, label, colour) {
  const g = el("g", { id, class: "flag", display: "none" }, svg);
  el("rect", { x, y, width: w, height: 24, fill: "#000", stroke: colour, "stroke-width": 2 }, g);
  textEl({ x: x + w / 2, y: y + 18, fill: colour, "font-size": 17, "font-weight": "bold",
           "text-anchor": "middle" }, g, label);
  return g;
}

export class Flags {
  build(svg) {
    this.env = flag(svg, "flag-env", B.cx - 150, 96, 60, "ENV", RED);
    this.spd = flag(svg, "flag-spd", SP.x + 4, ABOVE_TAPES_Y, SP.width - 8, "SPD LIM", RED);
    this.vs = flag(svg, "flag-vs", V.x - 16, ABOVE_TAPES_Y, 84, "V/S LIM", RED);
    this.att = flag(svg, "flag-att", B.cx + 90, 96, 60, "ATT", RED);
    this.ground = flag(svg, "flag-ground", B.cx - 100, 412, 200, "GROUND CONTACT", RED);
    this.caution = flag(svg, "caution-env", B.cx - 70, 444, 140, "ENV DEGRADED", AMBER);
  }

  /** @param {import("../frame.js").Frame} frame */
  update(frame) {
    show(this.att, !hasAttitude(frame));
    show(this.ground, frame.state.ground_contact);
  }

  /** @param {import("../pfd.js").Validity} v */
  validity(v) {
    show(this.env, !v.limits); show(this.spd, !v.limits); show(this.vs, !v.limits);
    show(this.caution, v.degraded);
  }
}
