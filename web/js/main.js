// The cofs editor page: wires the controls to the API (api.js), the editor state
// (editor.js), the SVG drawing (view.js) and the floor drawing mode (draw.js).
// `window.cofsApp` exposes the state for the end-to-end test.
import * as api from "./api.js";
import { FloorDrawer, signedArea } from "./draw.js";
import { Editor } from "./editor.js";
import { drawScene, svgPoint } from "./view.js";

const $ = (id) => document.getElementById(id);
const svg = $("editor");
let rooms = [];
let colors = {};
let floors = [];
let variants = [];
let heatmap = null;       // last heatmap answer
let probe = null;         // [x, z] of the last "what goes here?" click
let pendingAdd = false;   // the next click places the new object

let drawnFloors = 0;       // floors drawn so far (their scene ids)

const editor = new Editor(redraw);
const drawer = new FloorDrawer(svg, {
  onMessage: (text, error) => status(text, error),
  onClose: finishDrawing,
  onCancel: () => { setDrawing(false); status("draw: cancelled"); redraw(); },
});
window.cofsApp = { editor, api, drawer, get variants() { return variants; }, get floors() { return floors; } };

function status(text, error = false) {
  $("status").textContent = text;
  $("status").className = error ? "error" : "";
}

// Runs an API call with the page marked busy; errors go to the status line.
async function busy(label, fn) {
  document.body.classList.add("busy");
  status(label + "…");
  const t0 = performance.now();
  try {
    const r = await fn();
    status(`${label}: ${((performance.now() - t0) / 1000).toFixed(2)} s`);
    return r;
  } catch (e) {
    status(`${label}: ${e.message}`, true);
    return null;
  } finally {
    document.body.classList.remove("busy");
  }
}

function roomType() { return $("room").value; }
function sampling() {
  return { seed: Number($("seed").value) || 0, temperature: Number($("temperature").value) || 1,
           refresh: $("refresh").value, max_retries: Number($("max_retries").value) || 0 };
}
function fillClasses(select, classes, first) {
  select.replaceChildren();
  if (first !== undefined) select.add(new Option(first, ""));
  for (const c of classes) select.add(new Option(c, c));
}

async function loadRooms() {
  const r = await busy("rooms", api.rooms);
  if (!r) return;
  rooms = r.rooms;
  for (const room of rooms) {
    const o = new Option(room.name + (room.model.available ? "" : " (no model)"), room.name);
    o.disabled = !room.model.available;
    $("room").add(o);
  }
  await roomChanged();
}

async function roomChanged() {
  if (drawer.active) drawer.cancel();
  const room = rooms.find((r) => r.name === roomType());
  colors = room.colors;
  fillClasses($("sel-class"), room.classes);
  fillClasses($("add-class"), room.classes, "(anything)");
  fillClasses($("heatmap-class"), room.classes, "(most likely class)");
  $("legend").replaceChildren(...room.classes.map((c) => {
    const s = document.createElement("span");
    s.style.setProperty("--c", colors[c]);
    s.textContent = c;
    return s;
  }));
  const f = await busy("floors", () => api.floors(roomType(), 8, 1));
  if (!f) return;
  floors = f.floors;
  $("floor").replaceChildren(...floors.map((fl, i) => new Option(fl.scene_id || `floor ${i}`, i)));
  editor.load(floors[0]);
}

function currentFloorScene() {
  return floors[Number($("floor").value)] || floors[0];
}

// --- drawing a floor plan (draw.js) --------------------------------------------------------
function setDrawing(on) {
  document.body.classList.toggle("drawing", on);
  $("draw-bar").hidden = !on;
  $("tools").hidden = on;
}

function startDrawing() {
  const room = rooms.find((r) => r.name === roomType());
  if (!room) return;
  pendingAdd = false;
  $("draw").blur();  // Enter closes the outline, not a click on this button again
  setDrawing(true);
  drawer.start(room.room_side);
}

