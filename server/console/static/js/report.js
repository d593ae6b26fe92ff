// An evaluation report, opened from local files or from the reports published to a building
// (`onelamp eval --publish`, GET /v1/buildings/{id}/reports): `onelamp eval` writes report.json
// (the statistics per algorithm, mode and condition group) and results.jsonl (every frame's
// true position and each algorithm's estimate with its error). Local files are read in this
// browser only; nothing is sent. The view draws the error CDF (F = i / n at the i-th smallest error,
// as client/evaluate/stats.py defines it) per algorithm and the error by true position on the
// plan, beside the report's own statistics table.

import { api, ApiError, listAll, enc } from "./api.js";
import { $, fmt, h, setMessage } from "./dom.js";
import { Plan } from "./plan.js";
import { wireZoom } from "./level.js";

const state = { plan: null, report: null, results: [], canSurvey: true };
// Mean horizontal error of a square's frames, from good to poor (centimetres).
export const ERROR_BANDS = [[2, "rgba(30,125,50,0.55)", "< 2 cm"], [5, "rgba(124,179,66,0.55)", "2–5 cm"],
  [10, "rgba(251,192,45,0.6)", "5–10 cm"], [25, "rgba(239,108,0,0.6)", "10–25 cm"],
  [Infinity, "rgba(198,40,40,0.6)", "≥ 25 cm"]];
const CURVE_COLORS = ["#0b57d0", "#ad1457", "#2e7d32", "#6a1b9a", "#b35c00", "#00838f"];

/** The lines of a results.jsonl (later lines of one frame, mode and algorithm win, as the
 * evaluator's own resume does). */
export function parseResults(text) {
  const latest = new Map();
  for (const line of text.split(/\r?\n/)) {
    if (!line.trim()) continue;
    const r = JSON.parse(line);
    if (!r || !Array.isArray(r.truth) || !Array.isArray(r.estimates)) throw new Error("not a results.jsonl line");
    latest.set(`${r.frame_id}|${r.mode}|${r.algorithm}|${r.path}`, r);
  }
  return [...latest.values()];
}

/** Per algorithm of one mode: [{x, y, error_cm}] of every estimate with a finite error. */
export function errorsByAlgorithm(results, mode) {
  const out = new Map();
  for (const r of results) {
    if (r.mode !== mode) continue;
    const [tx, ty] = r.truth;
    for (const e of r.estimates) {
      if (!Number.isFinite(e.error_h_m) || !Number.isFinite(tx) || !Number.isFinite(ty)) continue;
      if (!out.has(e.algorithm)) out.set(e.algorithm, []);
      out.get(e.algorithm).push({ x: tx, y: ty, error_cm: e.error_h_m * 100 });
    }
  }
  return out;
}

function niceStep(raw) {
  const p = 10 ** Math.floor(Math.log10(raw));
  for (const m of [1, 2, 5, 10]) if (m * p >= raw) return m * p;
  return 10 * p;
}

/** Squares of a side fitting about 12 across the true positions, each tinted by its frames'
 * mean horizontal error. */
export function errorCells(points) {
  if (points.length === 0) return [];
  const xs = points.map((p) => p.x);
  const ys = points.map((p) => p.y);
  const extent = Math.max(Math.max(...xs) - Math.min(...xs), Math.max(...ys) - Math.min(...ys), 0.05);
  const size = niceStep(extent / 12);
  const bins = new Map();
  for (const p of points) {
    const [i, j] = [Math.floor(p.x / size), Math.floor(p.y / size)];
    const key = `${i},${j}`;
    if (!bins.has(key)) bins.set(key, { i, j, sum: 0, n: 0 });
    const b = bins.get(key);
    b.sum += p.error_cm;
    b.n += 1;
  }
  return [...bins.values()].map(({ i, j, sum, n }) => {
    const mean = sum / n;
    return { x0: i * size, y0: j * size, size, mean, n, color: ERROR_BANDS.find(([limit]) => mean < limit)[1] };
  });
}

