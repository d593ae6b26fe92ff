// The frame inspector: upload a frame to POST /v1/locate/frame, then draw what the service
// saw on a downscaled preview (outline ellipse, centre, beacon, stripe axis, signal, the lamp
// it was identified as or why not) and the fix on the level plan with its 95 % ellipse and
// heading (and every algorithm's estimate when "all" was asked).

import { api, CONSOLE_DEVICE, enc, listAll } from "./api.js";
import { $, fmt, h, setMessage, signalText } from "./dom.js";
import { COLORS, Plan } from "./plan.js";
import { wireZoom } from "./level.js";

const PREVIEW_MAX_PX = 1280;
const OVERLAY = { identified: "#00e676", unidentified: "#ff9100", beacon: "#40c4ff", stripes: "#ffea00" };
// `frame`: a frame kept by the building (store_raw_frames) and fetched from the fix log, used
// by "Locate" until another file is chosen: {blob, name, label}.
const state = { plan: null, cameras: [], lampsByBuilding: new Map(), bitmap: null, pending: null,
  readOnly: false, frame: null };

/** Open the inspector on a logged fix's features (kept for every logged frame fix). */
export function inspectFeatures(features, when) {
  state.pending = { features, when };
  location.hash = "#/frame";
}

/** Open the inspector on a logged frame fix whose frame the building kept: the frame is
 * fetched (GET …/fixes/{request_id}/frame) and sent again to POST /v1/locate/frame with the
 * meta it was first sent with (the fix's `inputs`). */
export function inspectStoredFrame(buildingId, fix, when) {
  state.pending = { stored: { buildingId, requestId: fix.request_id, meta: fix.inputs || {} }, when };
  location.hash = "#/frame";
}

/** Sensor-grid pixel -> stored-frame pixel for a frame stored turned by 90° (server/vision/turn.py). */
export function sensorToStored(flags, width, height) {
  if (flags.includes("frame-turned-90")) return ([u, v]) => [width - 1 - v, u];
  if (flags.includes("frame-turned-90-ccw")) return ([u, v]) => [v, height - 1 - u];
  return ([u, v]) => [u, v];
}

function stripeAxis(flags, camera) {
  const detected = flags.find((f) => f.startsWith("rolling-axis-detected:"));
  if (detected) return detected.split(":")[1];
  return camera?.rolling_axis || "rows";
}

/** Draw one detection; `view` maps stored-frame pixels to the canvas: (u - ox) · scale. */
function drawDetection(ctx, det, map, view, axis) {
  const { scale, ox = 0, oy = 0, label = true } = view;
  const color = det.identified ? OVERLAY.identified : OVERLAY.unidentified;
  const [cu, cv] = map(det.center_px);
  const [x, y] = [(cu - ox) * scale, (cv - oy) * scale];
  ctx.lineWidth = 2;
  ctx.strokeStyle = color;
  let half = 12;
  if (det.ellipse) {
    const e = det.ellipse;
    const a = (e.angle_deg * Math.PI) / 180;
    const [eu, ev] = map([e.center_px[0] + Math.cos(a), e.center_px[1] + Math.sin(a)]);
    const [mu, mv] = map(e.center_px);
    const angle = Math.atan2(ev - mv, eu - mu);
    ctx.beginPath();
    ctx.ellipse((mu - ox) * scale, (mv - oy) * scale, Math.max((e.major_px / 2) * scale, 2),
      Math.max((e.minor_px / 2) * scale, 2), angle, 0, 2 * Math.PI);
    ctx.stroke();
    half = Math.max((e.major_px / 2) * scale, 8);
  } else {
    ctx.setLineDash([4, 3]);
    ctx.strokeRect(x - half, y - half, 2 * half, 2 * half);
    ctx.setLineDash([]);
  }
  // Stripes run along the sensor's rows (or columns): the shutter's read-out lines.
  const dir = axis === "columns" ? [0, 1] : [1, 0];
  const [su, sv] = map([det.center_px[0] + dir[0] * 100, det.center_px[1] + dir[1] * 100]);
  const len = Math.hypot(su - cu, sv - cv) || 1;
  const [dx, dy] = [(su - cu) / len, (sv - cv) / len];
  ctx.strokeStyle = OVERLAY.stripes;
  ctx.setLineDash([5, 4]);
  ctx.beginPath();
  ctx.moveTo(x - dx * half * 1.3, y - dy * half * 1.3);
  ctx.lineTo(x + dx * half * 1.3, y + dy * half * 1.3);
  ctx.stroke();
  ctx.setLineDash([]);
  // The centre cross.
  ctx.strokeStyle = color;
  ctx.lineWidth = 2;
  ctx.beginPath();
  ctx.moveTo(x - 7, y); ctx.lineTo(x + 7, y);
  ctx.moveTo(x, y - 7); ctx.lineTo(x, y + 7);
  ctx.stroke();
  if (det.beacon_px) {
    const [bu, bv] = map(det.beacon_px);
    ctx.strokeStyle = OVERLAY.beacon;
    ctx.beginPath();
    ctx.arc((bu - ox) * scale, (bv - oy) * scale, 5, 0, 2 * Math.PI);
    ctx.stroke();
  }
  if (!label) return;
  // The label in white on black, so the outline's colour marks only the outline and centre.
  ctx.font = "bold 14px system-ui, sans-serif";
  ctx.textBaseline = "bottom";
  ctx.lineWidth = 3;
  ctx.strokeStyle = "#000";
  const text = `${det.n}. ${det.label}`;
  ctx.strokeText(text, x + half * 0.75 + 4, y - half * 0.75);
  ctx.fillStyle = "#fff";
  ctx.fillText(text, x + half * 0.75 + 4, y - half * 0.75);
}

