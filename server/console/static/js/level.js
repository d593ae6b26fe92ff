// A level's plan and its lamps: survey-check colours and texts, add / edit / move / delete
// with If-Match (a 412 says someone else changed the lamp), import with the per-row report,
// export.

import { api, ApiError, enc, listAll, taken } from "./api.js";
import { $, download, fmt, h, setMessage, signalText, toast } from "./dom.js";
import { Plan } from "./plan.js";
import { leaveFloorPlan, showFloorPlan, takePosition, wireFloorPlan } from "./floorplan.js";

const SEVERITY_RANK = { error: 3, warning: 2, info: 1 };
const state = {
  buildingId: null, ordinal: 0, building: null, levels: [], lamps: [], issues: new Map(),
  selected: null, etag: null, creating: false, plan: null, deleteArmed: false,
};

export function wireZoom(wrap, plan) {
  for (const b of wrap.querySelectorAll("[data-zoom]")) {
    b.addEventListener("click", () => {
      const z = b.dataset.zoom;
      if (z === "fit") plan.fit();
      else plan.zoom(z === "in" ? 1.25 : 0.8);
    });
  }
}

function levelLamps() {
  return state.lamps.filter((l) => l.level === state.ordinal);
}

function findingsOf(lampId) {
  return state.issues.get(lampId) || [];
}

function worst(issues) {
  let best = null;
  for (const i of issues) if (!best || SEVERITY_RANK[i.severity] > SEVERITY_RANK[best]) best = i.severity;
  return best;
}

function describe(lamp) {
  const p = lamp.position;
  const lines = [`${lamp.lamp_id} · ${signalText(lamp.modulation)}`,
    `x ${fmt(p.x)} m, y ${fmt(p.y)} m, z ${fmt(p.z)} m`];
  for (const i of findingsOf(lamp.lamp_id)) lines.push(`${i.severity}: ${i.detail}`);
  return lines.join("\n");
}

function refreshPlan({ table = true } = {}) {
  const lamps = levelLamps();
  for (const l of lamps) l.severity = worst(findingsOf(l.lamp_id)) || "ok";
  state.plan.setLamps(lamps);
  if (table) renderTable(lamps);
}

function renderTable(lamps) {
  // A re-render (a survey check arriving, an edit saved) must not take the keyboard focus
  // away from the lamp the user is on: give it back to that lamp's new button.
  const focused = document.activeElement?.closest?.("#lamp-table")
    ? document.activeElement.dataset.lampId : undefined;
  const rows = lamps.map((l) => {
    const n = findingsOf(l.lamp_id).length;
    return h("tr", { class: l.lamp_id === state.selected?.lamp_id ? "selected" : "" },
      h("td", {}, h("button", { type: "button", "data-lamp-id": l.lamp_id, onclick: () => selectLamp(l.lamp_id) }, l.lamp_id)),
      h("td", {}, signalText(l.modulation)),
      h("td", { class: "num" }, fmt(l.position.x)), h("td", { class: "num" }, fmt(l.position.y)),
      h("td", { class: "num" }, fmt(l.position.z)),
      h("td", { class: n ? `sev-${l.severity}` : "" }, n ? `${n} (${l.severity})` : "none"));
  });
  $("#lamp-table tbody").replaceChildren(...rows);
  if (focused !== undefined) {
    [...document.querySelectorAll("#lamp-table button[data-lamp-id]")]
      .find((b) => b.dataset.lampId === focused)?.focus();
  }
}

function showTip(lamp, x, y) {
  const tip = $("#level-tip");
  if (!lamp) { tip.hidden = true; return; }
  tip.textContent = describe(lamp);
  tip.hidden = false;
  const wrap = state.plan.canvas.getBoundingClientRect();
  tip.style.left = `${Math.min(x + 14, wrap.width - 240)}px`;
  tip.style.top = `${y + 14}px`;
}

