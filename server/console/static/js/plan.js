// A level plan on a <canvas>, in building metres: x east (right), y north (up). Grid, scale
// bar, north arrow (from the georeference), lamps coloured by their worst survey finding, and
// fixes with their 95 % ellipse, 95 % circle and heading. Redraws are batched into one
// animation frame, so panning and zooming stay smooth with thousands of lamps.

export const COLORS = {
  ok: "#1e7d32", info: "#1565c0", warning: "#b35c00", error: "#c62828",
  grid: "#e3e6ea", axis: "#9aa1ab", text: "#15171a", selected: "#0b57d0", fix: "#ad1457",
  fixDot: "#ff1f8f", estimate: "#6a1b9a",
};

const CHI2_2DOF_95 = 5.991; // the 95 % quantile of chi-square with two degrees of freedom
// Pixels kept free above a fitted view: the zoom buttons and the north arrow sit there.
const FIT_TOP_PX = 100;

function niceStep(raw) {
  const p = 10 ** Math.floor(Math.log10(raw));
  for (const m of [1, 2, 5, 10]) if (m * p >= raw) return m * p;
  return 10 * p;
}

/** Semi-axes (metres) and angle (radians, from +x) of the 95 % ellipse of a 2x2 covariance. */
export function ellipse95(cov) {
  const [[a, b], [, c]] = cov;
  const mid = (a + c) / 2;
  const rad = Math.sqrt(((a - c) / 2) ** 2 + b * b);
  const k = Math.sqrt(CHI2_2DOF_95);
  return {
    major: k * Math.sqrt(Math.max(mid + rad, 0)),
    minor: k * Math.sqrt(Math.max(mid - rad, 0)),
    angle: 0.5 * Math.atan2(2 * b, a - c),
  };
}

/**
 * A placement matrix ([x, y] = m @ [u, v, 1]) followed by a turn of `angle` radians
 * counter-clockwise and a scale by `factor`, both about `pivot` (metres).
 */
export function turnMatrix(m, angle, factor, pivot) {
  const [c, s] = [factor * Math.cos(angle), factor * Math.sin(angle)];
  const [px, py] = pivot;
  const [[a, b, tx], [d, e, ty]] = m;
  return [
    [c * a - s * d, c * b - s * e, px + c * (tx - px) - s * (ty - py)],
    [s * a + c * d, s * b + c * e, py + s * (tx - px) + c * (ty - py)],
  ];
}

/** A building position turned `angle` radians counter-clockwise and scaled by `factor`
 * about `pivot` (metres). */
export function turnPoint([x, y], angle, factor, pivot) {
  const [c, s] = [factor * Math.cos(angle), factor * Math.sin(angle)];
  const [dx, dy] = [x - pivot[0], y - pivot[1]];
  return [pivot[0] + c * dx - s * dy, pivot[1] + s * dx + c * dy];
}

