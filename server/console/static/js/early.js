// The first requests of a level's plan, sent the moment the page starts (an async module
// that needs only api.js), while the rest of the console is still loading: on a level's URL
// with a key that may read it, the building, its levels and its lamps are asked for at once
// and the level view takes the answers (api.js's `prefetch` / `taken`). Anything else waits
// for its view, as before. A locate-only key sends nothing (the router would refuse it).

import { enc, getKey, prefetch } from "./api.js";

function surveyKey() {
  try {
    const scopes = JSON.parse(sessionStorage.getItem("onelamp.scopes") || "[]");
    return scopes.includes("survey") || scopes.includes("admin");
  } catch {
    return false;
  }
}

const m = location.hash.match(/^#\/b\/([^/]+)\/level\/(-?\d+)$/);
if (m && getKey() && surveyKey()) {
  let id = null;
  try {
    id = decodeURIComponent(m[1]);
  } catch {
    // a malformed id: the level view reports it
  }
  if (id !== null) {
    // When they went (if early.js came first), for the paint benchmark.
    if (prefetch(`/v1/buildings/${enc(id)}`)) performance.mark("level-prefetch");
  }
}
