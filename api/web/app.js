// api/web/app.js: the page of `shpb serve`, plain JavaScript, no framework. Four views chosen by the URL's
// hash: #/ (studies, refreshed every REFRESH_MS), #/study/ID (its DIF table, figure, exports, cancel),
// #/run/ID (scene, state, result with units, figures, run.h5) and #/submit.
// Safety: everything the server sends (study names, labels, errors) is hostile input: it reaches the
// page only as text nodes or attribute values set through the DOM (never innerHTML). The token, when the
// server asks for one (401), is kept in sessionStorage and sent only as "Authorization: Bearer ..."; files
// and figures are fetched with it and shown from blob: URLs, so it never appears in a URL.
"use strict";

const REFRESH_MS = 1500;
const TOKEN_KEY = "shpb-token";
const main = document.getElementById("main");
let timer = null;      // the current view's refresh
let viewToken = 0;     // bumps on every navigation: late answers of an old view are dropped
const blobUrls = [];   // revoked when the view changes

// ---------- small DOM helpers ----------

function el(tag, attrs, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs || {})) {
    if (v === null || v === undefined || v === false) continue;
    if (k === "class") e.className = v;
    else if (k === "text") e.textContent = v;
    else if (k.startsWith("on")) e.addEventListener(k.slice(2), v);
    else e.setAttribute(k, v === true ? "" : String(v));
  }
  for (const c of children.flat()) {
    if (c === null || c === undefined || c === false) continue;
    e.append(c instanceof Node ? c : document.createTextNode(String(c)));
  }
  return e;
}

function clear(node) { while (node.firstChild) node.removeChild(node.firstChild); return node; }

function duration(s) {
  if (s === null || s === undefined || !isFinite(s) || s < 0) return "?";
  const t = Math.round(s);
  const h = Math.floor(t / 3600), m = Math.floor(t / 60) % 60, sec = t % 60;
  const two = (n) => String(n).padStart(2, "0");
  return h > 0 ? `${h}h${two(m)}m` : `${m}m${two(sec)}s`;
}

function number(v) {
  if (typeof v !== "number") return v === null || v === undefined ? "" : String(v);
  if (Number.isInteger(v)) return String(v);
  const a = Math.abs(v);
  return a !== 0 && (a < 1e-3 || a >= 1e6) ? v.toExponential(3) : String(Number(v.toPrecision(4)));
}

// ---------- the API ----------

class HttpError extends Error {
  constructor(status, body) {
    const first = body && body.errors && body.errors[0];
    super(first ? `${first.path ? first.path + ": " : ""}${first.message}` : `HTTP ${status}`);
    this.status = status;
    this.body = body;
  }
}

function authHeaders() {
  const t = sessionStorage.getItem(TOKEN_KEY);
  return t ? { Authorization: "Bearer " + t } : {};
}

async function request(path, options = {}) {
  const res = await fetch(path, { ...options, headers: { ...(options.headers || {}), ...authHeaders() }, cache: "no-store" });
  if (res.status === 401) {
    askForToken(sessionStorage.getItem(TOKEN_KEY) ? "The token was refused." : "");
    throw new HttpError(401, await res.json().catch(() => null));
  }
  return res;
}

async function api(path, options) {
  const res = await request(path, options);
  const body = await res.json().catch(() => null);
  if (!res.ok) throw new HttpError(res.status, body);
  return body;
}

// A blob: URL of an authenticated GET (figures, downloads).
async function blobUrl(path) {
  const res = await request(path);
  if (!res.ok) throw new HttpError(res.status, await res.json().catch(() => null));
  const url = URL.createObjectURL(await res.blob());
  blobUrls.push(url);
  return url;
}

// A link that downloads `path` with the token: <a data-download> whose click fetches and saves.
function download(path, filename, label) {
  return el("a", {
    href: "#", "data-download": path, onclick: async (ev) => {
      ev.preventDefault();
      try {
        const a = el("a", { href: await blobUrl(path), download: filename });
        document.body.append(a);
        a.click();
        a.remove();
      } catch (e) {
        if (e.status !== 401) alert(`${label}: ${e.message}`);
      }
    },
  }, label);
}