/** The empirical CDF of each algorithm's errors on a canvas; the chosen one drawn thicker. */
function drawCdf(canvas, series, chosen) {
  const dpr = window.devicePixelRatio || 1;
  const w = Math.max(canvas.clientWidth, 1);
  const hgt = Math.max(canvas.clientHeight, 1);
  canvas.width = Math.round(w * dpr);
  canvas.height = Math.round(hgt * dpr);
  const ctx = canvas.getContext("2d");
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  ctx.fillStyle = "#fff";
  ctx.fillRect(0, 0, w, hgt);
  const all = [...series.values()].flat().map((p) => p.error_cm).sort((a, b) => a - b);
  // The axis ends at the 99th percentile of every error, so one outlier does not flatten it.
  const top = all.length ? niceStep(Math.max(all[Math.floor(0.99 * (all.length - 1))], 0.1) / 5) * 5 : 1;
  const pad = { l: 52, r: 12, t: 12, b: 40 };
  const sx = (cm) => pad.l + (Math.min(cm, top) / top) * (w - pad.l - pad.r);
  const sy = (f) => hgt - pad.b - f * (hgt - pad.t - pad.b);
  ctx.strokeStyle = "#e3e6ea";
  ctx.fillStyle = "#15171a";
  ctx.font = "13px system-ui, sans-serif";
  ctx.lineWidth = 1;
  ctx.beginPath();
  for (let k = 0; k <= 5; k++) {
    ctx.moveTo(sx((top * k) / 5), sy(0)); ctx.lineTo(sx((top * k) / 5), sy(1));
    ctx.moveTo(sx(0), sy(k / 5)); ctx.lineTo(sx(top), sy(k / 5));
  }
  ctx.stroke();
  ctx.textAlign = "center";
  ctx.textBaseline = "top";
  for (let k = 0; k <= 5; k++) ctx.fillText(`${+((top * k) / 5).toFixed(2)}`, sx((top * k) / 5), sy(0) + 4);
  ctx.fillText("horizontal error (cm)", (pad.l + w - pad.r) / 2, hgt - 18);
  ctx.textAlign = "right";
  ctx.textBaseline = "middle";
  for (let k = 0; k <= 5; k++) ctx.fillText((k / 5).toFixed(1), pad.l - 6, sy(k / 5));
  const legend = [];
  [...series.keys()].forEach((name, n) => {
    const errors = series.get(name).map((p) => p.error_cm).sort((a, b) => a - b);
    const color = CURVE_COLORS[n % CURVE_COLORS.length];
    ctx.strokeStyle = color;
    ctx.lineWidth = name === chosen ? 3.5 : 1.5;
    ctx.beginPath();
    ctx.moveTo(sx(0), sy(0));
    errors.forEach((e, i) => {
      ctx.lineTo(sx(e), sy(i / errors.length));
      ctx.lineTo(sx(e), sy((i + 1) / errors.length));
    });
    ctx.stroke();
    legend.push({ name, color, n: errors.length });
  });
  ctx.textAlign = "start";
  Object.assign(canvas.dataset, { top: String(top), padL: String(pad.l), padR: String(pad.r),
    padT: String(pad.t), padB: String(pad.b), curves: legend.map((c) => `${c.name}:${c.n}`).join(",") });
  return legend;
}

function render() {
  const mode = $("#rp-mode").value;
  const chosen = $("#rp-algorithm").value;
  const series = errorsByAlgorithm(state.results, mode);
  const legend = drawCdf($("#report-cdf"), series, chosen);
  $("#report-cdf-caption").replaceChildren(`Error CDF, ${mode} mode (F = i / n at the i-th smallest error): `,
    ...legend.map((c) => h("span", { class: `curve curve-${CURVE_COLORS.indexOf(c.color)}` },
      `${c.name} (${c.n})`)));
  const points = series.get(chosen) || [];
  const cells = errorCells(points);
  state.plan.setCells(cells);
  state.plan.setFixes([]);
  state.plan.canvas.dataset.cells = String(cells.length);
  state.plan.fitted = false;
  fitTo(cells);
  $("#report-map-caption").textContent = points.length
    ? `Mean horizontal error of ${chosen} (${mode}) by true position, ${cells[0].size} m squares, ${points.length} fixes.`
    : `No ${chosen} fixes in ${mode} mode.`;
  renderTable(mode);
}

