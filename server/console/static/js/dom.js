// Small DOM helpers: elements are built with textContent (never innerHTML), so no text from
// the API can become markup.

export const $ = (sel, root = document) => root.querySelector(sel);

/** Create an element: h("li", {class: "x", onclick: f}, "text", child, ...). */
export function h(tag, attrs = {}, ...children) {
  const el = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v === null || v === undefined || v === false) continue;
    if (k.startsWith("on")) el.addEventListener(k.slice(2), v);
    else if (k === "class") el.className = v;
    else if (v === true) el.setAttribute(k, "");
    else el.setAttribute(k, String(v));
  }
  for (const c of children.flat()) {
    if (c === null || c === undefined || c === false) continue;
    el.append(c instanceof Node ? c : document.createTextNode(String(c)));
  }
  return el;
}

export function setMessage(el, text, kind = "") {
  el.textContent = text || "";
  el.className = `message ${kind}`;
}

let toastTimer = 0;
export function toast(text) {
  const el = $("#toast");
  el.textContent = text;
  clearTimeout(toastTimer);
  toastTimer = setTimeout(() => { el.textContent = ""; }, 4000);
}

/** The lamp's signal in a line: "PWM 2000 Hz · duty 0.50" or "ITF 47". */
export function signalText(mod) {
  if (!mod) return "—";
  if (mod.scheme === "itf") return `ITF ${mod.code}`;
  const duty = mod.duty === undefined || mod.duty === null ? "" : ` · duty ${Number(mod.duty).toFixed(2)}`;
  return `PWM ${Number(mod.frequency_hz).toFixed(0)} Hz${duty}`;
}

export const fmt = (v, digits = 3) => (v === null || v === undefined ? "—" : Number(v).toFixed(digits));

/** Save text as a file the browser downloads (a blob URL, revoked once used). */
export function download(name, text, type) {
  const url = URL.createObjectURL(new Blob([text], { type }));
  const a = h("a", { href: url, download: name });
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 1000);
}