// The outline passed the page's check; the server checks it as it checks every floor
// (the scene reader, here through /api/export) and what it sends back becomes the
// current floor, exactly like a preset. A refusal keeps the drawing open.
async function finishDrawing(ring) {
  const scene = { room_type: roomType(), scene_id: `drawn-${drawnFloors + 1}`, floor: { polygons: [ring] }, objects: [] };
  const checked = await busy("draw", () => api.exportScene({ scene, format: "json" }));
  if (!checked) return;
  drawer.finish();
  drawnFloors += 1;
  const area = Math.abs(signedArea(checked.floor.polygons[0]));
  floors.push(checked);
  $("floor").add(new Option(`${checked.scene_id} (${area.toFixed(1)} m²)`, floors.length - 1));
  $("floor").value = floors.length - 1;
  setDrawing(false);
  heatmap = null;
  probe = null;
  editor.load(checked);
  status(`draw: ${checked.floor.polygons[0].length} vertices, ${area.toFixed(2)} m²`);
}

async function generate() {
  if (drawer.active) drawer.cancel();
  const base = currentFloorScene();
  const r = await busy("generate", () => api.generate({ room_type: roomType(), floor: base.floor,
                                                      n: Number($("n").value) || 4, ...sampling() }));
  if (!r) return;
  variants = r.layouts;
  const g = $("gallery");
  g.replaceChildren();
  variants.forEach((l, i) => {
    const t = document.createElementNS("http://www.w3.org/2000/svg", "svg");
    t.classList.add("thumb");
    t.id = `thumb-${i}`;
    t.dataset.index = i;
    drawScene(t, l, { colors });
    t.addEventListener("click", () => pick(i));
    g.appendChild(t);
  });
  pick(0);
}

function pick(i) {
  document.querySelectorAll("#gallery .thumb").forEach((t) => t.classList.toggle("active", Number(t.dataset.index) === i));
  heatmap = null;
  probe = null;
  editor.load(variants[i]);
}

function redraw() {
  if (drawer.active) return drawer.draw();
  if (!editor.scene) return;
  const worst = editor.scores ? editor.scores.worst : -1;
  drawScene(svg, editor.scene, { colors, selected: editor.selected, worst, heatmap, labels: true, handles: true,
                                 heatClass: $("heatmap-class").value, probe });
  const o = editor.object();
  $("selection").hidden = !o;
  $("selection-empty").hidden = !!o;
  if (o) {
    $("sel-class").value = o.class;
    const f = (v) => v.toFixed(2).padStart(6);
    $("sel-values").textContent =
        `position ${f(o.position[0])} ${f(o.position[1])} ${f(o.position[2])}\n` +
        `size     ${f(2 * o.half_size[0])} ${f(2 * o.half_size[1])} ${f(2 * o.half_size[2])}\n` +
        `yaw      ${f(o.yaw * 180 / Math.PI)}°`;
    for (const box of document.querySelectorAll("[data-lock]")) box.checked = editor.locks[editor.selected][box.dataset.lock];
  }
  const list = $("scores");
  list.replaceChildren();
  if (editor.scores) {
    for (const s of editor.scores.objects) {
      const li = document.createElement("li");
      li.textContent = `${s.class} #${s.index}: ${s.log_likelihood.toFixed(1)}`;
      if (s.index === editor.scores.worst) li.className = "worst";
      li.addEventListener("click", () => editor.select(s.index));
      list.appendChild(li);
    }
  }
  $("undo").disabled = !editor.undoStack.length;
  $("redo").disabled = !editor.redoStack.length;
}

// --- dragging: move the body, rotate by the dot, resize by the corner -----------------
let drag = null;
svg.addEventListener("pointerdown", (e) => {
  if (drawer.active) return drawer.click(svgPoint(svg, e));
  if (!editor.scene) return;
  const p = svgPoint(svg, e);
  const g = e.target.closest(".obj");
  if (pendingAdd || $("heatmap-mode").checked || !g) {
    if (pendingAdd) return addObject(p);
    if ($("heatmap-mode").checked) return whatGoesHere(p);
    editor.select(-1);
    return;
  }
  const i = Number(g.dataset.index);
  if (i !== editor.selected) editor.select(i);
  const o = editor.scene.objects[i];
  drag = { i, mode: e.target.dataset.handle || "move", start: p, pos: [...o.position], moved: false };
  editor.record();
  svg.setPointerCapture(e.pointerId);
});
svg.addEventListener("pointermove", (e) => {
  if (drawer.active) return drawer.move(svgPoint(svg, e));
  if (!drag) return;
  const p = svgPoint(svg, e);
  const o = editor.scene.objects[drag.i];
  const dx = p[0] - o.position[0], dz = p[1] - o.position[2];
  if (drag.mode === "move") {
    o.position[0] = +(drag.pos[0] + p[0] - drag.start[0]).toFixed(3);
    o.position[2] = +(drag.pos[2] + p[1] - drag.start[1]).toFixed(3);
    editor.locks[drag.i].position = true;
  } else if (drag.mode === "rotate") {
    o.yaw = +Math.atan2(dx, dz).toFixed(4);
    editor.locks[drag.i].yaw = true;
  } else {
    const c = Math.cos(o.yaw), s = Math.sin(o.yaw);
    o.half_size[0] = +Math.max(0.05, Math.abs(dx * c - dz * s)).toFixed(3);
    o.half_size[2] = +Math.max(0.05, Math.abs(dx * s + dz * c)).toFixed(3);
    editor.locks[drag.i].size = true;
  }
  drag.moved = true;
  redraw();
});
svg.addEventListener("pointerup", () => {
  if (drag && !drag.moved) editor.undoStack.pop();  // a click, not a change
  else if (drag) editor.changed();
  drag = null;
});