/** Every detection of an answer (or of a 422's problem body), numbered. */
export function detectionsOf(body) {
  const out = [];
  // The margin rides on the answer's `lamps` (the echoed features are a /v1/locate body).
  const margins = new Map((body?.lamps || []).map((l) => [l.lamp_id, l.decode_margin]));
  for (const o of body?.features?.observations || []) {
    out.push({ identified: true, label: o.lamp_id, center_px: o.center_px, ellipse: o.ellipse,
      beacon_px: o.beacon_px, signal: o.signal, decode_score: o.decode_score,
      decode_margin: margins.get(o.lamp_id) });
  }
  for (const u of body?.unidentified || []) {
    out.push({ identified: false, label: u.reason, center_px: u.center_px, signal: u.signal,
      decode_score: u.decode_score, decode_margin: u.decode_margin, candidates: u.candidates || [],
      reason: u.reason });
  }
  out.forEach((d, i) => { d.n = i + 1; });
  return out;
}

function detectionText(d) {
  const parts = [`${d.n}. `];
  if (d.identified) parts.push(`lamp ${d.label}, identified`);
  else parts.push(`not used: ${d.reason}`);
  parts.push(` · signal ${d.signal ? signalText(d.signal) : "unread"}`);
  if (d.decode_score !== null && d.decode_score !== undefined) parts.push(` · decode score ${fmt(d.decode_score, 2)}`);
  // No margin: no second registered signal competed (an ITF code, a building's only frequency).
  if (d.decode_margin !== undefined && d.signal) {
    parts.push(d.decode_margin === null ? " · margin: no runner-up"
      : ` · margin ${fmt(d.decode_margin, 1)} nats over the runner-up`);
  }
  parts.push(` · centre (${fmt(d.center_px[0], 1)}, ${fmt(d.center_px[1], 1)}) px`);
  if (d.ellipse) parts.push(` · outline ${fmt(d.ellipse.major_px, 1)} × ${fmt(d.ellipse.minor_px, 1)} px`);
  if (d.identified) parts.push(d.beacon_px ? " · beacon found" : " · no beacon");
  if (d.candidates?.length) {
    parts.push(` · candidates: ${d.candidates.map((c) => `${c.lamp_id} (${fmt(c.log_likelihood_below_best, 1)} nats below the best)`).join(", ")}`);
  }
  return parts.join("");
}

const CROP_PX = 168;

/** The detection at full resolution: a crop of the frame around it, overlay included. */
function crop(det, map, axis) {
  const canvas = h("canvas", { class: "crop", width: CROP_PX, height: CROP_PX, role: "img",
    "aria-label": `Close-up of detection ${det.n}` });
  const [cu, cv] = map(det.center_px);
  const size = Math.max((det.ellipse ? det.ellipse.major_px : 40) * 1.8, 48);
  const scale = CROP_PX / size;
  const [ox, oy] = [cu - size / 2, cv - size / 2];
  const ctx = canvas.getContext("2d");
  ctx.fillStyle = "#000";
  ctx.fillRect(0, 0, CROP_PX, CROP_PX);
  if (state.bitmap) ctx.drawImage(state.bitmap, ox, oy, size, size, 0, 0, CROP_PX, CROP_PX);
  drawDetection(ctx, det, map, { scale, ox, oy, label: false }, axis);
  return canvas;
}