function fillForm(lamp) {
  const f = $("#lamp-form");
  f.hidden = false;
  $("#lamp-hint").hidden = true;
  f.lamp_id.value = lamp?.lamp_id || "";
  f.lamp_id.readOnly = !state.creating;
  f.x.value = lamp?.position.x ?? "";
  f.y.value = lamp?.position.y ?? "";
  f.z.value = lamp?.position.z ?? 2.5;
  f.diameter_m.value = lamp?.diameter_m ?? 0.15;
  const mod = lamp?.modulation || { scheme: "pwm", frequency_hz: 2000, duty: 0.5 };
  f.scheme.value = mod.scheme;
  f.frequency_hz.value = mod.frequency_hz ?? "";
  f.duty.value = mod.duty ?? "";
  f.code.value = mod.code ?? "";
  toggleScheme();
  $("#lamp-delete").hidden = state.creating;
  $("#lamp-reload").hidden = state.creating;
  $("#lamp-save").textContent = state.creating ? "Create lamp" : "Save";
  disarmDelete();
  renderFindings(state.creating ? null : lamp);
  $("#lamp-panel-title").textContent = state.creating ? "New lamp" : `Lamp ${lamp.lamp_id}`;
}

function renderFindings(lamp) {
  const findings = lamp ? findingsOf(lamp.lamp_id) : [];
  $("#lamp-findings").replaceChildren(...findings.map((i) =>
    h("li", { class: `sev-${i.severity}` }, `${i.severity} (${i.kind}): ${i.detail}`)));
}

function toggleScheme() {
  const f = $("#lamp-form");
  const pwm = f.scheme.value === "pwm";
  for (const el of f.querySelectorAll(".pwm")) el.hidden = !pwm;
  for (const el of f.querySelectorAll(".itf")) el.hidden = pwm;
}

async function selectLamp(lampId) {
  const msg = $("#lamp-message");
  if (!lampId) return;
  try {
    const { data, etag } = await api("GET", `/v1/buildings/${enc(state.buildingId)}/lamps/${enc(lampId)}`);
    state.creating = false;
    state.selected = data;
    state.etag = etag;
    replaceLamp(data);
    fillForm(data);
    state.plan.select(lampId);
    renderTable(levelLamps());
    setMessage(msg, "");
  } catch (err) {
    setMessage(msg, err.message, "error");
  }
}

function replaceLamp(data) {
  const i = state.lamps.findIndex((l) => l.lamp_id === data.lamp_id);
  if (i >= 0) state.lamps[i] = data;
  else state.lamps.push(data);
}

const same = (a, b) => JSON.stringify(a) === JSON.stringify(b);

/**
 * The form as a lamp body. Editing an existing lamp (`original`), only what changed is sent
 * (a PATCH), and a modulation keeps the fields the form does not show (an ITF lamp's
 * unit_hz, wide_ratio and quiet_units).
 */
function formBody(f, original = null) {
  const num = (v) => (v === "" ? undefined : Number(v));
  let modulation = f.scheme.value === "pwm"
    ? { scheme: "pwm", frequency_hz: num(f.frequency_hz.value), duty: num(f.duty.value) }
    : { scheme: "itf", code: f.code.value.trim() };
  if (original && original.modulation.scheme === modulation.scheme) {
    modulation = { ...original.modulation, ...modulation };
  }
  const body = {
    level: state.ordinal,
    position: { x: num(f.x.value), y: num(f.y.value), z: num(f.z.value) },
    modulation,
  };
  if (f.diameter_m.value !== "") body.diameter_m = num(f.diameter_m.value);
  if (!original) return body;
  return Object.fromEntries(Object.entries(body).filter(([k, v]) => !same(v, original[k])));
}

/** The message for a failed write: a 412 means another writer came first. */
function writeError(err, lampId) {
  if (err instanceof ApiError && err.status === 412) {
    return `Someone else changed lamp ${lampId} after you opened it, so your change was not saved. ` +
      "Press Reload to see their version, then make your change again.";
  }
  if (err instanceof ApiError && err.problem.errors?.length) {
    const parts = err.problem.errors.map((e) => `${(e.loc || []).slice(1).join(".")}: ${e.msg}`);
    return `${err.message} ${parts.join("; ")}`;
  }
  return err.message;
}