// --- model calls -----------------------------------------------------------------------
async function resampleSelection() {
  const i = editor.selected;
  if (i < 0) return;
  const r = await busy("resample", () => api.complete({ scene: editor.scene, n: 1, ...sampling(),
      resample: [{ index: i, lock: editor.lockedOf(i) }] }));
  if (r) { bumpSeed(); editor.apply(r.layouts[0]); }
}

async function completeRoom() {
  const r = await busy("complete", () => api.complete({ scene: editor.scene, n: 1, ...sampling(),
                                                         add: Number($("add-count").value) || 1 }));
  if (r) { bumpSeed(); editor.apply(r.layouts[0]); }
}

async function addObject(at) {
  pendingAdd = false;
  const cond = {};
  if ($("add-class").value) cond.class = $("add-class").value;
  if (at) cond.position = [at[0], null, at[1]];
  const r = await busy("add", () => api.complete({ scene: editor.scene, n: 1, ...sampling(),
                                                    condition: { objects: [cond] } }));
  if (!r) return;
  bumpSeed();
  editor.apply(r.layouts[0]);
  const i = editor.scene.objects.length - 1;
  editor.locks[i] = { class: !!cond.class, position: !!cond.position, size: false, yaw: false };
  editor.select(i);
}

async function findOutliers() {
  const r = await busy("outliers", () => api.outliers({ scene: editor.scene }));
  if (!r) return;
  editor.scores = r;
  redraw();
}

async function fixWorst() {
  if (!editor.scene.objects.length) return;
  let worst = editor.scores ? editor.scores.worst : -1;
  if (worst < 0) {
    const s = await busy("outliers", () => api.outliers({ scene: editor.scene }));
    if (!s) return;
    worst = s.worst;
  }
  const free = editor.unlockedOf(worst);
  if (!free.length) return status(`fix: object ${worst} has every attribute locked`, true);
  const r = await busy("fix", () => api.outliers({ scene: editor.scene, fix: true, fix_attributes: free, ...sampling() }));
  if (!r) return;
  bumpSeed();
  editor.apply(r.fix.layout);
  editor.scores = { objects: r.fix.objects_after, worst: r.fix.objects_after[0].index };
  editor.select(r.fix.index);
}

async function whatGoesHere(p) {
  probe = p;
  const point = await busy("query", () => api.query({ scene: editor.scene, object: { position: [p[0], null, p[1]] }, top: 8 }));
  if (point) {
    $("query").replaceChildren(...point.classes.map((c) => {
      const li = document.createElement("li");
      li.textContent = `${c.class}: ${(100 * c.probability).toFixed(1)} %`;
      return li;
    }));
  }
  if (!heatmap) {
    const h = await busy("heatmap", () => api.query({ scene: editor.scene, heatmap: { grid: 16 }, top: 1 }));
    if (h) heatmap = h.heatmap;
  }
  redraw();
}

function bumpSeed() { $("seed").value = (Number($("seed").value) || 0) + 1; }