async function drawPreview(file) {
  state.bitmap?.close?.();
  state.bitmap = await createImageBitmap(file);
  const bmp = state.bitmap;
  const canvas = $("#frame-canvas");
  const scale = Math.min(1, PREVIEW_MAX_PX / bmp.width);
  canvas.width = Math.round(bmp.width * scale);
  canvas.height = Math.round(bmp.height * scale);
  const ctx = canvas.getContext("2d");
  ctx.drawImage(bmp, 0, 0, canvas.width, canvas.height);
  canvas.dataset.scale = String(scale);
  canvas.dataset.width = String(bmp.width);
  canvas.dataset.height = String(bmp.height);
  return { ctx, scale, width: bmp.width, height: bmp.height };
}

/** A blank frame of the camera's size, for features whose frame was not kept. */
function blankPreview(camera) {
  state.bitmap?.close?.();
  state.bitmap = null;
  const canvas = $("#frame-canvas");
  const scale = Math.min(1, PREVIEW_MAX_PX / camera.width);
  canvas.width = Math.round(camera.width * scale);
  canvas.height = Math.round(camera.height * scale);
  const ctx = canvas.getContext("2d");
  ctx.fillStyle = "#222";
  ctx.fillRect(0, 0, canvas.width, canvas.height);
  canvas.dataset.scale = String(scale);
  return { ctx, scale, width: camera.width, height: camera.height };
}

/** Re-run a logged fix's features through POST /v1/locate and show them. */
async function runPending() {
  if (state.pending.stored) { await runStored(); return; }
  const { features, when } = state.pending;
  state.pending = null;
  const msg = $("#frame-message");
  const camera = features.camera || state.cameras.find((c) => c.camera_id === features.camera_id);
  if (!camera) { setMessage(msg, `Camera ${features.camera_id} is not registered any more.`, "error"); return; }
  const preview = blankPreview(camera);
  try {
    const { data: body } = await api("POST", "/v1/locate", { body: features, headers: CONSOLE_DEVICE });
    overlay(preview, { ...body, features, unidentified: [] }, camera);
    await showFix(body, features.building_id);
    setMessage(msg, `The features of the fix of ${when}, located again with ${body.algorithm} (the frame itself was not kept).`, "ok");
  } catch (err) {
    overlay(preview, { features, quality_flags: [] }, camera);
    setMessage(msg, `No fix from the logged features: ${err.message}`, "error");
  }
  $("#frame-caption").textContent = `What the frame pipeline measured in a ${camera.width} × ${camera.height} px frame (not kept).`;
}

function overlay(preview, body, camera) {
  const flags = body?.quality_flags || [];
  const map = sensorToStored(flags, preview.width, preview.height);
  const axis = stripeAxis(flags, camera);
  const dets = detectionsOf(body);
  for (const d of dets) drawDetection(preview.ctx, d, map, { scale: preview.scale }, axis);
  $("#frame-canvas").dataset.detections = String(dets.length);
  $("#detections").replaceChildren(...(dets.length
    ? dets.map((d) => h("li", { class: d.identified ? "detection" : "detection sev-warning" },
      crop(d, map, axis), h("span", {}, detectionText(d))))
    : [h("li", {}, "No lamp detected.")]));
  $("#frame-caption").textContent =
    `${preview.width} × ${preview.height} px frame, shown at ${Math.round(preview.scale * 100)} %. ` +
    `Green: identified lamps; orange: detections not used; yellow dashes: stripe axis (${axis}); blue: beacon.`;
}

async function lampsOf(buildingId) {
  if (!state.lampsByBuilding.has(buildingId)) {
    state.lampsByBuilding.set(buildingId, await listAll(`/v1/buildings/${enc(buildingId)}/lamps`));
  }
  return state.lampsByBuilding.get(buildingId);
}

function fixMarker(est, color, small = false) {
  const m = est.covariance?.matrix;
  return {
    x: est.position.x, y: est.position.y,
    cov: m ? [[m[0][0], m[0][1]], [m[1][0], m[1][1]]] : null,
    r95: est.accuracy?.horizontal_m ?? NaN,
    heading_deg: est.heading_deg ?? NaN,
    color, small, label: "",
  };
}

async function showLamps(buildingId, ordinal) {
  // A locate-only key may not read the lamps: the plan shows the fix on the bare grid.
  const lamps = state.readOnly ? [] : await lampsOf(buildingId);
  state.plan.fitted = false;
  state.plan.setLamps(lamps.filter((l) => l.level === ordinal).map((l) => ({ ...l, severity: "ok" })));
}