async function saveLamp(ev) {
  ev.preventDefault();
  const f = ev.target;
  const msg = $("#lamp-message");
  const body = formBody(f, state.creating ? null : state.selected);
  const base = `/v1/buildings/${enc(state.buildingId)}/lamps`;
  const lampId = f.lamp_id.value.trim();
  if (!state.creating && Object.keys(body).length === 0) {
    setMessage(msg, "Nothing changed.");
    return;
  }
  try {
    let res;
    if (state.creating) {
      res = await api("POST", base, { body: { lamp_id: lampId, ...body } });
    } else {
      res = await api("PATCH", `${base}/${enc(lampId)}`, { body, ifMatch: state.etag });
    }
    state.creating = false;
    state.selected = res.data;
    state.etag = res.etag;
    replaceLamp(res.data);
    fillForm(res.data);
    state.plan.select(lampId);
    refreshPlan();
    setMessage(msg, `Lamp ${lampId} saved.`, "ok");
    runCheck();
  } catch (err) {
    setMessage(msg, writeError(err, lampId), "error");
  }
}

async function moveLamp(lamp, start) {
  const msg = $("#lamp-message");
  const pos = { ...lamp.position };
  try {
    const res = await api("PATCH", `/v1/buildings/${enc(state.buildingId)}/lamps/${enc(lamp.lamp_id)}`,
      { body: { position: { x: +pos.x.toFixed(3), y: +pos.y.toFixed(3), z: pos.z } }, ifMatch: state.etag });
    state.selected = res.data;
    state.etag = res.etag;
    replaceLamp(res.data);
    fillForm(res.data);
    refreshPlan();
    setMessage(msg, `Lamp ${lamp.lamp_id} moved to x ${fmt(res.data.position.x)}, y ${fmt(res.data.position.y)}.`, "ok");
    runCheck();
  } catch (err) {
    lamp.position = start;
    refreshPlan();
    setMessage(msg, writeError(err, lamp.lamp_id), "error");
  }
}

function disarmDelete() {
  state.deleteArmed = false;
  $("#lamp-delete").textContent = "Delete";
}

async function deleteLamp() {
  const msg = $("#lamp-message");
  const lampId = state.selected?.lamp_id;
  if (!lampId) return;
  // Two presses, so a stray tap deletes nothing (and no modal dialog is needed).
  if (!state.deleteArmed) {
    state.deleteArmed = true;
    $("#lamp-delete").textContent = `Press again to delete ${lampId}`;
    return;
  }
  try {
    await api("DELETE", `/v1/buildings/${enc(state.buildingId)}/lamps/${enc(lampId)}`, { ifMatch: state.etag });
    state.lamps = state.lamps.filter((l) => l.lamp_id !== lampId);
    state.selected = null;
    $("#lamp-form").hidden = true;
    $("#lamp-hint").hidden = false;
    $("#lamp-panel-title").textContent = "Lamp";
    $("#lamp-findings").replaceChildren();
    refreshPlan();
    setMessage(msg, `Lamp ${lampId} deleted.`, "ok");
    runCheck();
  } catch (err) {
    disarmDelete();
    setMessage(msg, writeError(err, lampId), "error");
  }
}

function startCreate() {
  state.creating = true;
  state.selected = null;
  state.plan.select(null);
  const [x, y] = state.plan.toWorld(state.plan.canvas.clientWidth / 2, state.plan.canvas.clientHeight / 2);
  fillForm({ lamp_id: "", position: { x: +x.toFixed(2), y: +y.toFixed(2), z: 2.5 }, diameter_m: 0.15 });
  setMessage($("#lamp-message"), "Tap the plan where the lamp is, or type its position.");
  $("#lf-id").focus();
}

/** A tap on an empty spot of the plan places the lamp being added there. */
function placeNew(x, y) {
  if (!state.creating) return;
  const f = $("#lamp-form");
  f.x.value = x.toFixed(3);
  f.y.value = y.toFixed(3);
  setMessage($("#lamp-message"), `Placed at x ${x.toFixed(3)}, y ${y.toFixed(3)}: fill in the rest and create it.`);
}

