// Drawing a floor plan on a grid: the editor's "draw" mode. Points snap to a 0.25 m grid
// over the model's window (room_side metres either side of the origin, as
// /api/rooms gives it), shown in metres; clicks add vertices, clicking the first vertex
// (or close()) closes the outline, undo() removes the last vertex, cancel() gives up.
//
// checkRing() is the client's check of a closed outline and mirrors the server's
// (FloorPlan::from_points, src/layout/layout.cpp): duplicate and collinear vertices are
// dropped, then at least 3 vertices, no self-intersection (touching counts), non-zero
// area; the ring is turned counter-clockwise (positive area in x, z), first vertex kept
// first, so the server accepts it as it is and sends it back unchanged. The server still
// validates it (the page sends it like a preset floor), so this check is for the message.

import { el } from "./view.js";

export const GRID_STEP = 0.25;  // metres

const sameP = (a, b) => a[0] === b[0] && a[1] === b[1];
const vertices = (n) => `${n} ${n === 1 ? "vertex" : "vertices"}`;
const cross = (o, a, b) => (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);

export function signedArea(ring) {
  let a = 0;
  for (let i = 0; i < ring.length; ++i) {
    const p = ring[i], q = ring[(i + 1) % ring.length];
    a += p[0] * q[1] - q[0] * p[1];
  }
  return a / 2;
}

// Do segments ab and cd meet (crossing, touching or overlapping)? The server's test.
export function segmentsMeet(a, b, c, d) {
  const orient = (p, q, r) => { const v = cross(p, q, r); return (v > 1e-12) - (v < -1e-12); };
  const on = (p, q, r) => Math.min(p[0], q[0]) - 1e-12 <= r[0] && r[0] <= Math.max(p[0], q[0]) + 1e-12 &&
                          Math.min(p[1], q[1]) - 1e-12 <= r[1] && r[1] <= Math.max(p[1], q[1]) + 1e-12;
  const o1 = orient(a, b, c), o2 = orient(a, b, d), o3 = orient(c, d, a), o4 = orient(c, d, b);
  if (o1 !== o2 && o3 !== o4) return true;
  return (o1 === 0 && on(a, b, c)) || (o2 === 0 && on(a, b, d)) ||
         (o3 === 0 && on(c, d, a)) || (o4 === 0 && on(c, d, b));
}

// Duplicate consecutive vertices (and a repeated first one) and collinear ones removed.
export function cleanRing(points) {
  const r = [];
  for (const p of points) if (!r.length || Math.hypot(p[0] - r[r.length - 1][0], p[1] - r[r.length - 1][1]) > 1e-9) r.push(p);
  while (r.length > 1 && Math.hypot(r[0][0] - r[r.length - 1][0], r[0][1] - r[r.length - 1][1]) <= 1e-9) r.pop();
  for (let changed = true; changed && r.length > 3;) {
    changed = false;
    for (let i = 0; i < r.length; ++i) {
      if (Math.abs(cross(r[(i + r.length - 1) % r.length], r[i], r[(i + 1) % r.length])) < 1e-9) {
        r.splice(i, 1);
        changed = true;
        break;
      }
    }
  }
  return r;
}

// The first pair of non-adjacent edges of a closed ring that meet, as [i, j] (edge i goes
// from vertex i to i + 1), or null.
export function firstCrossing(ring) {
  const n = ring.length;
  for (let i = 0; i < n; ++i) {
    for (let j = i + 2; j < n; ++j) {
      if (i === 0 && j === n - 1) continue;  // adjacent through the closing vertex
      if (segmentsMeet(ring[i], ring[(i + 1) % n], ring[j], ring[(j + 1) % n])) return [i, j];
    }
  }
  return null;
}

// {ring} (cleaned, counter-clockwise) or {error} for the vertices of a closed outline.
export function checkRing(points) {
  if (points.length < 3) return { error: `a floor needs at least 3 vertices, got ${points.length}` };
  let ring = cleanRing(points);
  const collinear = ring.length >= 3 && ring.every((p) => Math.abs(cross(ring[0], ring[1], p)) < 1e-9);
  if (ring.length < 3 || collinear) return { error: "the outline has zero area (its vertices are on one line)" };
  const c = firstCrossing(ring);
  if (c) {
    const n = ring.length, v = (i) => ring[i % n].join(", ");
    return { error: `the outline crosses itself: edge (${v(c[0])})–(${v(c[0] + 1)}) meets edge (${v(c[1])})–(${v(c[1] + 1)})` };
  }
  const area = signedArea(ring);
  if (Math.abs(area) < 1e-6) return { error: "the outline has zero area" };
  if (area < 0) ring = [ring[0], ...ring.slice(1).reverse()];
  return { ring };
}

// The drawing session in an SVG element. onMessage(text, isError) reports to the user;
// onClose(ring) gets the checked ring and calls finish() when it takes it (else the
// drawing stays open); onCancel() is called by cancel().
export class FloorDrawer {
  constructor(svg, { onMessage, onClose, onCancel }) {
    this.svg = svg;
    this.onMessage = onMessage;
    this.onClose = onClose;
    this.onCancel = onCancel;
    this.active = false;
    this.closing = false;  // onClose in flight: clicks wait
    this.points = [];
    this.hover = null;
    this.half = 3;
  }

  // roomSide: half width of the model's window (metres); the grid is the multiples of
  // GRID_STEP inside it.
  start(roomSide) {
    this.active = true;
    this.points = [];
    this.hover = null;
    this.half = Math.floor(roomSide / GRID_STEP + 1e-9) * GRID_STEP;
    this.draw();
    this.onMessage(`draw: click grid points (${GRID_STEP} m snap); close at the first vertex or with Enter`);
  }