async function showFix(body, buildingId) {
  await showLamps(buildingId, body.level ? body.level.ordinal : 0);
  // The other algorithms' estimates first, so the answer is drawn on top of them.
  const markers = (body.estimates || []).filter((e) => e.algorithm !== body.algorithm)
    .map((e) => fixMarker(e, COLORS.estimate, true));
  markers.push(fixMarker(body, COLORS.fix));
  state.plan.setFixes(markers);
  state.plan.fit();
  const p = body.position;
  $("#fix-caption").textContent =
    `Fix (${body.algorithm}): x ${fmt(p.x)} m, y ${fmt(p.y)} m, z ${fmt(p.z)} m; 95 % radius ` +
    `${fmt(body.accuracy.horizontal_m)} m; heading ${body.heading_deg === null ? "unknown" : `${fmt(body.heading_deg, 1)}°`}` +
    `${body.level ? `; level ${body.level.short_name}` : ""}. Pink: the fix, its 95 % ellipse (solid) and circle (dashed)` +
    `${markers.length > 1 ? "; purple: the other algorithms' estimates" : ""}.`;
  const others = (body.estimates || []).filter((e) => e.algorithm !== body.algorithm);
  $("#estimates").replaceChildren(...[body, ...others].map((e, i) => h("li", {},
    `${i === 0 ? "answer" : "estimate"} · ${e.algorithm}: x ${fmt(e.position.x)}, y ${fmt(e.position.y)}, ` +
    `z ${fmt(e.position.z)} m, 95 % ${fmt(e.accuracy?.horizontal_m)} m`)),
    ...(body.failed || []).map((f) => h("li", { class: "sev-warning" }, `failed · ${f.algorithm}: ${f.reason}`)));
}

/** Lists to choose the building and camera from, or (a locate-only key, which may list
 * neither) fields to type their ids into. */
function idFields(readOnly) {
  for (const [what, name] of [["building", "Building"], ["camera", "Camera"]]) {
    const select = $(`#ff-${what}`);
    const typed = $(`#ff-${what}-id`);
    select.hidden = readOnly;
    select.required = !readOnly;
    typed.hidden = !readOnly;
    typed.required = readOnly;
    const label = $(`#ff-${what}-label`);
    label.htmlFor = readOnly ? typed.id : select.id;
    label.textContent = readOnly ? `${name} id` : name;
  }
}

function chosen(form, what) {
  return (state.readOnly ? form.querySelector(`#ff-${what}-id`).value.trim()
    : form.querySelector(`#ff-${what}`).value);
}

function metaOf(form) {
  const meta = { building_id: chosen(form, "building"),
    camera_id: chosen(form, "camera"),
    algorithm: form.querySelector("#ff-algorithm").value };
  const height = form.querySelector("#ff-height").value;
  if (height !== "") meta.receiver_height_m = Number(height);
  const hint = form.querySelector("#ff-hint").value.trim();
  if (hint) meta.lamp_hint = hint;
  const angles = ["yaw", "pitch", "roll"].map((k) => form.querySelector(`#ff-${k}`).value);
  if (angles.some((v) => v !== "")) {
    const [yaw, pitch, roll] = angles.map((v) => (v === "" ? 0 : Number(v)));
    meta.orientation = { euler_deg: { yaw, pitch, roll } };
  }
  return meta;
}

/** Put a meta's values in the form, so a re-run with other choices starts from them. */
function fillForm(meta) {
  const set = (sel, value) => { const el = $(sel); if (value !== undefined && value !== null) el.value = String(value); };
  set(state.readOnly ? "#ff-building-id" : "#ff-building", meta.building_id);
  set(state.readOnly ? "#ff-camera-id" : "#ff-camera", meta.camera_id);
  set("#ff-algorithm", meta.algorithm);
  $("#ff-height").value = meta.receiver_height_m ?? "";
  $("#ff-hint").value = meta.lamp_hint ?? "";
  const euler = meta.orientation?.euler_deg || {};
  for (const k of ["yaw", "pitch", "roll"]) $(`#ff-${k}`).value = euler[k] ?? "";
}

