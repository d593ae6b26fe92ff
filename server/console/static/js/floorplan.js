// A level's floor-plan image: upload it (stored by the service, so every installer sees the
// same plan), place it by two or more control points (a pixel of the image and where it is in
// the building), see each point's residual, remove it. The image is drawn under the plan's
// grid and lamps by the fit's matrix (docs/api.md#floor-plans). Once placed, the image can be
// dragged on the level plan (the drop shifts every control point's position alike), and turned
// and scaled about a pivot by its handles, keys or buttons (every control point's position is
// turned and scaled alike). Successive changes are stored one PUT at a time, each with the
// ETag the previous one returned, so quick key presses never conflict with each other.

import { api, ApiError, enc } from "./api.js";
import { $, fmt, h, setMessage } from "./dom.js";
import { turnPoint } from "./plan.js";

const state = { base: null, plan: null, info: null, etag: null, image: null, points: [], active: null, seq: 0,
  latest: null, want: null, writing: false };

const msg = () => $("#floor-message");

function failure(err) {
  if (err instanceof ApiError && err.status === 412) {
    return "Someone else changed this floor plan after you opened it: reload the level to see theirs.";
  }
  if (err instanceof ApiError && err.problem.errors?.length) {
    return `${err.message} ${err.problem.errors.map((e) => `${(e.loc || []).slice(1).join(".")}: ${e.msg}`).join("; ")}`;
  }
  return err.message;
}

function placed() {
  const fit = state.info?.fit;
  state.plan.setFloorPlan(fit && state.image
    ? { image: state.image, matrix: fit.matrix, width: state.info.width_px, height: state.info.height_px }
    : null);
}

function summary() {
  const info = state.info;
  if (!info) return "No floor plan for this level.";
  const size = `${info.width_px} × ${info.height_px} px ${info.media_type.replace("image/", "").toUpperCase()}`;
  const fit = info.fit;
  if (!fit) return `${size}, not placed yet: give two or more control points.`;
  const check = fit.redundancy === 0
    ? "the points only fix the fit (add one more to check it)"
    : `RMS residual ${fmt(fit.rms_m)} m over ${fit.residuals_m.length} points`;
  return `${size}, placed (${fit.model}): ${fmt(fit.scale_m_per_px[0] * 100, 2)} cm per pixel, ` +
    `turned ${fmt(Math.abs(fit.rotation_deg) < 0.05 ? 0 : fit.rotation_deg, 1)}°; ${check}.`;
}

function drawThumb() {
  const canvas = $("#floor-thumb");
  if (!state.image) return;
  const w = Math.max(canvas.clientWidth, 1);
  const k = w / state.image.width;
  const dpr = window.devicePixelRatio || 1;
  canvas.width = Math.round(w * dpr);
  canvas.height = Math.round(state.image.height * k * dpr);
  const ctx = canvas.getContext("2d");
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  ctx.drawImage(state.image, 0, 0, w, state.image.height * k);
  ctx.font = "bold 13px system-ui, sans-serif";
  state.points.forEach((p, i) => {
    if (!Number.isFinite(p.u) || !Number.isFinite(p.v)) return;
    ctx.strokeStyle = i === state.active ? "#0b57d0" : "#ad1457";
    ctx.lineWidth = 2;
    ctx.beginPath();
    ctx.arc(p.u * k, p.v * k, 6, 0, 2 * Math.PI);
    ctx.stroke();
    ctx.fillStyle = ctx.strokeStyle;
    ctx.fillText(String(i + 1), p.u * k + 8, p.v * k - 6);
  });
  canvas.dataset.scale = String(k);
}

function numberInput(i, key, label) {
  const value = state.points[i][key];
  return h("input", { type: "number", step: "any", "aria-label": `Point ${i + 1} ${label}`,
    value: Number.isFinite(value) ? value : "", "data-key": key,
    onfocus: () => activate(i),
    oninput: (ev) => { state.points[i][key] = ev.target.value === "" ? NaN : Number(ev.target.value); drawThumb(); } });
}

function activate(i) {
  if (state.active === i) return;
  state.active = i;
  for (const [n, tr] of [...document.querySelectorAll("#floor-points tbody tr")].entries()) {
    tr.classList.toggle("active", n === i);
  }
  drawThumb();
}

function renderPoints() {
  const residuals = state.info?.fit?.residuals_m || [];
  $("#floor-points tbody").replaceChildren(...state.points.map((p, i) => h("tr", { class: i === state.active ? "active" : "" },
    h("th", { scope: "row" }, String(i + 1)),
    h("td", {}, numberInput(i, "u", "u (px)")), h("td", {}, numberInput(i, "v", "v (px)")),
    h("td", {}, numberInput(i, "x", "x (m)")), h("td", {}, numberInput(i, "y", "y (m)")),
    h("td", { class: "num" }, p.fitted && residuals[i] !== undefined ? fmt(residuals[i]) : "—"),
    h("td", {}, h("button", { type: "button", "aria-label": `Remove point ${i + 1}`, onclick: () => {
      state.points.splice(i, 1);
      state.active = null;
      renderPoints();
    } }, "×")))));
  drawThumb();
}