function askForToken(message) {
  document.getElementById("token-form").hidden = false;
  const err = document.getElementById("token-error");
  err.hidden = !message;
  err.textContent = message || "";
  document.getElementById("token").focus();
}

document.getElementById("token-entry").addEventListener("submit", (ev) => {
  ev.preventDefault();
  const input = document.getElementById("token");
  sessionStorage.setItem(TOKEN_KEY, input.value.trim());
  input.value = "";
  document.getElementById("token-form").hidden = true;
  route();
});

// ---------- progress (shared by the list and the study view) ----------

const STATES = ["done", "failed", "running", "queued", "cancelled"];

function counts(status) {
  return el("span", { class: "counts" }, STATES.map((s) =>
    el("span", { class: "state-" + s, "data-count": s }, `${s} ${status.counts[s] || 0}`)));
}

function finishedOf(status) {
  const c = status.counts;
  return (c.done || 0) + (c.failed || 0) + (c.cancelled || 0);
}

function progress(status) {
  const finished = finishedOf(status);
  return el("span", { class: "progress" },
    el("progress", { max: status.total || 1, value: finished, "data-finished": finished, "data-total": status.total }),
    ` ${finished} / ${status.total}`);
}

function timing(status) {
  return el("span", { class: "timing" },
    el("span", { "data-elapsed": status.elapsed_s }, `elapsed ${duration(status.elapsed_s)}`), ", ",
    el("span", { "data-eta": status.eta_s === null ? "" : status.eta_s },
      status.finished ? "finished" : `ETA ${status.eta_s === null ? "?" : duration(status.eta_s)}`));
}

// ---------- views ----------

function refreshEvery(fn) {
  const mine = viewToken;
  const tick = async () => {
    if (mine !== viewToken) return;
    try {
      await fn();
      document.body.dataset.refreshes = String(Number(document.body.dataset.refreshes) + 1);
      document.getElementById("status-line").textContent = "updated " + new Date().toLocaleTimeString();
    } catch (e) {
      if (e.status !== 401) document.getElementById("status-line").textContent = "update failed: " + e.message;
    }
    if (mine === viewToken) timer = setTimeout(tick, REFRESH_MS);
  };
  tick();
}

function viewStudies() {
  document.title = "shpb: studies";
  const body = el("tbody");
  const empty = el("p", { class: "muted", id: "no-studies", hidden: true }, "No studies yet. ", el("a", { href: "#/submit" }, "Submit one."));
  const table = el("table", { id: "studies", hidden: true },
    el("thead", {}, el("tr", {}, ["id", "name", "runs", "progress", "time"].map((h) => el("th", {}, h)))), body);
  main.append(el("h1", {}, "Studies"), empty, el("div", { class: "wide-scroll" }, table));
  refreshEvery(async () => {
    const list = await api("/api/studies");
    empty.hidden = list.length > 0;
    table.hidden = list.length === 0;  // no header over nothing
    const rows = list.slice().reverse().map((s) => el("tr", { "data-study-id": s.id, "data-finished": String(s.finished) },
      el("td", { class: "num" }, el("a", { href: `#/study/${s.id}` }, String(s.id))),
      el("td", { class: "name" }, el("a", { href: `#/study/${s.id}` }, s.name), s.cancelled ? el("span", { class: "muted" }, " (cancelled)") : null),
      el("td", {}, counts(s)),
      el("td", {}, progress(s)),
      el("td", {}, timing(s))));
    clear(body).append(...rows);
  });
}

// The columns in the page's order: the run, the DIF and the strain rate the figure plots first (a wide
// table scrolls; what the figure shows stays in view), then the rest as the exports have them.
function difColumns(columns, rateMethod) {
  const first = ["run", "DIF", `strain_rate_${rateMethod}_per_s`].filter((c) => columns.includes(c));
  return first.concat(columns.filter((c) => !first.includes(c)));
}

