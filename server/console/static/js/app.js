// The console's shell: sign-in, the hash router (#/buildings, #/b/<id>/level/<ordinal>,
// #/frame, #/b/<id>/fixes, #/report) and the buildings list. Nothing secret is ever put in the URL.

import { api, clearKey, dropPrefetched, enc, getKey, listAll, setKey, whoAmI } from "./api.js";
import { $, h, setMessage } from "./dom.js";
import { showLevel } from "./level.js";


const session = { scopes: [] };

function showView(id) {
  for (const v of document.querySelectorAll(".view")) v.hidden = v.id !== id;
  const signedIn = id !== "view-signin";
  $("#nav").hidden = !signedIn;
  $("#sign-out").hidden = !signedIn;
}

function focusMain() {
  const heading = $("main .view:not([hidden]) h1");
  if (heading) {
    heading.tabIndex = -1;
    heading.focus({ preventScroll: true });
  }
}

async function signIn(secret) {
  setKey(secret);
  const me = await whoAmI();
  session.scopes = me.scopes;
  sessionStorage.setItem("onelamp.scopes", JSON.stringify(me.scopes));
}

function renderWho() {
  const scopes = JSON.parse(sessionStorage.getItem("onelamp.scopes") || "[]");
  session.scopes = scopes;
  $("#who").textContent = scopes.length
    ? `Signed in · scopes: ${scopes.join(", ")}${canSurvey() ? "" : " (frame inspector only)"}` : "";
  for (const a of document.querySelectorAll("#nav [data-needs=survey]")) a.hidden = !canSurvey();
}

export function canLocate() {
  return session.scopes.includes("locate") || session.scopes.includes("admin");
}

/** A key without survey (or admin) reads no building, lamp or camera: it may only locate. */
export function canSurvey() {
  return session.scopes.includes("survey") || session.scopes.includes("admin");
}

async function showBuildings() {
  showView("view-buildings");
  const list = $("#building-list");
  const msg = $("#buildings-message");
  list.replaceChildren(h("li", {}, "Loading…"));
  try {
    const buildings = await listAll("/v1/buildings");
    const cards = await Promise.all(buildings.map(async (b) => {
      const levels = await listAll(`/v1/buildings/${enc(b.building_id)}/levels`);
      return h("li", {},
        h("h2", {}, b.name),
        h("p", {}, `id ${b.building_id}`, b.georeference ? " · georeferenced" : ""),
        h("ul", { class: "levels", "aria-label": `Levels of ${b.name}` },
          levels.length
            ? levels.map((lv) => h("li", {}, h("a", { href: `#/b/${enc(b.building_id)}/level/${lv.ordinal}` },
              `Level ${lv.short_name} (${lv.ordinal})`)))
            : h("li", {}, "No levels yet")),
        h("p", {}, h("a", { href: `#/b/${enc(b.building_id)}/fixes` }, "Fixes"), " · ",
          h("a", { href: `#/frame/${enc(b.building_id)}` }, "Inspect a frame")),
        levelForm(b.building_id, levels));
    }));
    list.replaceChildren(...(cards.length ? cards : [h("li", {}, "No buildings yet: create one below.")]));
    setMessage(msg, "");
  } catch (err) {
    list.replaceChildren();
    setMessage(msg, err.message, "error");
  }
}

/** "Add level" for one building: ordinal, short name, elevation. */
function levelForm(buildingId, levels) {
  const id = (k) => `nl-${buildingId}-${k}`;
  const next = levels.length ? Math.max(...levels.map((lv) => lv.ordinal)) + 1 : 0;
  const form = h("form", { class: "grid-form" },
    h("label", { for: id("ordinal") }, "Ordinal"),
    h("input", { id: id("ordinal"), name: "ordinal", type: "number", step: 1, value: next, required: true }),
    h("label", { for: id("short") }, "Short name"),
    h("input", { id: id("short"), name: "short_name", required: true, maxlength: 32 }),
    h("label", { for: id("elev") }, "Elevation (m)"),
    h("input", { id: id("elev"), name: "elevation_m", type: "number", step: "any", value: 0 }),
    h("button", { type: "submit" }, "Add level"));
  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    try {
      await api("POST", `/v1/buildings/${enc(buildingId)}/levels`, { body: {
        ordinal: Number(form.ordinal.value), short_name: form.short_name.value.trim(),
        elevation_m: Number(form.elevation_m.value || 0) } });
      await showBuildings();
    } catch (err) {
      setMessage($("#buildings-message"), err.message, "error");
    }
  });
  return h("details", {}, h("summary", {}, "Add level"), form);
}