/** Fit the plan to the squares (and the lamps), not only the lamps. */
function fitTo(cells) {
  const plan = state.plan;
  const saved = plan.fixes;
  plan.fixes = cells.flatMap((c) => [{ x: c.x0, y: c.y0 }, { x: c.x0 + c.size, y: c.y0 + c.size }]);
  plan.fit();
  plan.fixes = saved;
}

function renderTable(mode) {
  const rows = (state.report?.rows || []).filter((r) => r.grouping.length === 0 && r.mode === mode);
  const cell = (v, d = 2) => h("td", { class: "num" }, fmt(v, d));
  $("#report-table tbody").replaceChildren(...rows.map((r) => h("tr", { "data-algorithm": r.algorithm },
    h("th", { scope: "row" }, r.algorithm),
    cell(r.fixes, 0), cell(r.frames, 0),
    cell(r.horizontal.mean_cm), cell(r.horizontal.median_cm), cell(r.horizontal.p90_cm),
    cell(r.horizontal.p95_cm), cell(r.horizontal.max_cm),
    cell(r.coverage_95.fraction === null ? null : r.coverage_95.fraction * 100, 1),
    h("td", { class: "num" }, r.paper ? `${fmt(r.paper.mean_cm)} / ${fmt(r.paper.max_cm)}` : "—"))));
  const meta = state.report?.meta;
  const said = meta ? [["data set", meta.dataset_name ?? meta.dataset], ["seed", meta.seed],
    ["path", meta.path], ["server", meta.server]].filter(([, v]) => v !== undefined && v !== null) : [];
  $("#report-meta").textContent = meta
    ? said.map(([k, v]) => `${k} ${v}`).join(" · ")
    : "No report.json opened: the table needs it.";
}

function fillChoices() {
  const modes = [...new Set([...state.results.map((r) => r.mode),
    ...(state.report?.rows || []).map((r) => r.mode)])];
  const mSel = $("#rp-mode");
  const keepMode = mSel.value;
  mSel.replaceChildren(...modes.map((m) => h("option", { value: m, selected: m === keepMode }, m)));
  const algorithms = [...new Set([...state.results.flatMap((r) => r.estimates.map((e) => e.algorithm)),
    ...(state.report?.rows || []).map((r) => r.algorithm)])];
  const aSel = $("#rp-algorithm");
  const keep = aSel.value;
  aSel.replaceChildren(...algorithms.map((a) => h("option", { value: a, selected: a === keep }, a)));
}

async function openFiles(ev) {
  const msg = $("#report-message");
  const files = [...ev.target.files];
  const read = [];
  try {
    for (const file of files) {
      const text = await file.text();
      if (/\.jsonl$/i.test(file.name)) {
        state.results = parseResults(text);
        read.push(`${file.name}: ${state.results.length} results`);
      } else {
        const report = JSON.parse(text);
        if (!Array.isArray(report?.rows)) throw new Error(`${file.name} is not an evaluation report.json (no rows)`);
        state.report = report;
        read.push(`${file.name}: ${report.rows.length} rows`);
      }
    }
    fillChoices();
    render();
    const missing = !state.results.length ? " Open results.jsonl too for the CDF and the map." : "";
    setMessage(msg, `${read.join("; ")}.${missing}`, "ok");
  } catch (err) {
    setMessage(msg, `Cannot read the files: ${err.message}`, "error");
  }
}

/** Show a report (report.json's object) and its results, wherever they came from. */
function show(report, results) {
  state.report = report;
  state.results = results;
  fillChoices();
  render();
}

async function openPublished(bid, item) {
  const msg = $("#report-message");
  setMessage(msg, `Opening ${item.name}…`);
  try {
    const { data } = await api("GET", `/v1/buildings/${enc(bid)}/reports/${enc(item.report_id)}`);
    show(data.report, data.results);
    setMessage(msg, `Published report “${data.name}” of ${new Date(data.created_at).toLocaleString()}: ` +
      `${data.report.rows.length} rows, ${data.results.length} results.`, "ok");
  } catch (err) {
    setMessage(msg, `Cannot open the report: ${err.message}`, "error");
  }
}