// The DIF table, sortable by any column; rows failing the equilibrium check are marked, a DIF that is
// only a lower bound (dif_is_lower_bound) reads "\u2265 DIF" with the reason as its tooltip.
function difTable(doc, sort, rateMethod) {
  const cols = difColumns(doc.columns, rateMethod);
  const rows = doc.runs.slice();
  if (sort.key) {
    const k = sort.key, dir = sort.dir;
    rows.sort((a, b) => {
      const x = a[k], y = b[k];
      if (x === y) return 0;
      if (x === null || x === undefined) return 1;  // empty cells last either way
      if (y === null || y === undefined) return -1;
      const c = typeof x === "number" && typeof y === "number" ? x - y : String(x).localeCompare(String(y));
      return dir * c;
    });
  }
  const head = el("tr", {}, cols.map((c) => el("th", {
    "data-key": c, "aria-sort": sort.key === c ? (sort.dir > 0 ? "ascending" : "descending") : null,
  }, el("button", { type: "button", onclick: () => sort.set(c) }, c))));
  const body = rows.map((r) => el("tr", {
    "data-run-id": r.run, class: r.equilibrium_ok === false ? "eq-fail" : null,
    title: r.equilibrium_ok === false ? "fails the equilibrium check (error above 0.15)" : null,
  }, cols.map((c) => {
    const v = r[c];
    let content = number(v);
    if (c === "run") content = el("a", { href: `#/run/${v}` }, String(v));
    else if (c === "equilibrium_ok" && v !== null) content = el("span", { class: v ? "flag-ok" : "flag-fail" }, v ? "yes" : "FAILS");
    else if (c === "DIF" && v !== null && r.dif_is_lower_bound) content = el("span", { class: "dif-bound", title: r.dif_bound_reason || "a lower bound" }, "\u2265 " + number(v));
    else if (c === "dif_is_lower_bound" && v !== null) content = el("span", { class: v ? "flag-fail" : null, title: r.dif_bound_reason || null }, v ? "LOWER BOUND" : "no");
    else if (c === "state" && r.error) content = el("span", { title: r.error }, String(v), " (!)");
    return el("td", { class: typeof v === "number" ? "num" : null, "data-key": c, "data-value": v === null ? "" : String(v) }, content);
  })));
  return el("table", { id: "dif-table" }, el("thead", {}, head), el("tbody", {}, body));
}

