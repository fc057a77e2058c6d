// Parts shared by the vertical tapes: the moving scale with a recycled pool of ticks (FBW
// VerticalTape pattern) and a pool of band rectangles, both updated in place per frame.

import "../scales.js";   // a plain script defining window.PFDScales (see its header)
import { clipRect, el, setText, show, textEl } from "../svg.js";

const S = window.PFDScales;

// Half the height of a tick label (17 px font, centred on its tick): a label whose tick lies closer
// than this to the tape's ends would be cut by the clip window, so it is not written at all.
const LABEL_HALF_PX = 11;
// Half the height of the readout boxes drawn over the tapes' centres: a label that would reach under
// the box is not written either, so that no label shows half-covered at a box's edge.
export const READOUT_HALF_PX = 18;

/**
 * A tape's frame, its clip window (`inner`, which moves under a fixed readout) and nTicks ticks.
 * @returns {{g: SVGGElement, inner: SVGGElement, geo: object, ticks: Array<{g: SVGGElement, text: SVGTextElement}>}}
 */
export function buildTape(svg, defs, id, geo, nTicks, labelRight) {
  const g = el("g", { id }, svg);
  const top = geo.yCenter - geo.halfHeight;
  el("rect", { x: geo.x, y: top, width: geo.width, height: 2 * geo.halfHeight,
               fill: "#333a44", stroke: "#fff", "stroke-width": 1 }, g);
  const inner = el("g", { "clip-path": clipRect(defs, `${id}-clip`, geo.x, top, geo.width, 2 * geo.halfHeight) }, g);
  const ticks = [];
  for (let i = 0; i < nTicks; i++) {
    const tg = el("g", {}, inner);
    const x0 = labelRight ? geo.x : geo.x + geo.width;
    const dx = labelRight ? 12 : -12;
    el("line", { x1: x0, y1: 0, x2: x0 + dx, y2: 0, stroke: "#fff", "stroke-width": 2 }, tg);
    // Labels lie inside the readout box's width, so that the box covers the one behind it whole.
    const t = textEl({ class: "tape-label", x: labelRight ? geo.x + 18 : geo.x + geo.width - 26, y: 6,
                       fill: "#fff", "font-size": 17, "text-anchor": labelRight ? "start" : "end" }, tg, "");
    ticks.push({ g: tg, text: t });
  }
  return { g, inner, geo, ticks };
}

// Ticks every `step` about `centre`, labelled every `labelStep` (negative values too: an altitude
// below the datum), except where the label would be cut at the tape's ends or by the readout box.
export function updateTicks(tape, centre, step, labelStep, toY) {
  const first = Math.floor(centre / step) * step - step * Math.floor(tape.ticks.length / 2);
  const { yCenter, halfHeight } = tape.geo;
  for (let i = 0; i < tape.ticks.length; i++) {
    const tk = tape.ticks[i];
    const v = first + i * step;
    const y = toY(v, centre);
    tk.g.setAttribute("transform", `translate(0 ${y.toFixed(2)})`);
    const d = Math.abs(y - yCenter);
    const whole = d <= halfHeight - LABEL_HALF_PX && d >= READOUT_HALF_PX + LABEL_HALF_PX;
    setText(tk.text, whole && v % labelStep === 0 ? String(v) : "");
  }
}

// The bands of a tape whose instrument the frame does not list (frame.instruments): none drawn.
export const NO_BANDS = Object.freeze([]);

// A pool of band rectangles; band i of the frame is drawn by element i (data-index).
export function bandPool(parent, cls, x, width, fill, size) {
  const els = [];
  const grow = () => els.push(el("rect", { class: `band ${cls}`, "data-index": els.length, x, width,
                                           y: 0, height: 0, fill, display: "none" }, parent));
  while (els.length < size) grow();
  return {
    update(bands, toY, wLo, wHi) {
      while (els.length < bands.length) grow();   // only up to the largest band count ever seen
      for (let i = 0; i < els.length; i++) {
        const c = i < bands.length ? S.clampBand(bands[i], wLo, wHi) : null;
        if (c === null) { show(els[i], false); continue; }
        const yTop = toY(c[1]), yBot = toY(c[0]);
        els[i].setAttribute("y", yTop.toFixed(2));
        els[i].setAttribute("height", (yBot - yTop).toFixed(2));
        show(els[i], true);
      }
    },
  };
}