async function deletePublished(bid, item, button) {
  const msg = $("#report-message");
  // Two presses, as a lamp's Delete, so a stray tap deletes nothing (and no modal is needed).
  if (button.dataset.armed !== "true") {
    button.dataset.armed = "true";
    button.textContent = "Press again to delete";
    button.setAttribute("aria-label", `Press again to delete the report ${item.name}`);
    return;
  }
  try {
    await api("DELETE", `/v1/buildings/${enc(bid)}/reports/${enc(item.report_id)}`);
    setMessage(msg, `Published report “${item.name}” deleted.`, "ok");
  } catch (err) {
    setMessage(msg, err instanceof ApiError && err.status === 404
      ? `The report “${item.name}” is no longer there (someone deleted it already); the list is refreshed.`
      : `Cannot delete the report “${item.name}”: ${err.message}`, "error");
  }
  await listPublished(bid).catch(() => {});
}

async function listPublished(bid) {
  const panel = $("#rp-published-panel");
  panel.hidden = !bid;
  if (!bid) return;
  const items = await listAll(`/v1/buildings/${enc(bid)}/reports`);
  // Deleting needs the survey scope, as listing does (DELETE /v1/buildings/{id}/reports/{rid}).
  const remove = (r) => (state.canSurvey
    ? [" ", h("button", { type: "button", class: "danger", "aria-label": `Delete the report ${r.name}`,
      onclick: (ev) => deletePublished(bid, r, ev.currentTarget) }, "Delete")]
    : []);
  $("#rp-published").replaceChildren(...(items.length
    ? items.map((r) => h("li", { "data-report": r.report_id },
      h("button", { type: "button", "aria-label": `Open the report ${r.name}`, onclick: () => openPublished(bid, r) }, "Open"),
      ...remove(r),
      ` ${r.name} · ${new Date(r.created_at).toLocaleString()} · ${r.algorithms.join(", ") || "no algorithms"}` +
      ` · ${r.modes.join(", ") || "—"} mode · ${r.result_count} results`))
    : [h("li", {}, `No reports published to ${bid} yet: onelamp eval DATASET --publish ${bid}`)]));
}

async function showLamps() {
  const bid = $("#rp-building").value;
  await listPublished(bid);
  if (!bid) { state.plan.setLamps([]); return; }
  const lamps = await listAll(`/v1/buildings/${enc(bid)}/lamps`);
  state.plan.setLamps(lamps.map((l) => ({ ...l, severity: "ok" })));
  fitTo(state.plan.cells);
}

let wired = false;
export async function showReport(canSurvey) {
  if (!wired) {
    wired = true;
    state.plan = new Plan($("#report-plan"));
    wireZoom($("#report-plan").parentElement, state.plan);
    $("#rp-files").addEventListener("change", openFiles);
    $("#rp-mode").addEventListener("change", render);
    $("#rp-algorithm").addEventListener("change", render);
    $("#rp-building").addEventListener("change", () => showLamps().catch((err) =>
      setMessage($("#report-message"), err.message, "error")));
    $("#rp-legend").replaceChildren("Squares: mean horizontal error ",
      ...ERROR_BANDS.map(([, , text], i) => h("span", { class: `band eband-${i}` }, text)));
  }
  state.canSurvey = canSurvey;
  // The lamps beside the errors come from the API (survey scope); the report needs none.
  $("#rp-building-row").hidden = !canSurvey;
  if (!canSurvey) return;
  const sel = $("#rp-building");
  const keep = sel.value;
  const buildings = await listAll("/v1/buildings").catch(() => []);
  sel.replaceChildren(h("option", { value: "" }, "none"),
    ...buildings.map((b) => h("option", { value: b.building_id, selected: b.building_id === keep }, `${b.name} (${b.building_id})`)));
  await listPublished(sel.value).catch((err) => setMessage($("#report-message"), err.message, "error"));
}