function viewStudy(id) {
  document.title = `shpb: study ${id}`;
  const title = el("h1", {}, `study ${id}`);
  const status = el("p", { id: "study-status" });
  const tableBox = el("div", { class: "wide-scroll", id: "dif-table-box" });
  const figureBox = el("div", { id: "dif-figure-box" });
  const rate = el("select", { id: "rate" }, [1, 2, 3].map((m) => el("option", { value: m, selected: m === 2 }, `method (${m})`)));
  const paper = el("select", { id: "paper" }, ["auto", "on", "off"].map((p) => el("option", { value: p }, p)));
  const literature = el("input", { type: "checkbox", id: "literature" });
  const cancel = el("button", { type: "button", class: "danger", id: "cancel", onclick: async () => {
    if (!confirm(`Cancel the queued and running runs of study ${id}?`)) return;
    try { await api(`/api/studies/${id}/cancel`, { method: "POST" }); } catch (e) { alert(e.message); }
  } }, "cancel study");
  const exports = el("p", { class: "exports" }, "exports: ",
    ["csv", "md", "tex", "json"].map((f) => download(`/api/studies/${id}/table?format=${f}`, `study-${id}.${f}`, f)),
    " summary over seeds: ",
    ["csv", "md", "tex"].map((f) => download(`/api/studies/${id}/table?format=${f}&summary=1`, `study-${id}-summary.${f}`, f)),
    " figure: ", el("a", { href: "#", id: "figure-download" }, "svg"));
  main.append(title, status, el("p", {}, cancel), exports,
    el("h2", {}, "DIF against strain rate"),
    el("p", { class: "controls" }, el("label", {}, "strain rate ", rate), el("label", {}, "paper's Table 7 ", paper),
      el("label", {}, literature, " CEB-FIP 1990 and fib MC2010 curves")),
    figureBox, el("h2", {}, "DIF table"),
    el("p", { class: "muted" }, "One row per run; rows failing the equilibrium check are shaded and flagged. Click a header to sort."),
    tableBox);

  let doc = null, lastSignature = "";
  const sort = { key: null, dir: 1, set(k) { this.dir = this.key === k ? -this.dir : 1; this.key = k; render(); } };
  const render = () => { if (doc) clear(tableBox).append(difTable(doc, sort, rate.value)); };
  const figureQuery = () => `rate=${rate.value}&paper=${paper.value}&literature=${literature.checked ? 1 : 0}`;
  const loadFigure = async () => {
    const q = figureQuery();
    try {
      const url = await blobUrl(`/api/studies/${id}/figure?${q}`);
      clear(figureBox).append(el("figure", { class: "figure wide" }, el("img", { src: url, alt: "DIF against strain rate", id: "dif-figure" })));
    } catch (e) {
      clear(figureBox).append(el("p", { class: "muted", id: "dif-figure-missing" }, e.message));
    }
  };
  exports.querySelector("#figure-download").replaceWith(
    el("a", { href: "#", id: "figure-download", onclick: (ev) => { ev.preventDefault(); download(`/api/studies/${id}/figure?${figureQuery()}`, `study-${id}-dif.svg`, "svg").click(); } }, "svg"));
  for (const c of [rate, paper, literature]) c.addEventListener("change", loadFigure);
  rate.addEventListener("change", render);  // the rate the figure plots moves to the front

  refreshEvery(async () => {
    const s = await api(`/api/studies/${id}`);
    title.textContent = s.name;
    document.title = `shpb: ${s.name}`;
    clear(status).append(counts(s), " ", progress(s), " ", timing(s));
    if (s.cancelled) status.append(el("span", { class: "muted" }, " (cancelled)"));
    status.dataset.finished = String(s.finished);
    cancel.disabled = s.finished || s.cancelled;
    const signature = JSON.stringify(s.counts);
    if (signature !== lastSignature) {  // the table and figure change only when a run finishes or starts
      lastSignature = signature;
      doc = await api(`/api/studies/${id}/table?format=json`);
      render();
      loadFigure();
    }
  });
}

const UNIT_SUFFIXES = [["_GPa_per_s", "GPa/s"], ["_per_s", "1/s"], ["_MPa", "MPa"], ["_GPa", "GPa"], ["_kN", "kN"],
  ["_us", "µs"], ["_kg_m3", "kg/m³"], ["_mm", "mm"], ["_s", "s"], ["_N", "N"]];
const UNITS = { DIF: "-", nu: "-", energy_error: "- (relative)", equilibrium_error: "- (relative to peak F_b)",
  dt_margin: "-", porosity: "-", coordination: "contacts per particle", radius_scale: "-", particles: "count",
  contacts: "count", bonds: "count", bonds_broken_tension: "count", bonds_broken_shear: "count", steps: "count",
  exponent_bounded: "count", particles_lost: "count", threads: "count", attempt: "count" };

function unitOf(key) {
  const last = key.split(".").pop();
  if (UNITS[last] !== undefined) return UNITS[last];
  for (const [suffix, unit] of UNIT_SUFFIXES) if (last.endsWith(suffix)) return unit;
  return "";
}

function flatten(obj, prefix, out) {
  for (const [k, v] of Object.entries(obj)) {
    const key = prefix ? `${prefix}.${k}` : k;
    if (v && typeof v === "object" && !Array.isArray(v)) flatten(v, key, out);
    else out.push([key, v]);
  }
  return out;
}

