// Top line of the PFD: the link state (left: LINK / NO DATA / NO LINK) and where the limits come
// from (right: coefficient source, envelope source and envelope age).

import { setText, textEl } from "../svg.js";

export class StatusLine {
  build(svg) {
    this.link = textEl({ id: "link-status", x: 12, y: 32, fill: "#ff2020", "font-size": 16 }, svg, "NO LINK");
    this.source = textEl({ id: "env-source", x: 748, y: 32, fill: "#8fd8ff", "font-size": 14,
                           "text-anchor": "end" }, svg, "");
  }

  /** @param {import("../frame.js").Frame} frame */
  update(frame) {
    const age = frame.envelope_age_s === null ? "--" : `${frame.envelope_age_s.toFixed(1)} s`;
    setText(this.source, `${frame.source} ${frame.envelope_source || ""} ${age}`);
  }

  /** @param {import("../pfd.js").Validity} v */
  validity(v) {
    setText(this.link, v.link);
    const colour = v.link === "LINK" ? "#00e000" : "#ff2020";
    if (this.link.getAttribute("fill") !== colour) this.link.setAttribute("fill", colour);
  }
}
