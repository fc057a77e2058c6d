// Attitude indicator (seed 000 Fig. 7): sky, ground and pitch ladder turn with -phi and move with
// theta. The bank pointer is the bank scale's (bank_scale.js): it turns with phi only.

import "../scales.js";   // a plain script defining window.PFDScales (see its header)
import { hasAttitude } from "../frame.js";
import { clipRect, el, show, textEl } from "../svg.js";

const S = window.PFDScales;
const B = S.BANK;
const PITCH_PX_PER_DEG = S.PITCH.pxPerDeg;
// Rungs within this distance of the aircraft symbol are drawn, each whole or not at all, so that
// neither a rung nor its label is ever cut (+-20.8 deg: inside the bank arc at any bank).
const LADDER_HALF_PX = S.PITCH.ladderHalfPx;
// The attitude display's window; the pitch-limit symbols, drawn on the ladder, share it.
export const AI_CLIP_ID = "ai-clip";

/**
 * The ladder's transform at pitch theta and bank phi (deg): turned with the horizon about the
 * attitude centre, moved by theta (S.pitchToPoint is the same mapping for the tests).
 */
export function ladderTransform(thetaDeg, phiDeg) {
  return `rotate(${(-phiDeg).toFixed(2)} ${B.cx} ${B.cy}) translate(0 ${(thetaDeg * PITCH_PX_PER_DEG).toFixed(2)})`;
}

export class Attitude {
  build(svg, defs) {
    const ai = el("g", { "clip-path": clipRect(defs, AI_CLIP_ID, 206, 84, 348, 392) }, svg);
    this.horizon = el("g", { id: "horizon" }, ai);
    el("rect", { x: B.cx - 1000, y: B.cy - 2000, width: 2000, height: 2000, fill: "#1f7ccf" }, this.horizon);
    el("rect", { x: B.cx - 1000, y: B.cy, width: 2000, height: 2000, fill: "#8a5a2b" }, this.horizon);
    el("line", { x1: B.cx - 1000, y1: B.cy, x2: B.cx + 1000, y2: B.cy, stroke: "#fff", "stroke-width": 2 },
       this.horizon);
    this.ladder = el("g", { id: "pitch-ladder" }, ai);
    this.rungs = [];
    for (let p = -60; p <= 60; p += 2.5) {
      if (p === 0 || (Math.abs(p) > 20 && p % 10 !== 0)) continue;
      const rung = el("g", { class: "rung", "data-pitch": p }, this.ladder);
      const y = B.cy - p * PITCH_PX_PER_DEG;
      const half = p % 10 === 0 ? 40 : (p % 5 === 0 ? 22 : 10);
      el("line", { x1: B.cx - half, y1: y, x2: B.cx + half, y2: y, stroke: "#fff", "stroke-width": 2 }, rung);
      if (p % 10 === 0) {
        for (const side of [-1, 1]) {
          textEl({ x: B.cx + side * (half + 14), y: y + 5, fill: "#fff", "font-size": 14,
                   "text-anchor": "middle" }, rung, String(Math.abs(p)));
        }
      }
      this.rungs.push({ g: rung, pitch: p });
    }
    this.showRungs(0);    // the level horizon drawn before the first attitude
  }

  showRungs(thetaDeg) {
    for (const r of this.rungs) show(r.g, Math.abs(r.pitch - thetaDeg) * PITCH_PX_PER_DEG <= LADDER_HALF_PX);
  }

  /** @param {import("../frame.js").Frame} frame */
  update(frame) {
    // No attitude in the frame (sensor dropout): keep the last horizon (flags.js shows ATT).
    if (!hasAttitude(frame)) return;
    const theta = frame.state.theta_deg;
    const tf = ladderTransform(theta, frame.state.phi_deg);
    this.horizon.setAttribute("transform", tf);
    this.ladder.setAttribute("transform", tf);
    this.showRungs(theta);
  }
}