  snap([x, z]) {
    const s = (v) => Math.max(-this.half, Math.min(this.half, Math.round(v / GRID_STEP) * GRID_STEP)) + 0;
    return [s(x), s(z)];
  }

  // Would an edge from the last vertex to p meet an earlier edge (not the last one)?
  crossesAt(p) {
    const pts = this.points, n = pts.length;
    if (n < 2) return null;
    const a = pts[n - 1];
    for (let i = 0; i + 2 < n; ++i) {
      // The first edge may touch p when p closes the ring at vertex 0.
      if (i === 0 && sameP(p, pts[0])) continue;
      if (segmentsMeet(pts[i], pts[i + 1], a, p)) return i;
    }
    // Backtracking along the last edge (a spike) folds the outline onto itself.
    if (Math.abs(cross(pts[n - 2], a, p)) < 1e-12 &&
        (p[0] - a[0]) * (pts[n - 2][0] - a[0]) + (p[1] - a[1]) * (pts[n - 2][1] - a[1]) > 0) return n - 2;
    return null;
  }

  click(raw) {
    if (this.closing) return;
    const p = this.snap(raw);
    const pts = this.points;
    if (pts.length && sameP(p, pts[0])) {
      if (pts.length >= 3) return this.close();
      return this.onMessage(`draw: a floor needs at least 3 vertices, got ${pts.length}`, true);
    }
    if (pts.length && sameP(p, pts[pts.length - 1])) return;  // a double click
    if (pts.some((q) => sameP(p, q))) {
      return this.onMessage(`draw: (${p.join(", ")}) is already a vertex: the outline would touch itself`, true);
    }
    const c = this.crossesAt(p);
    if (c !== null) {
      return this.onMessage(`draw: an edge to (${p.join(", ")}) would cross edge ` +
                            `(${pts[c].join(", ")})–(${pts[c + 1].join(", ")}); pick another point`, true);
    }
    pts.push(p);
    this.onMessage(`draw: ${vertices(pts.length)}; last (${p.join(", ")}) m`);
    this.draw();
  }

  move(raw) {
    const p = this.snap(raw);
    if (this.hover && sameP(p, this.hover)) return;
    this.hover = p;
    this.draw();
  }

  undo() {
    if (!this.points.length) return;
    this.points.pop();
    this.onMessage(`draw: ${vertices(this.points.length)}`);
    this.draw();
  }

  async close() {
    if (this.closing) return;
    const { ring, error } = checkRing(this.points);
    if (error) return this.onMessage(`draw: ${error}`, true);
    this.closing = true;
    try {
      await this.onClose(ring);
    } finally {
      this.closing = false;
    }
  }

  // Ends the session once onClose has taken the outline.
  finish() {
    this.active = false;
    this.points = [];
    this.hover = null;
  }

  cancel() {
    this.finish();
    this.onCancel();
  }

  draw() {
    const svg = this.svg, h = this.half, m = 0.45;
    svg.replaceChildren();
    svg.setAttribute("viewBox", `${-h - m} ${-h - m} ${2 * (h + m)} ${2 * (h + m)}`);
    svg.setAttribute("preserveAspectRatio", "xMidYMid meet");
    const grid = el("g", { class: "grid" }, svg);
    el("rect", { class: "grid-area", x: -h, y: -h, width: 2 * h, height: 2 * h }, grid);
    const n = Math.round(h / GRID_STEP);
    for (let i = -n; i <= n; ++i) {
      const v = i * GRID_STEP, metre = Math.abs(v - Math.round(v)) < 1e-9;
      const cls = v === 0 ? "axis" : metre ? "metre" : "";
      el("line", { class: cls, x1: v, y1: -h, x2: v, y2: h }, grid);
      el("line", { class: cls, x1: -h, y1: v, x2: h, y2: v }, grid);
      if (metre) {
        el("text", { x: v, y: -h - 0.1, "text-anchor": "middle", "font-size": 0.16 }, grid).textContent = `${v} m`;
        el("text", { x: -h - 0.1, y: v, "text-anchor": "end", "dominant-baseline": "middle", "font-size": 0.16 }, grid)
            .textContent = `${v}`;
      }
    }
    const pts = this.points;
    if (pts.length >= 3) el("polygon", { class: "draft-fill", points: pts.map((p) => p.join(",")).join(" ") }, svg);
    if (pts.length >= 2) el("polyline", { class: "draft", points: pts.map((p) => p.join(",")).join(" ") }, svg);
    if (pts.length && this.hover) {
      const last = pts[pts.length - 1];
      const bad = !sameP(this.hover, pts[0]) && (pts.some((q) => sameP(q, this.hover)) || this.crossesAt(this.hover) !== null);
      el("line", { class: bad ? "rubber bad" : "rubber", x1: last[0], y1: last[1], x2: this.hover[0], y2: this.hover[1] }, svg);
    }
    pts.forEach((p, i) => el("circle", { class: i === 0 ? "vertex first" : "vertex", cx: p[0], cy: p[1],
                                         r: i === 0 ? 0.1 : 0.06, "data-vertex": i }, svg));
    if (this.hover) {
      el("circle", { class: "cursor", cx: this.hover[0], cy: this.hover[1], r: 0.05 }, svg);
      el("text", { class: "coords", x: -h, y: h + 0.3, "font-size": 0.16 }, svg).textContent =
          `x ${this.hover[0].toFixed(2)} m, z ${this.hover[1].toFixed(2)} m` +
          (pts.length >= 3 ? ` · area ${Math.abs(signedArea(pts)).toFixed(2)} m²` : "");
    }
  }
}