async function viewRun(id) {
  document.title = `shpb: run ${id}`;
  const mine = viewToken;
  const run = await api(`/api/runs/${id}`);
  if (mine !== viewToken) return;
  const info = el("table", { id: "run-info" }, el("tbody", {},
    [["kind", run.kind], ["state", run.state], ["attempts", `${run.attempts} of ${run.max_attempts}`],
      ["exit status", run.exit_status], ["error", run.error], ["hash", run.hash]]
      .filter(([, v]) => v !== null && v !== undefined && v !== "")
      .map(([k, v]) => el("tr", { "data-field": k }, el("th", {}, k), el("td", { class: k === "error" ? "error" : null }, String(v))))));
  const result = run.result && typeof run.result === "object" ? run.result : null;
  const fields = result ? flatten(Object.fromEntries(Object.entries(result).filter(([k]) => k !== "scene")), "", []) : [];
  const resultTable = el("table", { id: "run-result" },
    el("thead", {}, el("tr", {}, el("th", {}, "field"), el("th", {}, "value"), el("th", {}, "unit"))),
    el("tbody", {}, fields.map(([k, v]) => el("tr", { "data-field": k }, el("td", {}, k),
      el("td", { class: typeof v === "number" ? "num" : null, "data-value": Array.isArray(v) ? JSON.stringify(v) : String(v) },
        Array.isArray(v) ? v.map(number).join(", ") : number(v)),
      el("td", {}, unitOf(k))))));
  const figures = el("div", { id: "run-figures" }, el("p", { class: "muted" }, "loading figures..."));
  main.append(el("h1", {}, `run ${id}`), info,
    el("p", {}, download(`/api/runs/${id}/h5`, `run-${id}.h5`, "download run.h5")),
    el("h2", {}, "figures"), figures,
    el("h2", {}, "result"), result ? resultTable : el("p", { class: "muted" }, "no result yet"),
    el("h2", {}, "scene (resolved)"), el("pre", { id: "run-scene" }, JSON.stringify(run.scene, null, 2)));
  try {
    const list = await api(`/api/runs/${id}/figures`);
    clear(figures);
    if (list.error) figures.append(el("p", { class: "muted", id: "run-figures-missing" }, list.error));
    for (const f of list.figures) {
      const fig = el("figure", { class: f.name.startsWith("cracks") ? "figure wide" : "figure", "data-figure": f.name },
        el("figcaption", {}, f.caption));
      figures.append(fig);
      const format = f.format === "png" ? "?format=png" : "";  // large crack maps come as PNG
      fig.dataset.format = f.format || "svg";
      blobUrl(`/api/runs/${id}/figures/${encodeURIComponent(f.name)}${format}`)
        .then((url) => fig.prepend(el("img", { src: url, alt: f.caption })))
        .catch((e) => fig.append(el("p", { class: "error" }, e.message)));
    }
  } catch (e) {
    clear(figures).append(el("p", { class: "error" }, e.message));
  }
}

