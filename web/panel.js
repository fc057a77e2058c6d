// Side panel beside the PFD: scenario list and start (GET/POST /api/scenario[s]), single-event
// injection (POST /api/inject), reset (POST /api/reset), and a readout of the identified
// coefficients with their sigma and of the aircraft, its damage, the envelope source, status and
// age from the frames.
// Where the server needs a control token (/api/health token_required), the panel shows a token
// field: the token is entered once, kept in sessionStorage (this tab only, gone when it closes)
// and sent as `Authorization: Bearer`, never in a URL.
// pfd.js calls loadScenarios() (which also refreshes the 3-D viewer link) on every (re)connection
// and update(frame) at 5 Hz.
"use strict";

const PFDPanel = (() => {
  const $ = (id) => document.getElementById(id);

  function setText(e, s) {
    if (e.firstChild === null) e.appendChild(document.createTextNode(""));
    if (e.firstChild.nodeValue !== s) e.firstChild.nodeValue = s;
  }

  function report(msg, ok) {
    const st = $("cmd-status");
    setText(st, msg);
    st.className = ok ? "hint" : "hint status-failed";
  }

  const TOKEN_KEY = "sfe.token";

  function controlHeaders() {
    const headers = { "Content-Type": "application/json" };
    const token = sessionStorage.getItem(TOKEN_KEY);
    if (token) headers.Authorization = `Bearer ${token}`;
    return headers;
  }

  function wireToken() {
    const input = $("token");
    input.value = sessionStorage.getItem(TOKEN_KEY) || "";
    input.addEventListener("change", () => {
      const token = input.value.trim();
      if (token) sessionStorage.setItem(TOKEN_KEY, token);
      else sessionStorage.removeItem(TOKEN_KEY);
    });
  }

  async function post(path, body) {
    try {
      const r = await fetch(path, {
        method: "POST", headers: controlHeaders(),
        body: body === undefined ? undefined : JSON.stringify(body),
      });
      const text = await r.text();
      const hint = r.status === 401 ? " (enter the control token printed by sfe serve)" : "";
      report(`${path}: ${r.status} ${r.ok ? "ok" : text}${hint}`, r.ok);
      return r.ok;
    } catch (err) {
      report(`${path}: ${err}`, false);
      return false;
    }
  }

  // The 3-D viewer's address comes from /api/health: null while it starts (about 2 s after the
  // server; asked again every 2 s, 15 times at most) and when it is off. The same answer says
  // whether the token field is needed.
  async function loadViewerLink(tries = 15) {
    const a = $("viewer-link");
    let url = null;
    try {
      const health = await (await fetch("/api/health")).json();
      url = health.viewer_url;
      $("token-row").hidden = !health.token_required;
    } catch (err) {
      url = null;
    }
    if (url) a.href = url;
    a.hidden = !url;
    if (!url && tries > 1) setTimeout(() => loadViewerLink(tries - 1), 2000);
  }

  async function loadScenarios() {
    loadViewerLink();
    const list = $("scenario-list");
    try {
      const r = await fetch("/api/scenarios");
      const body = await r.json();
      const items = Array.isArray(body) ? body : body.scenarios;
      list.replaceChildren();
      for (const sc of items) {
        const li = document.createElement("li");
        const b = document.createElement("button");
        b.textContent = sc.name;
        b.dataset.scenario = sc.name;
        const d = document.createElement("span");
        d.className = "desc";
        d.textContent = sc.description || "";
        if (sc.flyable === false) {
          // another aircraft's scenario: listed, not startable here (the server would answer 422)
          b.disabled = true;
          b.title = `a ${sc.aircraft} scenario: this server does not fly it (offline only)`;
        } else {
          b.addEventListener("click", () => post("/api/scenario", { name: sc.name }));
        }
        li.append(b, d);
        list.append(li);
      }
    } catch (err) {
      report(`/api/scenarios: ${err}`, false);
    }
  }

  function numberInput(id) {
    return parseFloat($(id).value);
  }

  function wireButtons() {
    // Icing of seed 000 Sec. 4.1.1: all lift coefficients -20 %, all drag coefficients +20 %.
    $("inject-icing").addEventListener("click",
      () => post("/api/inject", { kind: "aero_scale", lift: 0.8, drag: 1.2 }));
    $("inject-alpha").addEventListener("click",
      () => post("/api/inject", { kind: "alpha_max", alpha_max_deg: numberInput("alpha-max-deg") }));
    $("inject-stab").addEventListener("click",
      () => post("/api/inject", { kind: "stabilizer", i_h_deg: numberInput("i-h-deg") }));
    // seed 001: the top of the Citation's fin lost, applied at once
    $("inject-tail-loss").addEventListener("click",
      () => post("/api/inject", { kind: "tail_loss", percent: numberInput("tail-loss-percent") }));
    $("inject-thrust").addEventListener("click",
      () => post("/api/inject", { kind: "thrust_limit", max_fraction: numberInput("thrust-fraction") }));
    $("reset").addEventListener("click", () => post("/api/reset"));
  }

  // Coefficient rows are built when the set of names changes and updated in place otherwise.
  let coefRows = new Map();

  function coefficientRows(coefs) {
    const names = Object.keys(coefs).filter((k) => k !== "sigma");
    if (names.length === coefRows.size && names.every((n) => coefRows.has(n))) return;
    const body = $("coef-table").tBodies[0];
    body.replaceChildren();
    coefRows = new Map();
    for (const n of names) {
      const tr = document.createElement("tr");
      const cells = [n, "", ""].map((s) => {
        const td = document.createElement("td");
        td.appendChild(document.createTextNode(s));
        tr.appendChild(td);
        return td;
      });
      body.appendChild(tr);
      coefRows.set(n, cells);
    }
  }

  function fmt(x) {
    return typeof x === "number" && Number.isFinite(x) ? x.toPrecision(4) : "–";
  }

  const AIRCRAFT = { rcam: "RCAM", 737: "Boeing 737", citation: "Cessna Citation II" };

  // "tail loss 50 % (known); estimated 50.3 ± 1.3 % (48-53)": the fin span lost (whole percent, or
  // one decimal), how it is known, and the loss estimated from the data with its 95 % interval.
  function damageLabel(d) {
    if (d === null) return "none";
    const known = `tail loss ${Number(d.tail_loss_percent.toFixed(1))} % (${d.source})`;
    if (d.estimated_percent === null || d.estimated_percent === undefined) return `${known}; estimate: no data yet`;
    const [lo, hi] = d.estimated_interval_percent;
    return `${known}; estimated ${d.estimated_percent.toFixed(1)} ± ${d.estimated_sigma_percent.toFixed(1)} %` +
           ` (${lo.toFixed(0)}-${hi.toFixed(0)})`;
  }

  function eventLabel(e) {
    return typeof e === "string" ? e : (e.kind || JSON.stringify(e));
  }

  // The injections the flown aircraft takes: the Citation's tail loss, the V-gamma aircraft's
  // airframe changes (the server refuses the others with 422); rows without data-events are common.
  let eventsShown = null;

  function showEventRows(aircraft) {
    const kind = aircraft === "citation" ? "citation" : "vgamma";
    if (kind === eventsShown) return;
    eventsShown = kind;
    for (const row of document.querySelectorAll("[data-events]")) row.hidden = row.dataset.events !== kind;
  }

  function update(f) {
    showEventRows(f.aircraft);
    setText($("aircraft"), AIRCRAFT[f.aircraft] || f.aircraft);
    setText($("damage"), damageLabel(f.damage));
    const st = $("env-status");
    setText(st, f.status);
    const cls = `status-${f.status}`;
    if (st.className !== cls) st.className = cls;
    setText($("env-reasons"), (f.status_reasons || []).join("; ") || "–");
    setText($("env-source-panel"), `${f.source}${f.envelope_source ? ` / ${f.envelope_source}` : ""}`);
    setText($("env-age"), f.envelope_age_s === null ? "–" : `${f.envelope_age_s.toFixed(2)} s`);
    setText($("sim-time"), `${f.t_s.toFixed(1)} s`);
    const sc = f.scenario || {};
    setText($("scenario-name"), sc.name || "–");
    const ev = sc.events_applied || [];
    setText($("events-applied"), ev.length ? ev.map(eventLabel).join(", ") : "none");
    // as on the bank scale: no bank limit for a frame that does not list it (the Citation's)
    const phiMax = f.instruments.includes("bank") ? f.bank.phi_max_deg : null;
    setText($("phi-max"), phiMax === null ? "–" : `${phiMax.toFixed(1)} deg`);
    const coefs = f.coefficients || {};
    const sigma = coefs.sigma || {};
    coefficientRows(coefs);
    for (const [n, cells] of coefRows) {
      setText(cells[1], fmt(coefs[n]));
      setText(cells[2], fmt(sigma[n]));
    }
  }

  wireToken();
  wireButtons();
  return Object.freeze({ update, loadScenarios });
})();

window.PFDPanel = PFDPanel;
