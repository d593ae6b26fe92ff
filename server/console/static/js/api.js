// The public /v1 API, called with the signed-in key. The key lives in sessionStorage (this
// tab only, gone when it closes) and travels only in the X-API-Key header, never in a URL.

const KEY = "onelamp.apiKey";

export function getKey() {
  return sessionStorage.getItem(KEY);
}

export function setKey(secret) {
  sessionStorage.setItem(KEY, secret);
}

export function clearKey() {
  sessionStorage.removeItem(KEY);
}

/** An RFC 9457 problem (or a network failure) as an Error the views can show. */
export class ApiError extends Error {
  constructor(status, problem) {
    super(problem.detail || problem.title || `HTTP ${status}`);
    this.status = status;
    this.problem = problem;
  }
}

/**
 * Call the API. `body` is JSON unless it is FormData, a Blob or a string (sent as given with
 * `type`). Returns {data, etag, response} (`data` a Blob with `blob`); throws ApiError for
 * any non-2xx answer.
 */
export async function api(method, path, { body, type, ifMatch, accept, headers: extra, blob = false } = {}) {
  const headers = { "X-API-Key": getKey() || "", ...extra };
  let payload = body;
  if (body !== undefined && !(body instanceof FormData) && !(body instanceof Blob)
      && typeof body !== "string") {
    payload = JSON.stringify(body);
    headers["Content-Type"] = "application/json";
  } else if (type) {
    headers["Content-Type"] = type;
  }
  if (ifMatch) headers["If-Match"] = ifMatch;
  if (accept) headers.Accept = accept;
  let response;
  try {
    response = await fetch(path, { method, headers, body: payload, credentials: "omit",
      cache: "no-store", redirect: "error" });
  } catch (err) {
    throw new ApiError(0, { title: "Network error", detail: `The service did not answer (${err.message}).` });
  }
  const etag = response.headers.get("ETag");
  const ctype = response.headers.get("Content-Type") || "";
  let data = null;
  if (response.status !== 204) {
    // `blob`: a binary answer (an image) when it succeeds; problems are JSON all the same.
    if (blob && response.ok) data = await response.blob();
    else data = ctype.includes("json") ? await response.json() : await response.text();
  }
  if (!response.ok) {
    const problem = data && typeof data === "object" ? data : { detail: String(data || "") };
    throw new ApiError(response.status, problem);
  }
  return { data, etag, response };
}

// GETs started before their view asked (early.js), by path: each is taken once.
const early = new Map();
let viewsStarted = false; // a view asked first: what early.js would send is sent already

/** Start what a level's first paint needs now: the building, its levels and lamps (false:
 * a view has asked already, so they are on their way). */
export function prefetch(base) {
  if (viewsStarted) return false;
  const start = (key, fn) => {
    const p = fn();
    p.catch(() => {}); // an early failure is the taker's to report, never an unhandled one
    early.set(key, p);
  };
  start(base, () => api("GET", base));
  start(`${base}/levels`, () => listAll(`${base}/levels`));
  start(`${base}/lamps`, () => listAll(`${base}/lamps`));
  return true;
}

/** The answer of a GET started early under `key`, or `fn()` if none was (or it was taken). */
export function taken(key, fn) {
  viewsStarted = true;
  const p = early.get(key);
  if (!p) return fn();
  early.delete(key);
  return p;
}

/** Forget what was fetched early and not taken: only the first view may use it. */
export function dropPrefetched() {
  early.clear();
}

/** Every item of a paged list (limit 1000, the API's maximum page). */
export async function listAll(path) {
  const items = [];
  for (let offset = 0; ; offset += 1000) {
    const sep = path.includes("?") ? "&" : "?";
    const { data } = await api("GET", `${path}${sep}limit=1000&offset=${offset}`);
    items.push(...data.items);
    if (items.length >= data.total || data.items.length === 0) return items;
  }
}

/**
 * What the key may do, from the public routes alone: /v1/ping answers a key that holds
 * `locate` with its scopes; a valid key without `locate` is refused there with 403, and then
 * only `survey` is left (admin grants locate).
 */
export async function whoAmI() {
  try {
    const { data } = await api("GET", "/v1/ping");
    return { keyId: data.key_id, scopes: data.scopes };
  } catch (err) {
    if (err.status === 403) return { keyId: null, scopes: ["survey"] };
    throw err;
  }
}

/** The console's locate calls say so, as an app would with its own id: a building's fix log
 * then tells them from the phones' (and `device_id=onelamp-console` filters them). */
export const CONSOLE_DEVICE = { "X-Device-ID": "onelamp-console" };

export function enc(part) {
  return encodeURIComponent(part);
}