export class Plan {
  constructor(canvas, { onSelect = () => {}, onHover = () => {}, onMove = null } = {}) {
    this.canvas = canvas;
    this.ctx = canvas.getContext("2d");
    this.lamps = [];
    this.fixes = [];
    this.cells = [];
    this.floorPlan = null; // {image, matrix, width, height}: drawn under the grid
    this.selected = null;
    this.rotationDeg = null; // compass bearing of +y; null without a georeference
    this.scale = 50; // CSS pixels per metre
    this.ox = 40;
    this.oy = 300;
    this.moveMode = false;
    // Dragging moves the floor-plan image (its matrix shifted while the pointer moves), and
    // onImageDrop(dx, dy) gets the shift in metres when it is let go.
    this.imageMode = false;
    this.onImageDrop = null;
    // In image mode, handles turn and scale the image about a pivot (the image's centre
    // until the pivot handle is dragged elsewhere): onImageTransform(angleRad, factor,
    // pivot) gets the counter-clockwise turn and the scale factor when a handle is let go.
    this.onImageTransform = null;
    this.pivot = null; // [x, y] metres, or null: the image's centre
    this.onSelect = onSelect;
    this.onHover = onHover;
    this.onMove = onMove;
    this.pointers = new Map();
    this.markers = new Map(); // "severity|radius|dpr" -> {bitmap, half, size}
    this.pending = 0;
    this.fitted = false;
    this.#listen();
    new ResizeObserver(() => this.#resize()).observe(canvas);
    this.#resize();
  }

  setLamps(lamps) {
    this.lamps = lamps;
    if (!this.fitted) this.fit();
    this.draw();
  }

  setFixes(fixes) {
    this.fixes = fixes;
    this.draw();
  }

  /** Squares of the plan to tint (a heat map): [{x0, y0, size, color}] in metres. */
  setCells(cells) {
    this.cells = cells;
    this.draw();
  }

  /**
   * The level's floor-plan image and its placement: `matrix` maps the image's pixel
   * [u, v, 1] to building [x, y] metres (GET …/floor-plan's fit); null removes it.
   */
  setFloorPlan(floorPlan) {
    if (!floorPlan || !this.floorPlan || floorPlan.image !== this.floorPlan.image) this.pivot = null;
    this.floorPlan = floorPlan;
    if (!this.fitted && floorPlan) this.fit();
    this.draw();
  }

  setGeoreference(geo) {
    this.rotationDeg = geo && Number.isFinite(geo.rotation_deg) ? geo.rotation_deg : null;
    this.draw();
  }

  select(lampId) {
    this.selected = lampId;
    this.draw();
  }

  toScreen(x, y) {
    return [this.ox + x * this.scale, this.oy - y * this.scale];
  }

  toWorld(sx, sy) {
    return [(sx - this.ox) / this.scale, (this.oy - sy) / this.scale];
  }

  /** Fit the lamps and fixes in view, with a margin. */
  fit() {
    const pts = [...this.lamps.map((l) => [l.position.x, l.position.y]),
      ...this.fixes.map((f) => [f.x, f.y]), ...this.#floorCorners()];
    const w = this.canvas.clientWidth || 600;
    const hgt = this.canvas.clientHeight || 400;
    if (pts.length === 0) {
      this.scale = 50; this.ox = 40; this.oy = hgt - 40;
      this.draw();
      return;
    }
    const xs = pts.map((p) => p[0]);
    const ys = pts.map((p) => p[1]);
    const [x0, x1, y0, y1] = [Math.min(...xs), Math.max(...xs), Math.min(...ys), Math.max(...ys)];
    // At least 2 m in view: a lone lamp and its fix stay in context. The top margin clears
    // the zoom buttons and north arrow drawn over the plan's top right, the bottom one the
    // scale bar, the right one the lamps' ids (written right of each lamp).
    const [top, bottom, left, right] = [FIT_TOP_PX, 40, 40, 80];
    this.scale = Math.min((w - left - right) / Math.max(x1 - x0, 2), (hgt - top - bottom) / Math.max(y1 - y0, 2));
    this.scale = Math.max(Math.min(this.scale, 2000), 0.5);
    this.ox = (left + w - right) / 2 - ((x0 + x1) / 2) * this.scale;
    this.oy = (top + hgt - bottom) / 2 + ((y0 + y1) / 2) * this.scale;
    this.fitted = this.lamps.length > 0 || this.floorPlan !== null;
    this.draw();
  }

  /** The floor plan's corners in building metres (none without a placed plan). */
  #floorCorners() {
    const fp = this.floorPlan;
    if (!fp) return [];
    const [[a, b, c], [d, e, f]] = fp.matrix;
    return [[0, 0], [fp.width, 0], [0, fp.height], [fp.width, fp.height]]
      .map(([u, v]) => [a * u + b * v + c, d * u + e * v + f]);
  }

  #floorImage() {
    const fp = this.floorPlan;
    if (!fp) return;
    const [[a, b, c], [d, e, f]] = fp.matrix;
    const k = this.scale;
    const dpr = window.devicePixelRatio || 1;
    // pixel -> metres -> screen: sx = ox + k x, sy = oy - k y.
    this.ctx.save();
    this.ctx.setTransform(dpr * k * a, -dpr * k * d, dpr * k * b, -dpr * k * e,
      dpr * (this.ox + k * c), dpr * (this.oy - k * f));
    this.ctx.globalAlpha = 0.75;
    this.ctx.drawImage(fp.image, 0, 0);
    this.ctx.restore();
  }

