// Fixed bank scale above the attitude indicator with its pointer and the bank limits of the frame:
// red barber arcs from +-phi_max to the end of the scale (stall in the turn, seed 000 Sec. 2.4,
// eq. 29) and amber marks at +-bank.amber_deg (the static 35 deg of seed 000 Sec. 3). Both, and the
// pointer's amber at the caution, only for frames listing "bank" in their instruments (the RCAM's
// V-gamma envelope; not the Citation's reduced sets): otherwise the scale and a white pointer alone.

import "../scales.js";   // a plain script defining window.PFDScales (see its header)
import { hasAttitude, hasInstrument } from "../frame.js";
import { el, show } from "../svg.js";

const S = window.PFDScales;
const B = S.BANK;
const WHITE = "#fff", AMBER = "#ffbf00";

function arcPath(fromDeg, toDeg) {
  const a = S.bankToPoint(fromDeg), b = S.bankToPoint(toDeg);
  const sweep = toDeg > fromDeg ? 0 : 1;
  return `M ${a.x.toFixed(2)} ${a.y.toFixed(2)} A ${B.radius} ${B.radius} 0 0 ${sweep} ${b.x.toFixed(2)} ${b.y.toFixed(2)}`;
}

export class BankScale {
  build(svg) {
    // Index at 0, ticks at +-10/20/30/45/60 deg (long at 30 and 60).
    const scale = el("g", { id: "bank-scale" }, svg);
    el("path", { d: `M ${B.cx} ${B.cy - B.radius} l -8 -14 h 16 z`, fill: WHITE }, scale);
    for (const side of [-1, 1]) {
      const a = S.bankToPoint(side * B.scaleEndDeg), b = S.bankToPoint(0);
      el("path", { d: `M ${b.x} ${b.y} A ${B.radius} ${B.radius} 0 0 ${side > 0 ? 0 : 1} ${a.x} ${a.y}`,
                   fill: "none", stroke: WHITE, "stroke-width": 2 }, scale);
      for (const t of B.ticksDeg) {
        const len = t === 30 || t === 60 ? 18 : 11;
        const p0 = S.bankToPoint(side * t), p1 = S.bankToPoint(side * t, B.radius + len);
        el("line", { x1: p0.x, y1: p0.y, x2: p1.x, y2: p1.y, stroke: WHITE, "stroke-width": 3 }, scale);
      }
    }
    // Sky pointer, tip on the arc: it turns about the attitude centre by the bank alone (as the
    // horizon turns), never with pitch, so it always points at the bank on the fixed scale.
    this.pointer = el("path", { id: "bank-pointer", d: `M ${B.cx} ${B.cy - B.radius + 2} l -9 16 h 18 z`,
                                fill: "none", stroke: WHITE, "stroke-width": 2 }, scale);
    this.red = el("g", { id: "bank-red" }, svg);
    this.arcs = [-1, 1].map((side) => {
      const g = el("g", { class: "bank-arc", "data-side": side }, this.red);
      const base = el("path", { fill: "none", stroke: "#000", "stroke-width": 9 }, g);
      const red = el("path", { class: "barber-red", fill: "none", stroke: "#ff2020",
                               "stroke-width": 9, "stroke-dasharray": "5 5" }, g);
      return { side, g, base, red };
    });
    this.amber = el("g", { id: "bank-amber" }, svg);
    this.amberMarks = [-1, 1].map(
      () => el("line", { class: "amber bank-amber-mark", stroke: AMBER, "stroke-width": 5 }, this.amber));
  }

  /** @param {import("../frame.js").Frame} frame */
  update(frame) {
    const listed = hasInstrument(frame, "bank");
    this.updatePointer(frame, listed);
    show(this.amber, listed);
    const amberDeg = frame.bank.amber_deg;
    for (let i = 0; listed && i < 2; i++) {
      const side = i === 0 ? -1 : 1;
      const p0 = S.bankToPoint(side * amberDeg), p1 = S.bankToPoint(side * amberDeg, B.radius + 14);
      const m = this.amberMarks[i];
      m.setAttribute("x1", p0.x.toFixed(2)); m.setAttribute("y1", p0.y.toFixed(2));
      m.setAttribute("x2", p1.x.toFixed(2)); m.setAttribute("y2", p1.y.toFixed(2));
    }
    // phi_max_deg is null while no bank limit is known; the arcs are then not drawn, nor unlisted.
    const phiMax = !listed || frame.bank.phi_max_deg === null ? Infinity : Math.abs(frame.bank.phi_max_deg);
    for (const arc of this.arcs) {
      const visible = phiMax < B.scaleEndDeg;
      show(arc.g, visible);
      if (visible) {
        const d = arcPath(arc.side * phiMax, arc.side * B.scaleEndDeg);
        arc.base.setAttribute("d", d);
        arc.red.setAttribute("d", d);
      }
    }
  }

  // Without attitude (sensor dropout) the pointer keeps its last bank, white (flags.js shows ATT);
  // filled amber at or beyond the bank caution (where the frame has bank limits: `listed`).
  updatePointer(frame, listed) {
    const attitude = hasAttitude(frame);
    if (attitude) {
      this.pointer.setAttribute("transform", `rotate(${(-frame.state.phi_deg).toFixed(2)} ${B.cx} ${B.cy})`);
    }
    const colour = listed && attitude && Math.abs(frame.state.phi_deg) >= frame.bank.amber_deg ? AMBER : WHITE;
    if (this.pointer.getAttribute("stroke") !== colour) {
      this.pointer.setAttribute("stroke", colour);
      this.pointer.setAttribute("fill", colour === WHITE ? "none" : colour);
    }
  }

  /** @param {import("../pfd.js").Validity} v */
  validity(v) {
    show(this.red, v.limits);
  }
}