async function runCheck() {
  const summary = $("#check-summary");
  try {
    const { data } = await api("GET", `/v1/buildings/${enc(state.buildingId)}/survey:check`);
    state.issues = new Map();
    for (const issue of data.issues) {
      for (const id of issue.lamp_ids) {
        if (!state.issues.has(id)) state.issues.set(id, []);
        state.issues.get(id).push(issue);
      }
    }
    const counts = Object.entries(data.counts || {}).map(([k, v]) => `${v} ${k}`).join(", ");
    summary.textContent = data.ok
      ? `No errors across ${data.lamps} lamps${counts ? ` (${counts})` : ""}.`
      : `${data.issues.length} findings across ${data.lamps} lamps${counts ? `: ${counts}` : ""}.`;
    $("#check-issues").replaceChildren(...data.issues.map((i) => h("li", { class: `sev-${i.severity}` },
      `${i.severity} · ${i.kind}${i.lamp_ids.length ? ` · ${i.lamp_ids.join(", ")}` : ""}: ${i.detail}`)));
    refreshPlan();
    // Only the findings: the form may hold edits in progress.
    if (state.selected && !state.creating) renderFindings(state.selected);
  } catch (err) {
    summary.textContent = `The check failed: ${err.message}`;
  }
}

function mediaOf(name) {
  if (/\.csv$/i.test(name)) return "text/csv";
  if (/\.geojson$/i.test(name)) return "application/geo+json";
  return "application/json";
}

/** What each report row was made from, to show beside it (the report counts rows from 1). */
function inputsOf(text, media) {
  if (media === "text/csv") return text.split(/\r?\n/).slice(1).filter((l) => l.trim() !== "");
  try {
    const data = JSON.parse(text);
    const items = Array.isArray(data) ? data : (data.features || data.lamps || []);
    return items.map((it) => JSON.stringify(it.properties || it).slice(0, 160));
  } catch {
    return [];
  }
}

async function importFile(ev) {
  const file = ev.target.files[0];
  if (!file) return;
  const msg = $("#level-message");
  const media = mediaOf(file.name);
  const text = await file.text();
  const mode = $("#import-mode").value;
  let report;
  let ok = true;
  try {
    const { data } = await api("POST", `/v1/buildings/${enc(state.buildingId)}/lamps:import?mode=${mode}`,
      { body: text, type: media });
    report = data;
    setMessage(msg, `Imported ${file.name}: ${data.created} created, ${data.updated} updated.`, "ok");
  } catch (err) {
    ok = false;
    report = err.problem && err.problem.rows ? { rows: err.problem.rows } : null;
    setMessage(msg, `${file.name}: ${err.message}`, "error");
  }
  ev.target.value = "";
  renderImport(report, inputsOf(text, media), ok);
  if (ok) await reloadLamps();
}

function renderImport(report, inputs, ok) {
  const panel = $("#import-panel");
  if (!report) { panel.hidden = true; return; }
  panel.hidden = false;
  const bad = report.rows.filter((r) => r.status === "error").length;
  $("#import-summary").textContent = ok
    ? `${report.rows.length} rows, all accepted.`
    : `${bad} of ${report.rows.length} rows are invalid; nothing was imported.`;
  $("#import-table tbody").replaceChildren(...report.rows.map((r) => h("tr", { class: `status-${r.status}` },
    h("td", { class: "num" }, r.row),
    h("td", {}, h("code", {}, inputs[r.row - 1] ?? "")),
    h("td", {}, r.lamp_id ?? "—"),
    h("td", {}, r.status),
    h("td", {}, r.errors.map((e) => `${(e.loc || []).join(".")}: ${e.msg}`).join("; ")))));
}

async function exportAs(format) {
  const msg = $("#level-message");
  try {
    const { data } = await api("GET", `/v1/buildings/${enc(state.buildingId)}/lamps:export?format=${format}`);
    const text = typeof data === "string" ? data : JSON.stringify(data, null, 2);
    download(`${state.buildingId}-lamps.${format}`, text, format === "csv" ? "text/csv" : "application/geo+json");
    toast(`Exported ${state.buildingId}-lamps.${format}`);
  } catch (err) {
    setMessage(msg, err.message, "error");
  }
}

async function reloadLamps() {
  state.lamps = await listAll(`/v1/buildings/${enc(state.buildingId)}/lamps`);
  state.plan.fitted = false; // an import may put lamps anywhere: show them all
  refreshPlan();
  runCheck();
}

