// Flight-mode annunciator row across the top of the PFD (Airbus FMA layout: one column per mode,
// engaged modes green): the autopilot's speed, vertical and lateral modes from the frame's
// `modes`, then where the limits come from (envelope source; coefficient source and envelope age)
// and the envelope status with the link state (LINK / NO DATA / NO LINK) below it.

import { el, setText, textEl } from "../svg.js";

const GREEN = "#00e000", AMBER = "#ffbf00", RED = "#ff2020", CYAN = "#8fd8ff", WHITE = "#fff";
const TOP = 4, HEIGHT = 46, LEFT = 8, WIDTH = 744, COLUMNS = 5;
const COL_W = WIDTH / COLUMNS;
const ENVELOPE = { exact: "ENV EXACT", database: "ENV DB", coarse: "ENV COARSE" };
const STATUS = { ok: ["ENV OK", GREEN], degraded: ["ENV DEGRADED", AMBER], failed: ["ENV FAILED", RED] };

function setFill(e, colour) {
  if (e.getAttribute("fill") !== colour) e.setAttribute("fill", colour);
}

export class Fma {
  build(svg) {
    const g = el("g", { id: "fma" }, svg);
    for (let i = 1; i < COLUMNS; i++) {
      const x = LEFT + i * COL_W;
      el("line", { x1: x, y1: TOP, x2: x, y2: TOP + HEIGHT, stroke: "#5a6472", "stroke-width": 2 }, g);
    }
    const cell = (col, row, id, colour, size) => textEl(
      { id, class: "fma-text", x: LEFT + (col + 0.5) * COL_W, y: TOP + (row === 0 ? 19 : 39), fill: colour,
        "font-size": size, "text-anchor": "middle" }, g, "");
    this.speed = cell(0, 0, "fma-speed", GREEN, 18);
    this.vertical = cell(1, 0, "fma-vertical", GREEN, 18);
    this.lateral = cell(2, 0, "fma-lateral", GREEN, 18);
    this.envelope = cell(3, 0, "fma-envelope", CYAN, 16);
    this.source = cell(3, 1, "env-source", WHITE, 13);
    this.status = cell(4, 0, "fma-status", WHITE, 16);
    this.link = cell(4, 1, "link-status", RED, 14);
    setText(this.link, "NO LINK");
  }

  /** @param {import("../frame.js").Frame} frame */
  update(frame) {
    const m = frame.modes;
    setText(this.speed, m.speed || "");
    setFill(this.speed, m.speed === "SPD PROT" ? AMBER : GREEN);   // the protection overrides the selection
    setText(this.vertical, m.vertical || "");
    setText(this.lateral, m.lateral || "");
    setText(this.envelope, ENVELOPE[frame.envelope_source] || "ENV ----");
    const age = frame.envelope_age_s === null ? "--" : `${frame.envelope_age_s.toFixed(1)} s`;
    setText(this.source, `${frame.source.toUpperCase()} ${age}`);
    const [text, colour] = STATUS[frame.status];
    setText(this.status, text);
    setFill(this.status, colour);
  }

  /** @param {import("../pfd.js").Validity} v */
  validity(v) {
    setText(this.link, v.link);
    setFill(this.link, v.link === "LINK" ? GREEN : RED);
  }
}