function render() {
  $("#floor-summary").textContent = summary();
  $("#floor-delete").hidden = !state.info;
  $("#floor-editor").hidden = !state.info;
  const drag = $("#floor-drag");
  drag.hidden = !state.info?.fit;
  $("#floor-turn").hidden = drag.hidden;
  if (drag.hidden) setImageMode(false);
  renderPoints();
}

/** Drag mode: a drag on the level plan moves the placed image (Shift+arrows nudge it). */
function setImageMode(on) {
  $("#floor-drag").setAttribute("aria-pressed", String(on));
  if (state.plan) {
    state.plan.imageMode = on;
    state.plan.draw(); // the handles come and go with the mode
  }
}

/** The control points as last asked for (a write may still be on its way), else as stored. */
function currentPoints() {
  return state.latest || state.info.control_points;
}

/**
 * Store `points` as the placement. One PUT is in flight at a time: a change made meanwhile
 * waits and goes with the ETag the previous answer brought (If-Match: a change someone else
 * made is still refused), and only the last of several waiting changes is sent.
 */
function store(points, message) {
  state.latest = points;
  state.want = { points, message };
  if (!state.writing) flush();
}

async function flush() {
  state.writing = true;
  const seq = state.seq;
  while (state.want && seq === state.seq) {
    const { points, message } = state.want;
    state.want = null;
    try {
      const { data, etag } = await api("PUT", `${state.base}/placement`,
        { body: { model: state.info.fit.model, control_points: points }, ifMatch: state.etag });
      if (seq !== state.seq) break;
      adopt(data, etag);
      if (!state.want) {
        render();
        placed();
      }
      setMessage(msg(), `${message}; placement stored.`, "ok");
    } catch (err) {
      if (seq !== state.seq) break;
      state.want = null;
      state.latest = null;
      placed(); // back where the stored placement has it
      setMessage(msg(), failure(err), "error");
    }
  }
  state.writing = false;
  if (state.want && seq !== state.seq) state.want = null;
}

/** The image let go (dx, dy) metres from where it was: every control point's building
 * position moves by the same shift, so the fit (similarity or affine) moves by exactly it,
 * and the placement is stored again (If-Match: a change made meanwhile is refused). */
function dropImage(dx, dy) {
  if (!state.info?.fit) return;
  const points = currentPoints().map((c) => ({
    pixel: c.pixel, position: [+(c.position[0] + dx).toFixed(4), +(c.position[1] + dy).toFixed(4)] }));
  const along = (d, plus, minus) => `${fmt(Math.abs(d), 2)} m ${d < 0 ? minus : plus}`;
  store(points, `Image moved ${along(dx, "east", "west")} and ${along(dy, "north", "south")}`);
}

/** The image turned `angle` radians counter-clockwise and scaled by `factor` about `pivot`
 * (metres): every control point's building position is turned and scaled alike, so a
 * similarity or affine fit is turned and scaled by exactly that (a least-squares fit follows
 * a similarity of its targets), and the placement is stored again. */
function transformImage(angle, factor, pivot) {
  if (!state.info?.fit) return;
  const points = currentPoints().map((c) => ({
    pixel: c.pixel, position: turnPoint(c.position, angle, factor, pivot).map((v) => +v.toFixed(4)) }));
  const deg = (angle * 180) / Math.PI;
  const parts = [];
  if (Math.abs(deg) >= 0.005) parts.push(`turned ${fmt(Math.abs(deg), 1)}° ${deg > 0 ? "counter-clockwise" : "clockwise"}`);
  if (Math.abs(factor - 1) >= 1e-5) parts.push(`scaled ×${fmt(factor, 3)}`);
  store(points, `Image ${parts.join(" and ") || "unchanged"} about x ${fmt(pivot[0], 2)}, y ${fmt(pivot[1], 2)} m`);
}

function adopt(info, etag) {
  state.info = info;
  state.etag = etag;
  if (!state.want) state.latest = null;
  state.points = info.control_points.map((c) => ({ u: c.pixel[0], v: c.pixel[1], x: c.position[0], y: c.position[1], fitted: true }));
  state.active = null;
}

/** Forget the previous level's plan; no upload until the new level's is known. */
export function leaveFloorPlan(plan) {
  state.seq += 1;
  state.base = null;
  state.plan = plan;
  plan.onImageDrop = dropImage;
  plan.onImageTransform = transformImage;
  state.want = null;
  state.latest = null;
  state.info = null;
  state.image = null;
  state.points = [];
  plan.setFloorPlan(null);
  $("#floor-file").disabled = true;
  setMessage(msg(), "");
  render();
}

