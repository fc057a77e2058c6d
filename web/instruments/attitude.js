// Attitude indicator (seed 000 Fig. 7): sky, ground and pitch ladder turn with -phi and move with
// theta; the sky pointer turns with them and is amber at or beyond the bank caution.

import "../scales.js";   // a plain script defining window.PFDScales (see its header)
import { hasAttitude } from "../frame.js";
import { clipRect, el, textEl } from "../svg.js";

const S = window.PFDScales;
const B = S.BANK;
const PITCH_PX_PER_DEG = 6;

export class Attitude {
  build(svg, defs) {
    const ai = el("g", { "clip-path": clipRect(defs, "ai-clip", 206, 84, 348, 392) }, svg);
    this.horizon = el("g", { id: "horizon" }, ai);
    el("rect", { x: B.cx - 1000, y: B.cy - 2000, width: 2000, height: 2000, fill: "#1f7ccf" }, this.horizon);
    el("rect", { x: B.cx - 1000, y: B.cy, width: 2000, height: 2000, fill: "#8a5a2b" }, this.horizon);
    el("line", { x1: B.cx - 1000, y1: B.cy, x2: B.cx + 1000, y2: B.cy, stroke: "#fff", "stroke-width": 2 },
       this.horizon);
    // The ladder turns and moves like the horizon but is clipped to a window fixed to the aircraft.
    const ladderWindow = el("g", { "clip-path": clipRect(defs, "ladder-clip", B.cx - 100, B.cy - 125, 200, 250) }, ai);
    this.ladder = el("g", {}, ladderWindow);
    for (let p = -60; p <= 60; p += 2.5) {
      if (p === 0 || (Math.abs(p) > 20 && p % 10 !== 0)) continue;
      const y = B.cy - p * PITCH_PX_PER_DEG;
      const half = p % 10 === 0 ? 40 : (p % 5 === 0 ? 22 : 10);
      el("line", { x1: B.cx - half, y1: y, x2: B.cx + half, y2: y, stroke: "#fff", "stroke-width": 2 }, this.ladder);
      if (p % 10 === 0) {
        for (const side of [-1, 1]) {
          textEl({ x: B.cx + side * (half + 14), y: y + 5, fill: "#fff", "font-size": 14,
                   "text-anchor": "middle" }, this.ladder, String(Math.abs(p)));
        }
      }
    }
    // Sky pointer: turns with the horizon, so it points at the current bank on the fixed scale.
    this.bankPointer = el("path", { id: "bank-pointer",
      d: `M ${B.cx} ${B.cy - B.radius + 2} l -9 16 h 18 z`, fill: "none", stroke: "#fff",
      "stroke-width": 2 }, this.horizon);
  }

  /** @param {import("../frame.js").Frame} frame */
  update(frame) {
    // No attitude in the frame (sensor dropout): keep the last horizon (flags.js shows ATT).
    const attitude = hasAttitude(frame);
    const phi = frame.state.phi_deg;
    if (attitude) {
      const tf = `rotate(${(-phi).toFixed(2)} ${B.cx} ${B.cy}) ` +
                 `translate(0 ${(frame.state.theta_deg * PITCH_PX_PER_DEG).toFixed(2)})`;
      this.horizon.setAttribute("transform", tf);
      this.ladder.setAttribute("transform", tf);
    }
    const pointerColour = attitude && Math.abs(phi) >= frame.bank.amber_deg ? "#ffbf00" : "#fff";
    if (this.bankPointer.getAttribute("stroke") !== pointerColour) {
      this.bankPointer.setAttribute("stroke", pointerColour);
      this.bankPointer.setAttribute("fill", pointerColour === "#fff" ? "none" : pointerColour);
    }
  }
}