async function download(kind) {
  const req = kind === "png" ? api.render({ scene: editor.scene, format: "png", size: 1024, legend: true })
                             : api.exportScene({ scene: editor.scene, format: kind });
  const blob = await busy(`export ${kind}`, () => req);
  if (!blob) return;
  const b = blob instanceof Blob ? blob : new Blob([JSON.stringify(blob, null, 2)], { type: "application/json" });
  const a = document.createElement("a");
  a.href = URL.createObjectURL(b);
  a.download = `${editor.scene.scene_id || "layout"}.${kind}`;
  a.click();
  setTimeout(() => URL.revokeObjectURL(a.href), 1000);
}

async function upload(file) {
  if (drawer.active) drawer.cancel();
  try {
    const doc = JSON.parse(await file.text());
    if (!doc.floor) throw new Error("the file has no \"floor\" (use a scene JSON)");
    if (doc.room_type && doc.room_type !== roomType()) { $("room").value = doc.room_type; await roomChanged(); }
    doc.objects = doc.objects || [];
    floors.push(doc);
    $("floor").add(new Option(file.name, floors.length - 1));
    $("floor").value = floors.length - 1;
    editor.load(doc);
    status(`${file.name}: ${doc.objects.length} objects`);
  } catch (e) {
    status(`${file.name}: ${e.message}`, true);
  }
}

// --- wiring --------------------------------------------------------------------------------
$("room").addEventListener("change", roomChanged);
$("floor").addEventListener("change", () => {
  if (drawer.active) drawer.cancel();
  heatmap = null;
  editor.load(currentFloorScene());
});
$("draw").addEventListener("click", startDrawing);
$("draw-undo").addEventListener("click", () => drawer.undo());
$("draw-close").addEventListener("click", () => drawer.close());
$("draw-cancel").addEventListener("click", () => drawer.cancel());
$("upload").addEventListener("change", (e) => e.target.files[0] && upload(e.target.files[0]));
$("generate").addEventListener("click", generate);
$("undo").addEventListener("click", () => editor.undo());
$("redo").addEventListener("click", () => editor.redo());
$("resample").addEventListener("click", resampleSelection);
$("complete").addEventListener("click", completeRoom);
$("outliers").addEventListener("click", findOutliers);
$("fix").addEventListener("click", fixWorst);
$("add").addEventListener("click", () => {
  if ($("add-here").checked) { pendingAdd = true; status("click on the floor to place it"); } else addObject(null);
});
$("delete").addEventListener("click", () => editor.selected >= 0 && editor.remove(editor.selected));
$("heatmap-class").addEventListener("change", redraw);
$("heatmap-mode").addEventListener("change", () => { if (!$("heatmap-mode").checked) { heatmap = null; probe = null; redraw(); } });
$("sel-class").addEventListener("change", () => {
  const o = editor.object();
  if (!o) return;
  editor.record();
  o.class = $("sel-class").value;
  editor.locks[editor.selected].class = true;
  editor.changed();
});
for (const box of document.querySelectorAll("[data-lock]")) {
  box.addEventListener("change", () => {
    if (editor.selected < 0) return;
    editor.locks[editor.selected][box.dataset.lock] = box.checked;
  });
}
$("export-json").addEventListener("click", () => download("json"));
$("export-glb").addEventListener("click", () => download("glb"));
$("export-png").addEventListener("click", () => download("png"));
document.addEventListener("keydown", (e) => {
  if (e.target.tagName === "INPUT" || e.target.tagName === "SELECT") return;
  if (drawer.active) {
    const keys = { Enter: () => drawer.close(), Escape: () => drawer.cancel(), Backspace: () => drawer.undo(),
                   Delete: () => drawer.undo() };
    const undo = (e.ctrlKey || e.metaKey) && e.key === "z";
    if (keys[e.key] || undo) {
      e.preventDefault();
      (undo ? keys.Backspace : keys[e.key])();
    }
    return;
  }
  if ((e.ctrlKey || e.metaKey) && e.key === "z") { e.preventDefault(); editor.undo(); }
  if ((e.ctrlKey || e.metaKey) && (e.key === "y" || (e.shiftKey && e.key === "Z"))) { e.preventDefault(); editor.redo(); }
  if ((e.key === "Delete" || e.key === "Backspace") && editor.selected >= 0) editor.remove(editor.selected);
});
// Any edit invalidates the heatmap (it depends on the other objects).
const baseChanged = editor.changed.bind(editor);
editor.changed = () => { heatmap = null; baseChanged(); };

loadRooms();