// The study text pretty-printed, one line per value with its JSON pointer, and each error beside the
// deepest line its path reaches (a missing key's error sits at its parent).
function annotated(value, errors) {
  const lines = [];
  const esc = (k) => String(k).replace(/~/g, "~0").replace(/\//g, "~1");
  const walk = (v, pointer, indent, label, comma) => {
    const pre = " ".repeat(indent) + (label === null ? "" : JSON.stringify(label) + ": ");
    if (v && typeof v === "object") {
      const arr = Array.isArray(v);
      const entries = arr ? v.map((x, i) => [i, x]) : Object.entries(v);
      if (entries.length === 0) { lines.push([pointer, pre + (arr ? "[]" : "{}") + comma]); return; }
      lines.push([pointer, pre + (arr ? "[" : "{")]);
      entries.forEach(([k, x], i) => walk(x, `${pointer}/${esc(k)}`, indent + 2, arr ? null : k, i + 1 < entries.length ? "," : ""));
      lines.push([null, " ".repeat(indent) + (arr ? "]" : "}") + comma]);
    } else {
      lines.push([pointer, pre + JSON.stringify(v) + comma]);
    }
  };
  walk(value, "", 0, null, "");
  const known = new Set(lines.map(([p]) => p).filter((p) => p !== null));
  const at = new Map();
  for (const e of errors) {
    let p = e.path || "";
    // "/rows/3/wave.preset" is a pointer with a dotted key; strip components until one is a line.
    while (p && !known.has(p)) p = p.slice(0, p.lastIndexOf("/"));
    if (!at.has(p)) at.set(p, []);
    at.get(p).push(e);
  }
  return el("div", { class: "annotated", id: "annotated" }, lines.map(([p, text]) => {
    const errs = p !== null && at.get(p) ? at.get(p) : [];
    return el("div", { class: errs.length ? "line has-error" : "line", "data-pointer": p },
      text, errs.map((e) => el("span", { class: "error-note", "data-path": e.path }, `\u2190 ${e.path || "/"}: ${e.message}`)));
  }));
}

function viewSubmit() {
  document.title = "shpb: submit a study";
  const text = el("textarea", { id: "study-text", spellcheck: "false", placeholder: '{"name": "...", "base": {"type": "shpb_brazilian"}, "rows": [...]}' });
  const file = el("input", { type: "file", id: "study-file", accept: ".json,application/json" });
  const out = el("div", { id: "submit-result" });
  file.addEventListener("change", async () => { if (file.files[0]) text.value = await file.files[0].text(); });
  const submit = el("button", { type: "button", id: "submit", onclick: async () => {
    clear(out);
    submit.disabled = true;
    try {
      const res = await request("/api/studies", { method: "POST", body: text.value, headers: { "Content-Type": "application/json" } });
      const body = await res.json().catch(() => null);
      if (res.status === 201 || (res.status === 200 && body && body.duplicate_of)) {
        const what = res.status === 201 ? `Study ${body.id} queued: ${body.runs} runs (${body.new_runs} new). `
          : `Study ${body.id} is this same study, stored before (${body.runs} runs); nothing new was stored. `;
        out.append(el("p", { id: "submitted", "data-study-id": body.id }, what,
          el("a", { href: `#/study/${body.id}` }, "open it")));
      } else {
        const errors = body && body.errors ? body.errors : [{ path: "", message: `HTTP ${res.status}` }];
        out.append(el("p", { class: "error", id: "submit-failed" }, `Not stored: ${errors.length} error${errors.length === 1 ? "" : "s"}.`),
          el("ul", { class: "errors", id: "submit-errors" }, errors.map((e) =>
            el("li", { "data-path": e.path }, el("code", {}, e.path || "/"), " ", e.message))));
        let parsed;
        try { parsed = JSON.parse(text.value); } catch (_) { parsed = undefined; }
        if (parsed !== undefined) out.append(annotated(parsed, errors));
      }
    } catch (e) {
      if (e.status !== 401) out.append(el("p", { class: "error" }, e.message));
    } finally {
      submit.disabled = false;
    }
  } }, "submit");
  main.append(el("h1", {}, "Submit a study"),
    el("p", { class: "muted" }, "Paste a study file or choose one. It is validated on the server; on any error nothing is stored and each error is shown beside its JSON path."),
    el("p", {}, file), text, el("p", {}, submit), out);
}

// ---------- routing ----------

function route() {
  viewToken += 1;
  clearTimeout(timer);
  while (blobUrls.length) URL.revokeObjectURL(blobUrls.pop());
  clear(main);
  const hash = location.hash || "#/";
  let m;
  if ((m = hash.match(/^#\/study\/(\d+)$/))) { document.body.dataset.view = "study"; viewStudy(m[1]); }
  else if ((m = hash.match(/^#\/run\/(\d+)$/))) {
    document.body.dataset.view = "run";
    viewRun(m[1]).catch((e) => { if (e.status !== 401) main.append(el("p", { class: "error", id: "view-error" }, e.message)); });
  } else if (hash === "#/submit") { document.body.dataset.view = "submit"; viewSubmit(); }
  else { document.body.dataset.view = "studies"; viewStudies(); }
}

window.addEventListener("hashchange", route);
route();
