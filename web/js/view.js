// Drawing a scene into an SVG element, top-down in metres: x to the right, z down (the
// camera of src/render/render.h). An object is its footprint rotated by -yaw (its front,
// local +z, points to (sin yaw, cos yaw)), with a front mark, in its class colour.

const NS = "http://www.w3.org/2000/svg";
const CEILING = new Set(["ceiling_lamp", "pendant_lamp"]);

export function el(name, attrs = {}, parent = null) {
  const e = document.createElementNS(NS, name);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
  if (parent) parent.appendChild(e);
  return e;
}

export function floorBounds(scene) {
  let minX = Infinity, minZ = Infinity, maxX = -Infinity, maxZ = -Infinity;
  for (const poly of scene.floor.polygons) {
    for (const [x, z] of poly) {
      minX = Math.min(minX, x); maxX = Math.max(maxX, x);
      minZ = Math.min(minZ, z); maxZ = Math.max(maxZ, z);
    }
  }
  return { minX, minZ, maxX, maxZ };
}

function floorPath(scene) {
  let d = "";
  scene.floor.polygons.forEach((poly, i) => {
    d += "M" + poly.map(([x, z]) => `${x} ${z}`).join("L") + "Z";
    const holes = (scene.floor.holes && scene.floor.holes[i]) || [];
    for (const h of holes) d += "M" + h.map(([x, z]) => `${x} ${z}`).join("L") + "Z";
  });
  return d;
}

// A viridis-like ramp, t in [0, 1] (the heatmap render's, src/render/heatmap.cpp).
export function ramp(t) {
  const s = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]];
  t = Math.min(1, Math.max(0, t)) * 4;
  const i = Math.min(3, Math.floor(t)), f = t - i;
  const c = s[i].map((a, k) => Math.round(a + (s[i + 1][k] - a) * f));
  return `rgb(${c[0]},${c[1]},${c[2]})`;
}

// opts: colors (class -> css colour), selected (index), worst (index), heatmap (the
// query answer's heatmap), heatClass (class name or "" for argmax), probe ([x, z]),
// labels, handles (rotate / resize handles on the selection).
export function drawScene(svg, scene, opts = {}) {
  svg.replaceChildren();
  const b = floorBounds(scene);
  const m = 0.35;
  svg.setAttribute("viewBox", `${b.minX - m} ${b.minZ - m} ${b.maxX - b.minX + 2 * m} ${b.maxZ - b.minZ + 2 * m}`);
  svg.setAttribute("preserveAspectRatio", "xMidYMid meet");
  const defs = el("defs", {}, svg);
  const clip = el("clipPath", { id: `${svg.id || "s"}-floorclip` }, defs);
  el("path", { d: floorPath(scene), "clip-rule": "evenodd" }, clip);
  el("path", { class: "floor", d: floorPath(scene), "fill-rule": "evenodd" }, svg);

  if (opts.heatmap) {
    const h = opts.heatmap;
    const g = el("g", { class: "heat", "clip-path": `url(#${svg.id || "s"}-floorclip)` }, svg);
    const ci = opts.heatClass ? h.classes.indexOf(opts.heatClass) : -1;
    let lo = 1, hi = 0;
    if (ci >= 0) for (const c of h.cells) { lo = Math.min(lo, c.p[ci]); hi = Math.max(hi, c.p[ci]); }
    for (const c of h.cells) {
      const fill = ci >= 0 ? ramp(hi > lo ? (c.p[ci] - lo) / (hi - lo) : 1)
                           : (opts.colors[h.classes[c.argmax]] || "#999");
      el("rect", { x: c.x - h.cell / 2 - 0.002, y: c.z - h.cell / 2 - 0.002, width: h.cell + 0.004,
                   height: h.cell + 0.004, fill, "fill-opacity": 0.6 }, g);
    }
  }

  // Floor objects by the height of their top, ceiling objects last (as the PNG render).
  const order = scene.objects.map((o, i) => i).sort((a, b2) => {
    const oa = scene.objects[a], ob = scene.objects[b2];
    const ca = CEILING.has(oa.class), cb = CEILING.has(ob.class);
    if (ca !== cb) return ca ? 1 : -1;
    return (oa.position[1] + oa.half_size[1]) - (ob.position[1] + ob.half_size[1]);
  });
  for (const i of order) {
    const o = scene.objects[i];
    const [x, , z] = o.position, [hx, , hz] = o.half_size;
    const deg = -o.yaw * 180 / Math.PI;
    const cls = ["obj"];
    if (CEILING.has(o.class)) cls.push("ceiling");
    if (i === opts.selected) cls.push("selected");
    if (i === opts.worst) cls.push("worst");
    const g = el("g", { class: cls.join(" "), "data-index": i, "data-class": o.class,
                        transform: `translate(${x} ${z}) rotate(${deg})` }, svg);
    el("rect", { x: -hx, y: -hz, width: 2 * hx, height: 2 * hz, fill: opts.colors[o.class] || "#999" }, g);
    el("line", { class: "front", x1: -hx * 0.6, y1: hz * 0.85, x2: hx * 0.6, y2: hz * 0.85 }, g);
    if (opts.labels) {
      const t = el("text", { x: 0, y: 0, "text-anchor": "middle", "dominant-baseline": "middle",
                             "font-size": 0.11, transform: `rotate(${-deg})` }, g);
      t.textContent = o.class.replace(/_/g, " ");
    }
    if (opts.handles && i === opts.selected) {
      el("circle", { class: "handle", "data-handle": "rotate", cx: 0, cy: hz + 0.22, r: 0.08 }, g);
      el("rect", { class: "handle", "data-handle": "resize", x: hx - 0.06, y: hz - 0.06, width: 0.12, height: 0.12 }, g);
    }
  }
  if (opts.probe) el("circle", { class: "probe", cx: opts.probe[0], cy: opts.probe[1], r: 0.12 }, svg);
}

// Pointer position in the SVG's user units (metres of the centred frame).
export function svgPoint(svg, evt) {
  const p = svg.createSVGPoint();
  p.x = evt.clientX;
  p.y = evt.clientY;
  const q = p.matrixTransform(svg.getScreenCTM().inverse());
  return [q.x, q.y];
}
