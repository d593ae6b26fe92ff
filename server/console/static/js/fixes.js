// Recent fixes of a building that keeps a fix log: each on the plan with its 95 % circle and
// age, filterable by device (the app's X-Device-ID) and time.

import { api, ApiError, enc, listAll } from "./api.js";
import { $, fmt, h, setMessage } from "./dom.js";
import { COLORS, Plan } from "./plan.js";
import { wireZoom } from "./level.js";
import { inspectFeatures, inspectStoredFrame } from "./frame.js";

const state = { plan: null, buildingId: null };

const CELL_M = 0.5;
// The stated 95 % radius of a cell's fixes (their median), from good to poor.
const BANDS = [[0.05, "rgba(30,125,50,0.45)", "< 5 cm"], [0.15, "rgba(124,179,66,0.45)", "5–15 cm"],
  [0.5, "rgba(251,192,45,0.5)", "15–50 cm"], [Infinity, "rgba(198,40,40,0.45)", "> 50 cm"]];

/** The fixes binned into squares of CELL_M, each tinted by its median stated 95 % radius. */
export function accuracyCells(located) {
  const bins = new Map();
  for (const f of located) {
    const r = f.result.accuracy?.horizontal_m;
    if (!Number.isFinite(r)) continue;
    const [i, j] = [Math.floor(f.result.position.x / CELL_M), Math.floor(f.result.position.y / CELL_M)];
    const key = `${i},${j}`;
    if (!bins.has(key)) bins.set(key, { i, j, radii: [] });
    bins.get(key).radii.push(r);
  }
  return [...bins.values()].map(({ i, j, radii }) => {
    radii.sort((a, b) => a - b);
    const median = radii[Math.floor(radii.length / 2)];
    const band = BANDS.find(([limit]) => median < limit);
    return { x0: i * CELL_M, y0: j * CELL_M, size: CELL_M, color: band[1], median, n: radii.length };
  });
}

function age(iso) {
  const s = Math.max(0, (Date.now() - Date.parse(iso)) / 1000);
  if (s < 90) return `${Math.round(s)} s ago`;
  if (s < 5400) return `${Math.round(s / 60)} min ago`;
  return `${(s / 3600).toFixed(1)} h ago`;
}

/** A logged fix's ways into the inspector: its kept frame (the building stores raw frames),
 * re-run through /v1/locate/frame, and its extracted features, re-run through /v1/locate. */
function inspectButtons(f) {
  const when = age(f.created_at);
  const out = [];
  if (f.frame_stored) {
    out.push(h("button", { type: "button", "aria-label": `Inspect the frame of the fix of ${when}`,
      onclick: () => inspectStoredFrame(state.buildingId, f, when) }, "Frame"));
  }
  if (f.result?.features) {
    out.push(h("button", { type: "button", "aria-label": `Inspect the features of the fix of ${when}`,
      onclick: () => inspectFeatures(f.result.features, when) }, "Features"));
  }
  return out.length ? out : ["—"];
}

async function load() {
  const msg = $("#fixes-message");
  const device = $("#fx-device").value.trim();
  const hours = Number($("#fx-hours").value || 24);
  const base = `/v1/buildings/${enc(state.buildingId)}`;
  try {
    const query = device ? `?device_id=${enc(device)}` : "";
    const [page, lamps, building] = await Promise.all([
      api("GET", `${base}/fixes${query}${query ? "&" : "?"}limit=500`), listAll(`${base}/lamps`), api("GET", base)]);
    const since = Date.now() - hours * 3600 * 1000;
    const fixes = page.data.items.filter((f) => Date.parse(f.created_at) >= since);
    const located = fixes.filter((f) => f.result && f.result.position);
    state.plan.setGeoreference(building.data.georeference);
    state.plan.setLamps(lamps.map((l) => ({ ...l, severity: "ok" })));
    state.plan.setFixes(located.map((f) => ({
      x: f.result.position.x, y: f.result.position.y, r95: f.result.accuracy?.horizontal_m ?? NaN,
      heading_deg: f.result.heading_deg ?? NaN, color: COLORS.fix, small: true, label: age(f.created_at),
    })));
    const cells = $("#fx-heat").checked ? accuracyCells(located) : [];
    state.plan.setCells(cells);
    state.plan.canvas.dataset.cells = String(cells.length);
    state.plan.fit();
    $("#fixes-table tbody").replaceChildren(...fixes.map((f) => h("tr", {},
      h("td", {}, `${new Date(f.created_at).toLocaleString()} (${age(f.created_at)})`),
      h("td", {}, f.outcome), h("td", {}, f.algorithm || "—"),
      h("td", { class: "num" }, fmt(f.result?.position?.x)), h("td", { class: "num" }, fmt(f.result?.position?.y)),
      h("td", { class: "num" }, fmt(f.result?.accuracy?.horizontal_m)),
      h("td", { class: "actions" }, ...inspectButtons(f)))));
    // Say why a fix offers no frame: the building keeps none unless its privacy settings say so.
    const privacy = await api("GET", `${base}/privacy`).then((r) => r.data).catch(() => null);
    const frames = privacy && !privacy.store_raw_frames && fixes.length
      ? " Frames are not kept here (privacy store_raw_frames is off): Features re-runs what the service measured."
      : "";
    setMessage(msg, `${fixes.length} fixes in the last ${hours} h (${located.length} with a position).${frames}`);
  } catch (err) {
    const text = err instanceof ApiError && err.status === 404 ? `${err.message}` : err.message;
    setMessage(msg, text, "error");
  }
}

export async function showFixes(buildingId) {
  if (!state.plan) {
    state.plan = new Plan($("#fixes-plan"));
    wireZoom($("#fixes-plan").parentElement, state.plan);
    $("#fixes-form").addEventListener("submit", (ev) => { ev.preventDefault(); load(); });
    $("#fx-heat").addEventListener("change", load);
    $("#fx-legend").replaceChildren(`Heat map: median stated 95 % radius per ${CELL_M} m square: `,
      ...BANDS.map(([, color, text]) => h("span", { class: `band band-${BANDS.findIndex((b) => b[1] === color)}` }, text)));
  }
  state.buildingId = buildingId;
  $("#fixes-title").textContent = `Fixes · ${buildingId}`;
  state.plan.fitted = false;
  await load();
}