  /** Building metres of the image's pixel (u, v) under the current placement. */
  #imagePoint(u, v) {
    const [[a, b, c], [d, e, f]] = this.floorPlan.matrix;
    return [a * u + b * v + c, d * u + e * v + f];
  }

  /** The pivot the handles turn and scale about, in metres: the image's centre unless moved. */
  imagePivot() {
    if (!this.floorPlan) return null;
    return this.pivot || this.#imagePoint(this.floorPlan.width / 2, this.floorPlan.height / 2);
  }

  /**
   * Screen positions of the image handles while image mode is on (else null): `pivot`;
   * `rotate`, 36 px beyond the middle of the image's top edge, away from its centre; and
   * `scale`, on the image's bottom-right corner.
   */
  imageHandles() {
    const fp = this.floorPlan;
    if (!this.imageMode || !fp || !this.onImageTransform) return null;
    const pivot = this.toScreen(...this.imagePivot());
    const centre = this.toScreen(...this.#imagePoint(fp.width / 2, fp.height / 2));
    const top = this.toScreen(...this.#imagePoint(fp.width / 2, 0));
    const len = Math.hypot(top[0] - centre[0], top[1] - centre[1]) || 1;
    const rotate = [top[0] + (36 * (top[0] - centre[0])) / len, top[1] + (36 * (top[1] - centre[1])) / len];
    const scale = this.toScreen(...this.#imagePoint(fp.width, fp.height));
    return { pivot, rotate, scale, top };
  }

  /** The handle under a screen point (within 14 px), or null. */
  #handleAt(sx, sy) {
    const hs = this.imageHandles();
    if (!hs) return null;
    for (const name of ["rotate", "scale", "pivot"]) {
      if (Math.hypot(hs[name][0] - sx, hs[name][1] - sy) <= 14) return name;
    }
    return null;
  }

  #handlesLayer() {
    const hs = this.imageHandles();
    if (!hs) {
      delete this.canvas.dataset.handles;
      return;
    }
    const { ctx } = this;
    ctx.save();
    ctx.lineWidth = 2;
    ctx.strokeStyle = COLORS.selected;
    ctx.setLineDash([4, 3]);
    ctx.beginPath();
    // The image's outline (a white plan on the white canvas shows no edge of its own).
    const fp = this.floorPlan;
    const corners = [[0, 0], [fp.width, 0], [fp.width, fp.height], [0, fp.height]]
      .map(([u, v]) => this.toScreen(...this.#imagePoint(u, v)));
    ctx.moveTo(...corners[3]);
    for (const c of corners) ctx.lineTo(...c);
    ctx.moveTo(...hs.top); ctx.lineTo(...hs.rotate);
    ctx.moveTo(...hs.pivot); ctx.lineTo(...hs.scale);
    ctx.stroke();
    ctx.setLineDash([]);
    ctx.fillStyle = "#fff";
    // Rotate: a ring; scale: a square; pivot: a cross in a ring.
    ctx.beginPath();
    ctx.arc(...hs.rotate, 9, 0, 2 * Math.PI);
    ctx.fill(); ctx.stroke();
    ctx.beginPath();
    ctx.arc(...hs.rotate, 3, 0, 2 * Math.PI);
    ctx.fillStyle = COLORS.selected;
    ctx.fill();
    ctx.fillStyle = "#fff";
    ctx.fillRect(hs.scale[0] - 8, hs.scale[1] - 8, 16, 16);
    ctx.strokeRect(hs.scale[0] - 8, hs.scale[1] - 8, 16, 16);
    ctx.beginPath();
    ctx.arc(...hs.pivot, 8, 0, 2 * Math.PI);
    ctx.fill(); ctx.stroke();
    ctx.beginPath();
    ctx.moveTo(hs.pivot[0] - 12, hs.pivot[1]); ctx.lineTo(hs.pivot[0] + 12, hs.pivot[1]);
    ctx.moveTo(hs.pivot[0], hs.pivot[1] - 12); ctx.lineTo(hs.pivot[0], hs.pivot[1] + 12);
    ctx.stroke();
    ctx.restore();
    const at = (p) => `${p[0].toFixed(1)},${p[1].toFixed(1)}`;
    this.canvas.dataset.handles = JSON.stringify({ pivot: at(hs.pivot), rotate: at(hs.rotate), scale: at(hs.scale) });
  }

  zoom(factor, sx = this.canvas.clientWidth / 2, sy = this.canvas.clientHeight / 2) {
    const [wx, wy] = this.toWorld(sx, sy);
    this.scale = Math.max(Math.min(this.scale * factor, 5000), 0.2);
    this.ox = sx - wx * this.scale;
    this.oy = sy + wy * this.scale;
    this.draw();
  }

  pan(dx, dy) {
    this.ox += dx;
    this.oy += dy;
    this.draw();
  }

  /** The lamp under a screen point (within its marker, at least 12 px), or null. */
  hit(sx, sy) {
    let best = null;
    let bestD = Infinity;
    for (const l of this.lamps) {
      const [x, y] = this.toScreen(l.position.x, l.position.y);
      const d = Math.hypot(x - sx, y - sy);
      if (d < Math.max(12, this.#radius(l)) && d < bestD) { best = l; bestD = d; }
    }
    return best;
  }

  draw() {
    if (this.pending) return;
    this.pending = requestAnimationFrame(() => {
      this.pending = 0;
      this.#paint();
    });
  }

  /** A lamp marker (filled by its severity's colour, ringed), drawn once per colour and
   * radius (to half a pixel) at the device's pixel ratio, then stamped. */
  #marker(sev, radius) {
    const dpr = window.devicePixelRatio || 1;
    const r = Math.round(radius * 2) / 2;
    const key = `${sev}|${r}|${dpr}`;
    let m = this.markers.get(key);
    if (m) return m;
    if (this.markers.size >= 64) this.markers.clear(); // zooming through many sizes
    const size = 2 * r + 4; // CSS pixels: room for the 1.5 px ring
    const px = Math.ceil(size * dpr);
    const off = new OffscreenCanvas(px, px);
    const g = off.getContext("2d");
    g.scale(px / size, px / size);
    g.beginPath();
    g.arc(size / 2, size / 2, r, 0, 2 * Math.PI);
    g.fillStyle = COLORS[sev] || COLORS.ok;
    g.fill();
    g.lineWidth = 1.5;
    g.strokeStyle = "#111";
    g.stroke();
    // An ImageBitmap: a ready image each stamp copies (an OffscreenCanvas would be
    // snapshotted again and again).
    m = { bitmap: off.transferToImageBitmap(), half: size / 2, size };
    this.markers.set(key, m);
    return m;
  }

  #radius(l) {
    return Math.min(Math.max(((l.diameter_m || 0.15) * this.scale) / 2, 5), 40);
  }

  #resize() {
    const dpr = window.devicePixelRatio || 1;
    const w = Math.max(this.canvas.clientWidth, 1);
    const hgt = Math.max(this.canvas.clientHeight, 1);
    this.canvas.width = Math.round(w * dpr);
    this.canvas.height = Math.round(hgt * dpr);
    this.ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    if (!this.fitted) this.fit();
    this.draw();
  }

  #paint() {
    const t0 = performance.now();
    const { ctx } = this;
    const w = this.canvas.clientWidth;
    const hgt = this.canvas.clientHeight;
    ctx.clearRect(0, 0, w, hgt);
    ctx.fillStyle = "#fff";
    ctx.fillRect(0, 0, w, hgt);
    this.#floorImage();
    this.#grid(w, hgt);
    for (const c of this.cells) {
      const [x, y] = this.toScreen(c.x0, c.y0 + c.size);
      ctx.fillStyle = c.color;
      ctx.fillRect(x, y, c.size * this.scale, c.size * this.scale);
    }
    this.#lampsLayer(w, hgt);
    for (const f of this.fixes) this.#fix(f);
    this.#handlesLayer();
    this.#scaleBar(hgt);
    this.#north(w);
    // The view, for tests and for anyone checking where something was drawn.
    Object.assign(this.canvas.dataset, {
      scale: this.scale.toFixed(4), ox: this.ox.toFixed(2), oy: this.oy.toFixed(2),
      lamps: String(this.lamps.length), fixes: String(this.fixes.length),
      floorPlan: this.floorPlan ? "placed" : "none",
      paintMs: (performance.now() - t0).toFixed(2),
    });
    this.canvas.dispatchEvent(new CustomEvent("plan-drawn", { detail: { lamps: this.lamps.length } }));
  }

  #grid(w, hgt) {
    const { ctx } = this;
    const step = niceStep(60 / this.scale);
    const [wx0, wy1] = this.toWorld(0, 0);
    const [wx1, wy0] = this.toWorld(w, hgt);
    ctx.lineWidth = 1;
    ctx.strokeStyle = COLORS.grid;
    ctx.beginPath();
    for (let x = Math.ceil(wx0 / step) * step; x <= wx1; x += step) {
      const [sx] = this.toScreen(x, 0);
      ctx.moveTo(Math.round(sx) + 0.5, 0);
      ctx.lineTo(Math.round(sx) + 0.5, hgt);
    }
    for (let y = Math.ceil(wy0 / step) * step; y <= wy1; y += step) {
      const [, sy] = this.toScreen(0, y);
      ctx.moveTo(0, Math.round(sy) + 0.5);
      ctx.lineTo(w, Math.round(sy) + 0.5);
    }
    ctx.stroke();
    // The building's axes through its origin.
    const [sx0, sy0] = this.toScreen(0, 0);
    ctx.strokeStyle = COLORS.axis;
    ctx.beginPath();
    ctx.moveTo(sx0, 0); ctx.lineTo(sx0, hgt);
    ctx.moveTo(0, sy0); ctx.lineTo(w, sy0);
    ctx.stroke();
  }

  #lampsLayer(w, hgt) {
    const { ctx } = this;
    // Only what is on screen: zoomed in on a large level, most lamps are not.
    const visible = this.lamps.filter((l) => {
      const [x, y] = this.toScreen(l.position.x, l.position.y);
      return x > -60 && y > -60 && x < w + 200 && y < hgt + 60;
    });
    const labels = visible.length <= 150 || this.scale >= 40;
    ctx.font = "12px system-ui, sans-serif";
    ctx.textBaseline = "middle";
    // One path per colour: thousands of lamps cost a handful of fills.
    const bySeverity = new Map();
    for (const l of visible) {
      const key = l.severity || "ok";
      if (!bySeverity.has(key)) bySeverity.set(key, []);
      bySeverity.get(key).push(l);
    }
    // Each marker is a stamp of one small bitmap per colour and size: the canvas records
    // its ops and rasterises them when the frame is made, and thousands of antialiased
    // filled and stroked circles cost that step far more than as many bitmap copies.
    for (const [sev, lamps] of bySeverity) {
      for (const l of lamps) {
        const [x, y] = this.toScreen(l.position.x, l.position.y);
        const m = this.#marker(sev, this.#radius(l));
        ctx.drawImage(m.bitmap, x - m.half, y - m.half, m.size, m.size);
      }
    }
    if (labels) {
      ctx.fillStyle = COLORS.text;
      for (const l of visible) {
        const [x, y] = this.toScreen(l.position.x, l.position.y);
        ctx.fillText(l.lamp_id, x + this.#radius(l) + 3, y);
      }
    }
    const sel = this.lamps.find((l) => l.lamp_id === this.selected);
    if (sel) {
      const [x, y] = this.toScreen(sel.position.x, sel.position.y);
      ctx.lineWidth = 3;
      ctx.strokeStyle = COLORS.selected;
      ctx.beginPath();
      ctx.arc(x, y, this.#radius(sel) + 5, 0, 2 * Math.PI);
      ctx.stroke();
    }
  }

  #fix(f) {
    const { ctx } = this;
    const [x, y] = this.toScreen(f.x, f.y);
    const color = f.color || COLORS.fix;
    ctx.strokeStyle = color;
    ctx.fillStyle = color;
    if (f.cov) {
      const e = ellipse95(f.cov);
      ctx.lineWidth = 2;
      ctx.beginPath();
      ctx.ellipse(x, y, Math.max(e.major * this.scale, 1), Math.max(e.minor * this.scale, 1), -e.angle, 0, 2 * Math.PI);
      ctx.stroke();
    }
    if (Number.isFinite(f.r95)) {
      ctx.setLineDash([6, 4]);
      ctx.lineWidth = 1.5;
      ctx.beginPath();
      ctx.arc(x, y, Math.max(f.r95 * this.scale, 2), 0, 2 * Math.PI);
      ctx.stroke();
      ctx.setLineDash([]);
    }
    if (Number.isFinite(f.heading_deg)) {
      // Counter-clockwise from +x, as the API states it; the screen's y runs down.
      const a = (f.heading_deg * Math.PI) / 180;
      const len = 36;
      const [hx, hy] = [x + len * Math.cos(a), y - len * Math.sin(a)];
      ctx.lineWidth = 3;
      ctx.beginPath();
      ctx.moveTo(x, y); ctx.lineTo(hx, hy);
      ctx.stroke();
      ctx.beginPath();
      ctx.moveTo(hx, hy);
      ctx.lineTo(hx - 10 * Math.cos(a - 0.4), hy + 10 * Math.sin(a - 0.4));
      ctx.lineTo(hx - 10 * Math.cos(a + 0.4), hy + 10 * Math.sin(a + 0.4));
      ctx.closePath();
      ctx.fill();
    }
    // The position itself: a dot of its own colour, ringed, so it stands out of its ellipse.
    ctx.beginPath();
    ctx.arc(x, y, f.small ? 3 : 6, 0, 2 * Math.PI);
    ctx.fillStyle = f.small ? color : COLORS.fixDot;
    ctx.fill();
    ctx.lineWidth = 1.5;
    ctx.stroke();
    ctx.fillStyle = color;
    if (f.label) {
      ctx.font = "12px system-ui, sans-serif";
      ctx.fillText(f.label, x + 9, y + 12);
    }
  }

  #scaleBar(hgt) {
    const { ctx } = this;
    const metres = niceStep(120 / this.scale);
    const px = metres * this.scale;
    const x0 = 16;
    const y0 = hgt - 18;
    ctx.fillStyle = "rgba(255,255,255,0.85)";
    ctx.fillRect(x0 - 6, y0 - 22, px + 70, 32);
    ctx.strokeStyle = COLORS.text;
    ctx.fillStyle = COLORS.text;
    ctx.lineWidth = 2;
    ctx.beginPath();
    ctx.moveTo(x0, y0 - 6); ctx.lineTo(x0, y0); ctx.lineTo(x0 + px, y0); ctx.lineTo(x0 + px, y0 - 6);
    ctx.stroke();
    ctx.font = "13px system-ui, sans-serif";
    ctx.textBaseline = "bottom";
    const label = metres >= 1 ? `${metres} m` : `${Math.round(metres * 100)} cm`;
    ctx.fillText(label, x0 + px + 6, y0 + 2);
  }

  #north(w) {
    const { ctx } = this;
    const cx = w - 40;
    const cy = 100; // below the zoom buttons
    // North in the plan: +y turned counter-clockwise by the bearing of +y (docs/conventions.md#georeference).
    const known = this.rotationDeg !== null;
    const a = known ? (this.rotationDeg * Math.PI) / 180 : 0;
    const [dx, dy] = [-Math.sin(a), Math.cos(a)];
    ctx.fillStyle = "rgba(255,255,255,0.85)";
    ctx.fillRect(cx - 32, cy - 34, 64, 72);
    ctx.strokeStyle = COLORS.text;
    ctx.fillStyle = known ? COLORS.text : COLORS.axis;
    ctx.lineWidth = 2;
    ctx.beginPath();
    ctx.moveTo(cx - dx * 18, cy + dy * 18);
    ctx.lineTo(cx + dx * 18, cy - dy * 18);
    ctx.stroke();
    ctx.beginPath();
    ctx.moveTo(cx + dx * 24, cy - dy * 24);
    ctx.lineTo(cx + dx * 10 - dy * 7, cy - dy * 10 - dx * 7);
    ctx.lineTo(cx + dx * 10 + dy * 7, cy - dy * 10 + dx * 7);
    ctx.closePath();
    ctx.fill();
    ctx.font = "bold 13px system-ui, sans-serif";
    ctx.textAlign = "center";
    ctx.textBaseline = "top";
    ctx.fillStyle = COLORS.text;
    ctx.fillText(known ? "N" : "+y", cx, cy + 22);
    ctx.textAlign = "start";
    Object.assign(this.canvas.dataset, { north: known ? String(this.rotationDeg) : "unknown",
      northX: String(cx), northY: String(cy) });
  }

  #listen() {
    const c = this.canvas;
    let drag = null;
    c.addEventListener("pointerdown", (ev) => {
      c.setPointerCapture(ev.pointerId);
      this.pointers.set(ev.pointerId, [ev.offsetX, ev.offsetY]);
      const lamp = this.hit(ev.offsetX, ev.offsetY);
      const moving = this.moveMode && lamp && lamp.lamp_id === this.selected && this.onMove;
      drag = { x: ev.offsetX, y: ev.offsetY, lamp: moving ? lamp : null, moved: false,
        start: moving ? { ...lamp.position } : null, hitLamp: lamp };
      const handle = this.pointers.size === 1 ? this.#handleAt(ev.offsetX, ev.offsetY) : null;
      if (handle) {
        drag.handle = { name: handle, from: this.toWorld(ev.offsetX, ev.offsetY), pivot: this.imagePivot(),
          matrix: this.floorPlan.matrix.map((row) => [...row]) };
      } else if (this.imageMode && this.floorPlan && this.onImageDrop && this.pointers.size === 1) {
        drag.image = { from: this.toWorld(ev.offsetX, ev.offsetY),
          matrix: this.floorPlan.matrix.map((row) => [...row]) };
      }
    });
    c.addEventListener("pointermove", (ev) => {
      const prev = this.pointers.get(ev.pointerId);
      if (this.pointers.size === 2 && prev) {
        this.#pinch(ev, prev);
        return;
      }
      if (drag && prev) {
        const dx = ev.offsetX - prev[0];
        const dy = ev.offsetY - prev[1];
        if (Math.hypot(ev.offsetX - drag.x, ev.offsetY - drag.y) > 4) drag.moved = true;
        if (drag.handle) {
          this.#followHandle(drag.handle, ev);
        } else if (drag.image) {
          this.#shiftImage(drag.image, ...this.#imageShift(drag.image, ev));
        } else if (drag.lamp) {
          const [wx, wy] = this.toWorld(ev.offsetX, ev.offsetY);
          drag.lamp.position = { ...drag.lamp.position, x: wx, y: wy };
          this.draw();
        } else if (drag.moved) {
          this.pan(dx, dy);
        }
        this.pointers.set(ev.pointerId, [ev.offsetX, ev.offsetY]);
        return;
      }
      this.onHover(this.hit(ev.offsetX, ev.offsetY), ev.offsetX, ev.offsetY);
    });
    const end = (ev) => {
      this.pointers.delete(ev.pointerId);
      if (!drag) return;
      if (drag.handle) {
        const { name, pivot, matrix } = drag.handle;
        if (drag.moved && name !== "pivot") this.onImageTransform(...this.#handleTurn(drag.handle, ev), pivot);
        else if (name !== "pivot") { this.floorPlan = { ...this.floorPlan, matrix }; this.draw(); }
      } else if (drag.image) {
        if (drag.moved) this.onImageDrop(...this.#imageShift(drag.image, ev));
      } else if (drag.lamp && drag.moved) {
        this.onMove(drag.lamp, drag.start);
      } else if (!drag.moved) {
        this.onSelect(drag.hitLamp, ...this.toWorld(ev.offsetX, ev.offsetY));
        this.onHover(drag.hitLamp, ev.offsetX, ev.offsetY);
      }
      drag = null;
    };
    c.addEventListener("pointerup", end);
    c.addEventListener("pointercancel", end);
    c.addEventListener("pointerleave", () => this.onHover(null, 0, 0));
    c.addEventListener("wheel", (ev) => {
      ev.preventDefault();
      this.zoom(ev.deltaY < 0 ? 1.2 : 1 / 1.2, ev.offsetX, ev.offsetY);
    }, { passive: false });
    c.addEventListener("keydown", (ev) => {
      const acts = {
        ArrowLeft: () => this.pan(40, 0), ArrowRight: () => this.pan(-40, 0),
        ArrowUp: () => this.pan(0, 40), ArrowDown: () => this.pan(0, -40),
        "+": () => this.zoom(1.25), "=": () => this.zoom(1.25), "-": () => this.zoom(0.8),
        0: () => this.fit(),
      };
      const step = 10 / this.scale; // ten screen pixels, in metres
      const nudge = { ArrowLeft: [-step, 0], ArrowRight: [step, 0], ArrowUp: [0, step], ArrowDown: [0, -step] };
      if (ev.shiftKey && this.imageMode && nudge[ev.key]) {
        ev.preventDefault();
        this.nudgeImage(...nudge[ev.key]);
        return;
      }
      // Image mode: [ and ] turn the image 1° (Shift: 0.1°) about the pivot, counter-clockwise
      // and clockwise; , and . scale it by 1 % down and up (Shift: < and >, 0.1 %).
      const turn = { "[": [1, 1], "]": [-1, 1], "{": [0.1, 1], "}": [-0.1, 1],
        ",": [0, 1 / 1.01], ".": [0, 1.01], "<": [0, 1 / 1.001], ">": [0, 1.001] }[ev.key];
      if (this.imageMode && turn && this.floorPlan && this.onImageTransform) {
        ev.preventDefault();
        this.turnImage((turn[0] * Math.PI) / 180, turn[1]);
        return;
      }
      const act = acts[ev.key];
      if (act) { ev.preventDefault(); act(); }
    });
  }

  #imageShift(image, ev) {
    const [wx, wy] = this.toWorld(ev.offsetX, ev.offsetY);
    return [wx - image.from[0], wy - image.from[1]];
  }

  /** Draw the floor plan shifted by (dx, dy) metres from its matrix at the drag's start. */
  #shiftImage(image, dx, dy) {
    const [r0, r1] = image.matrix;
    this.floorPlan = { ...this.floorPlan, matrix: [[r0[0], r0[1], r0[2] + dx], [r1[0], r1[1], r1[2] + dy]] };
    this.draw();
  }

  /** The turn (radians, counter-clockwise) and scale factor a handle dragged to `ev` asks
   * for: the rotate handle turns only, the scale handle scales only, both about the pivot. */
  #handleTurn(handle, ev) {
    const [px, py] = handle.pivot;
    const [x0, y0] = [handle.from[0] - px, handle.from[1] - py];
    const [wx, wy] = this.toWorld(ev.offsetX, ev.offsetY);
    const [x1, y1] = [wx - px, wy - py];
    if (handle.name === "rotate") return [Math.atan2(y1, x1) - Math.atan2(y0, x0), 1];
    const r0 = Math.hypot(x0, y0);
    // Never through the pivot or beyond it: the image would flip or vanish.
    return [0, r0 > 0 ? Math.max(Math.hypot(x1, y1) / r0, 0.05) : 1];
  }

  #followHandle(handle, ev) {
    if (handle.name === "pivot") {
      this.pivot = this.toWorld(ev.offsetX, ev.offsetY);
      this.draw();
      return;
    }
    const [angle, factor] = this.#handleTurn(handle, ev);
    this.floorPlan = { ...this.floorPlan, matrix: turnMatrix(handle.matrix, angle, factor, handle.pivot) };
    this.draw();
  }

  /** Turn the image `angle` radians counter-clockwise and scale it by `factor` about the
   * pivot (from the keyboard or the floor-plan panel's buttons) and hand it on to be stored. */
  turnImage(angle, factor) {
    if (!this.floorPlan || !this.onImageTransform) return;
    const pivot = this.imagePivot();
    this.floorPlan = { ...this.floorPlan, matrix: turnMatrix(this.floorPlan.matrix, angle, factor, pivot) };
    this.draw();
    this.onImageTransform(angle, factor, pivot);
  }

  /** Move the floor-plan image by (dx, dy) metres from the keyboard (image mode, Shift+arrow). */
  nudgeImage(dx, dy) {
    if (!this.imageMode || !this.floorPlan || !this.onImageDrop) return;
    this.#shiftImage({ matrix: this.floorPlan.matrix }, dx, dy);
    this.onImageDrop(dx, dy);
  }

  #pinch(ev, prev) {
    const other = [...this.pointers.entries()].find(([id]) => id !== ev.pointerId);
    if (!other) return;
    const [ox, oy] = other[1];
    const before = Math.hypot(prev[0] - ox, prev[1] - oy);
    const after = Math.hypot(ev.offsetX - ox, ev.offsetY - oy);
    this.pointers.set(ev.pointerId, [ev.offsetX, ev.offsetY]);
    if (before > 0) this.zoom(after / before, (ev.offsetX + ox) / 2, (ev.offsetY + oy) / 2);
  }
}