let wired = false;
function wire() {
  if (wired) return;
  wired = true;
  const canvas = $("#level-plan");
  state.plan = new Plan(canvas, {
    // A control point waiting for its position takes the tap first.
    onSelect: (lamp, x, y) => {
      if (takePosition(x, y)) return;
      if (lamp) selectLamp(lamp.lamp_id);
      else placeNew(x, y);
    },
    onHover: showTip,
    onMove: moveLamp,
  });
  wireZoom(canvas.parentElement, state.plan);
  wireFloorPlan();
  $("#lamp-form").addEventListener("submit", saveLamp);
  $("#lf-scheme").addEventListener("change", toggleScheme);
  $("#lamp-delete").addEventListener("click", deleteLamp);
  $("#lamp-reload").addEventListener("click", () => state.selected && selectLamp(state.selected.lamp_id));
  $("#lamp-add").addEventListener("click", startCreate);
  $("#lamp-move").addEventListener("click", (ev) => {
    const on = ev.currentTarget.getAttribute("aria-pressed") !== "true";
    ev.currentTarget.setAttribute("aria-pressed", String(on));
    state.plan.moveMode = on;
    toast(on ? "Select a lamp, then drag it to its new place." : "Move mode off.");
  });
  $("#check-run").addEventListener("click", runCheck);
  $("#import-file").addEventListener("change", importFile);
  $("#export-csv").addEventListener("click", () => exportAs("csv"));
  $("#export-geojson").addEventListener("click", () => exportAs("geojson"));
  $("#level-select").addEventListener("change", (ev) => {
    location.hash = `#/b/${enc(state.buildingId)}/level/${ev.target.value}`;
  });
}

export async function showLevel(buildingId, ordinal) {
  wire();
  const msg = $("#level-message");
  const changedBuilding = state.buildingId !== buildingId;
  state.buildingId = buildingId;
  state.ordinal = ordinal;
  state.selected = null;
  state.plan.fitted = false;
  $("#lamp-form").hidden = true;
  $("#lamp-hint").hidden = false;
  $("#import-panel").hidden = true;
  leaveFloorPlan(state.plan);
  $("#level-fixes-link").href = `#/b/${enc(buildingId)}/fixes`;
  setMessage(msg, "Loading…");
  try {
    const base = `/v1/buildings/${enc(buildingId)}`;
    // Started by early.js on a page opened at this level, else now, all three at once.
    const [b, levels, lamps] = await Promise.all([taken(base, () => api("GET", base)),
      taken(`${base}/levels`, () => listAll(`${base}/levels`)),
      taken(`${base}/lamps`, () => listAll(`${base}/lamps`))]);
    state.building = b.data;
    state.levels = levels;
    state.lamps = lamps;
    if (changedBuilding) state.issues = new Map();
    const level = levels.find((lv) => lv.ordinal === ordinal);
    $("#level-title").textContent = `${b.data.name} · level ${level ? level.short_name : ordinal}`;
    $("#level-select").replaceChildren(...levels.map((lv) => h("option",
      { value: lv.ordinal, selected: lv.ordinal === ordinal }, `${lv.short_name} (${lv.ordinal})`)));
    state.plan.setGeoreference(b.data.georeference);
    performance.mark("plan-data");
    // The survey check comes after the first paint: on a large level it costs the service
    // far more than the lamp list (every pair of close PWM frequencies is a finding), and
    // on a shared machine it would hold the paint back (tests/benchmarks/bench_console_paint.py).
    // So does the lamp table: 500 rows built before the plan's frame is on screen would hold
    // it back by their scripting and layout.
    canvasPainted(state.plan.canvas, () => {
      performance.mark("plan-painted");
      renderTable(levelLamps());
      runCheck();
    });
    showFloorPlan(buildingId, ordinal, state.plan);
    refreshPlan({ table: false });
    setMessage(msg, `${levelLamps().length} lamps on this level.`);
  } catch (err) {
    setMessage(msg, err.message, "error");
  }
}

/** Call `then` once the plan's next draw has reached the screen (the frame after it). */
function canvasPainted(canvas, then) {
  canvas.addEventListener("plan-drawn", () => requestAnimationFrame(() => then()), { once: true });
}