async function createBuilding(ev) {
  ev.preventDefault();
  const form = ev.target;
  const msg = $("#buildings-message");
  const id = form.building_id.value.trim();
  try {
    await api("POST", "/v1/buildings", { body: { building_id: id, name: form.name.value.trim() } });
    await api("POST", `/v1/buildings/${enc(id)}/levels`, {
      body: { ordinal: 0, short_name: form.short_name.value.trim() || "G", elevation_m: 0 },
    });
    form.reset();
    location.hash = `#/b/${enc(id)}/level/0`;
  } catch (err) {
    setMessage(msg, err.message, "error");
  }
}

let routeSeq = 0;
let warmed = false;

async function route() {
  const seq = ++routeSeq;
  if (!getKey()) {
    showView("view-signin");
    $("#signin-key").focus();
    return;
  }
  renderWho();
  let hash = location.hash || "#/buildings";
  // A locate-only key gets the views that need no survey read: the others would only
  // show 403s.
  if (!canSurvey() && !/^#\/(frame(\/|$)|report$)/.test(hash)) {
    history.replaceState(null, "", "#/frame");
    hash = "#/frame";
  }
  let m;
  if ((m = hash.match(/^#\/b\/([^/]+)\/level\/(-?\d+)$/))) {
    showView("view-level");
    await showLevel(decodeURIComponent(m[1]), Number(m[2]));
  } else if ((m = hash.match(/^#\/b\/([^/]+)\/fixes$/))) {
    // The frame, fixes and report views' modules load when first opened (a level's first
    // paint does not wait for them), and a view is shown only once its module has wired
    // its forms: a form submitted before would be no one's.
    const { showFixes } = await import("./fixes.js");
    if (seq !== routeSeq) return;
    showView("view-fixes");
    await showFixes(decodeURIComponent(m[1]));
  } else if ((m = hash.match(/^#\/frame(?:\/([^/]+))?$/))) {
    const { showFrame } = await import("./frame.js");
    if (seq !== routeSeq) return;
    showView("view-frame");
    await showFrame(m[1] ? decodeURIComponent(m[1]) : null, canLocate(), canSurvey());
  } else if (hash === "#/report") {
    const { showReport } = await import("./report.js");
    if (seq !== routeSeq) return;
    showView("view-report");
    await showReport(canSurvey());
  } else {
    await showBuildings();
  }
  dropPrefetched(); // early.js's answers are the first view's only
  if (!warmed) {
    warmed = true;
    // Once the first view is up, the other views' modules load in the background.
    setTimeout(() => Promise.all([import("./frame.js"), import("./fixes.js"), import("./report.js")]), 1000);
  }
  // Only the latest navigation moves the focus (an earlier one may finish after it).
  if (seq === routeSeq) focusMain();
}

function start() {
  $("#signin-form").addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const input = $("#signin-key");
    const msg = $("#signin-message");
    setMessage(msg, "Checking the key…");
    try {
      await signIn(input.value.trim());
      input.value = "";
      setMessage(msg, "");
      await route();
    } catch (err) {
      clearKey();
      setMessage(msg, err.status === 401 ? "The service does not know this key (or it was revoked)." : err.message, "error");
    }
  });
  $("#sign-out").addEventListener("click", () => {
    clearKey();
    sessionStorage.removeItem("onelamp.scopes");
    $("#who").textContent = "";
    location.hash = "#/buildings";
    route();
  });
  $("#building-form").addEventListener("submit", createBuilding);
  // The skip link moves the focus only: its #main must not become a route.
  $(".skip").addEventListener("click", (ev) => {
    ev.preventDefault();
    $("#main").focus();
  });
  window.addEventListener("hashchange", route);
  route();
}

start();