/** The kept frame of a logged fix, located again with the meta it was sent with. */
async function runStored() {
  const { stored: { buildingId, requestId, meta }, when } = state.pending;
  state.pending = null;
  const msg = $("#frame-message");
  setMessage(msg, "Fetching the kept frame…");
  let blob;
  try {
    ({ data: blob } = await api("GET",
      `/v1/buildings/${enc(buildingId)}/fixes/${enc(requestId)}/frame`, { blob: true }));
  } catch (err) {
    setMessage(msg, `The frame of the fix of ${when} cannot be read: ${err.message}`, "error");
    return;
  }
  useFrame({ blob, name: `fix-${requestId}`, label: `the kept frame of the fix of ${when}` });
  fillForm(meta);
  await locateFrame(blob, `fix-${requestId}`, { ...meta, building_id: meta.building_id || buildingId },
    `The kept frame of the fix of ${when}, located again`);
}

/** Use a kept frame for "Locate" (until a file is chosen), or none. */
function useFrame(frame) {
  state.frame = frame;
  const input = $("#ff-image");
  input.required = !frame;
  if (frame) input.value = "";
  $("#ff-image-note").textContent = frame ? `Using ${frame.label}; choose a file to use another frame.` : "";
}

async function submit(ev) {
  ev.preventDefault();
  const form = ev.target;
  const file = form.querySelector("#ff-image").files[0];
  const frame = file ? { blob: file, name: file.name, label: file.name } : state.frame;
  if (!frame) { setMessage($("#frame-message"), "Choose a frame first.", "error"); return; }
  await locateFrame(frame.blob, frame.name, metaOf(form), "Located");
}

/** Send a frame to POST /v1/locate/frame and draw the answer (or the problem's detections). */
async function locateFrame(blob, name, meta, what) {
  const msg = $("#frame-message");
  const camera = state.cameras.find((c) => c.camera_id === meta.camera_id);
  setMessage(msg, "Locating…");
  const preview = await drawPreview(blob).catch(() => null);
  if (!preview) { setMessage(msg, "The browser cannot read this file as an image.", "error"); return; }
  const data = new FormData();
  data.append("image", blob, name);
  data.append("meta", JSON.stringify(meta));
  state.plan.setFixes([]);
  try {
    const { data: body } = await api("POST", "/v1/locate/frame", { body: data, headers: CONSOLE_DEVICE });
    overlay(preview, body, camera);
    await showFix(body, meta.building_id);
    setMessage(msg, `${what} with ${body.algorithm} in ${fmt(body.timing_ms.total, 0)} ms.`, "ok");
  } catch (err) {
    overlay(preview, err.problem, camera);
    await showLamps(meta.building_id, 0).catch(() => {});
    $("#fix-caption").textContent = "No fix.";
    $("#estimates").replaceChildren();
    const why = err.status === 403
      ? "This key may not locate: the frame inspector needs an admin key or one that also holds the locate scope."
      : err.message;
    setMessage(msg, `No fix: ${why}`, "error");
  }
}

let wired = false;
export async function showFrame(buildingId, canLocate, canSurvey = true) {
  const msg = $("#frame-message");
  if (!wired) {
    wired = true;
    state.plan = new Plan($("#frame-plan"));
    wireZoom($("#frame-plan").parentElement, state.plan);
    $("#frame-form").addEventListener("submit", submit);
    $("#ff-image").addEventListener("change", () => useFrame(null));
  }
  state.readOnly = !canSurvey;
  idFields(state.readOnly);
  if (!canLocate) {
    setMessage(msg, "This key holds the survey scope only: the inspector can show frames once " +
      "signed in with an admin key or one that also holds locate.", "error");
  }
  if (state.readOnly) {
    if (buildingId) $("#ff-building-id").value = buildingId;
    setMessage(msg, "This key holds the locate scope only: type the building and camera ids. " +
      "The fix is drawn without the building's lamps, which only a survey key may read.");
    return;
  }
  try {
    const [buildings, cameras] = await Promise.all([listAll("/v1/buildings"), listAll("/v1/cameras")]);
    state.cameras = cameras;
    const bSel = $("#ff-building");
    const current = buildingId || bSel.value;
    bSel.replaceChildren(...buildings.map((b) => h("option", { value: b.building_id, selected: b.building_id === current },
      `${b.name} (${b.building_id})`)));
    const cSel = $("#ff-camera");
    const cam = cSel.value;
    cSel.replaceChildren(...cameras.map((c) => h("option", { value: c.camera_id, selected: c.camera_id === cam },
      `${c.camera_id} (${c.width} × ${c.height})`)));
    state.lampsByBuilding.clear();
    if (state.pending) await runPending();
  } catch (err) {
    setMessage(msg, err.message, "error");
  }
}
