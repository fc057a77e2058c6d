// SVG helpers shared by the PFD instruments: elements are created once at build time and then
// changed in place (attribute and text-node updates only), so that a frame allocates no DOM nodes.

export const SVGNS = "http://www.w3.org/2000/svg";

export function el(tag, attrs, parent) {
  const e = document.createElementNS(SVGNS, tag);
  for (const k in attrs) e.setAttribute(k, attrs[k]);
  if (parent) parent.appendChild(e);
  return e;
}

export function textEl(attrs, parent, text) {
  const t = el("text", attrs, parent);
  t.appendChild(document.createTextNode(text || ""));
  return t;
}

// Update a text element's string without replacing its text node.
export function setText(t, s) {
  const n = t.firstChild;
  if (n.nodeValue !== s) n.nodeValue = s;
}

// `display` rather than `visibility`: a hidden group must hide its children whatever they say.
export function show(e, visible) {
  const v = visible ? "inline" : "none";
  if (e.getAttribute("display") !== v) e.setAttribute("display", v);
}

// A rectangular clip path in `defs`; returns the value for a `clip-path` attribute.
export function clipRect(defs, id, x, y, w, h) {
  const c = el("clipPath", { id }, defs);
  el("rect", { x, y, width: w, height: h }, c);
  return `url(#${id})`;
}

// The red/black barber pattern of the manoeuvring-envelope bands, `fill: url(#<id>)`.
export function barberPattern(defs, id, colour) {
  const p = el("pattern", { id, patternUnits: "userSpaceOnUse", width: 12, height: 12,
                            patternTransform: "rotate(45)" }, defs);
  el("rect", { x: 0, y: 0, width: 12, height: 12, fill: "#000" }, p);
  el("rect", { x: 0, y: 0, width: 6, height: 12, fill: colour }, p);
}