/** Show the level's floor plan (none: the panel offers an upload). */
export async function showFloorPlan(buildingId, ordinal, plan) {
  leaveFloorPlan(plan);
  const seq = state.seq;
  state.base = `/v1/buildings/${enc(buildingId)}/levels/${ordinal}/floor-plan`;
  try {
    // The building's list, not the level's own route: a level without a plan is no 404.
    const { data: page } = await api("GET", `/v1/buildings/${enc(buildingId)}/floor-plans`);
    const found = page.items.find((p) => p.level === ordinal);
    if (found) {
      const { data: blob, etag } = await api("GET", `${state.base}/image`, { blob: true });
      const image = await createImageBitmap(blob);
      if (seq !== state.seq) return; // another level was opened meanwhile
      state.image = image;
      adopt(found, etag);
    }
  } catch (err) {
    if (seq !== state.seq) return;
    setMessage(msg(), failure(err), "error");
  }
  if (seq !== state.seq) return;
  $("#floor-file").disabled = false;
  render();
  placed();
}

async function upload(ev) {
  const file = ev.target.files[0];
  ev.target.value = "";
  if (!file) return;
  state.seq += 1; // a level's plan still loading must not overwrite this one
  try {
    const { data, etag } = await api("PUT", `${state.base}/image`,
      { body: file, type: file.type || "application/octet-stream", ifMatch: state.info ? state.etag : undefined });
    state.image = await createImageBitmap(file);
    adopt(data, etag);
    state.points = [{ u: NaN, v: NaN, x: NaN, y: NaN }, { u: NaN, v: NaN, x: NaN, y: NaN }];
    render();
    placed();
    setMessage(msg(), `${file.name} stored. Now give two or more control points.`, "ok");
  } catch (err) {
    setMessage(msg(), `${file.name}: ${failure(err)}`, "error");
  }
}

async function place() {
  const incomplete = state.points.findIndex((p) => ["u", "v", "x", "y"].some((k) => !Number.isFinite(p[k])));
  if (incomplete >= 0) {
    setMessage(msg(), `Point ${incomplete + 1} is not complete: it needs u, v, x and y.`, "error");
    return;
  }
  try {
    const body = { model: $("#floor-model").value,
      control_points: state.points.map((p) => ({ pixel: [p.u, p.v], position: [p.x, p.y] })) };
    const { data, etag } = await api("PUT", `${state.base}/placement`, { body, ifMatch: state.etag });
    adopt(data, etag);
    render();
    placed();
    state.plan.fit();
    setMessage(msg(), "Placed.", "ok");
  } catch (err) {
    setMessage(msg(), failure(err), "error");
  }
}

async function remove() {
  try {
    await api("DELETE", state.base, { ifMatch: state.etag });
    state.info = null;
    state.image = null;
    state.points = [];
    render();
    placed();
    setMessage(msg(), "Floor plan removed.", "ok");
  } catch (err) {
    setMessage(msg(), failure(err), "error");
  }
}

/** A tap on the level plan gives the active control point its building position, while it
 * has none; returns whether the tap was taken (else it selects or places a lamp). */
export function takePosition(x, y) {
  const p = state.points[state.active];
  if (!state.info || !p || (Number.isFinite(p.x) && Number.isFinite(p.y))) return false;
  p.x = +x.toFixed(3);
  p.y = +y.toFixed(3);
  renderPoints();
  setMessage(msg(), `Point ${state.active + 1} is at x ${p.x}, y ${p.y} m.`);
  return true;
}

let wired = false;
export function wireFloorPlan() {
  if (wired) return;
  wired = true;
  $("#floor-file").addEventListener("change", upload);
  $("#floor-place").addEventListener("click", place);
  $("#floor-delete").addEventListener("click", remove);
  $("#floor-drag").addEventListener("click", (ev) => {
    const on = ev.currentTarget.getAttribute("aria-pressed") !== "true";
    setImageMode(on);
    setMessage(msg(), on ? "Drag the image on the level plan to move it (or Shift+arrow keys on the plan); " +
      "drag its round handle to turn it and its square one to scale it, about the cross (which can be dragged too), " +
      "or press [ ] to turn and , . to scale." : "");
  });
  for (const b of document.querySelectorAll("#floor-turn [data-turn]")) {
    const [deg, factor] = b.dataset.turn.split(" ").map(Number);
    b.addEventListener("click", () => state.plan.turnImage((deg * Math.PI) / 180, factor));
  }
  $("#floor-add-point").addEventListener("click", () => {
    state.points.push({ u: NaN, v: NaN, x: NaN, y: NaN });
    state.active = state.points.length - 1;
    renderPoints();
  });
  // A tap on the image gives the active point (or a new one) its pixel.
  $("#floor-thumb").addEventListener("click", (ev) => {
    const k = Number(ev.currentTarget.dataset.scale);
    if (!state.image || !k) return;
    if (state.active === null || !state.points[state.active]) {
      state.points.push({ u: NaN, v: NaN, x: NaN, y: NaN });
      state.active = state.points.length - 1;
    }
    const p = state.points[state.active];
    p.u = Math.round((ev.offsetX / k) * 10) / 10;
    p.v = Math.round((ev.offsetY / k) * 10) / 10;
    renderPoints();
    setMessage(msg(), `Point ${state.active + 1} is at pixel (${p.u}, ${p.v}); now tap where it is on the plan, or type x and y.`);
  });
}
