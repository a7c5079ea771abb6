// The map editor page: state, undo/redo, mouse tools, keyboard, load and save.
// Drawing is in editor_draw.js, the side panels in editor_panels.js; the server
// (guia_map_editor/server.py) reads, checks and writes the files.

import { render, screenToWorld, worldToScreen } from "./editor_draw.js";
import { renderPanels, bindPanels, showFileError, setMessage } from "./editor_panels.js";

const TOKEN = document.querySelector('meta[name="guia-token"]').content;
const UNDO_LIMIT = 300;
const HIT_PX = 8;

export const S = {
  map: defaultMap(),
  tour: null,
  mapPath: "",
  tourPath: "",
  mapDigest: null,
  tourDigest: null,
  soundIds: null,
  warnings: [],
  selection: null, // {kind: "case" | "obstacle" | "goal", index}
  tool: "select",
  draft: [], // vertices of the polygon being inserted
  cursor: null, // snapped world position under the mouse while inserting
  undo: [],
  redo: [],
  saved: "",
  issues: [],
  reach: null,
  reachMessage: "",
  robotRadiusM: 0.2,
  view: { scale: 0.1, ox: 0, oy: 0, yUp: true },
};

export function defaultMap() {
  return { id: "mapa", ruta: "", ancho: 8000, alto: 5000, pxcm: 10, pared: 20, doctype: null, comments: [], cases: [], obstacles: [] };
}

const svg = document.getElementById("canvas");

// ---- server ---------------------------------------------------------------------------

export async function api(path, body) {
  let response;
  try {
    response = await fetch(path, {
      method: "POST",
      headers: { "Content-Type": "application/json", "X-Guia-Token": TOKEN },
      body: JSON.stringify(body || {}),
    });
  } catch (err) {
    return { status: 0, data: { error: `the editor's server does not answer (${err}); is it still running?` } };
  }
  let data;
  try {
    data = await response.json();
  } catch {
    data = { error: `bad reply from the server (HTTP ${response.status})` };
  }
  return { status: response.status, data };
}

// ---- document, undo and redo --------------------------------------------------------------

function snapshot() {
  return JSON.stringify({ map: S.map, tour: S.tour });
}

function restore(text) {
  const value = JSON.parse(text);
  S.map = value.map;
  S.tour = value.tour;
  const sel = S.selection;
  if (sel && !itemAt(sel)) S.selection = null;
}

function itemAt(sel) {
  if (sel.kind === "goal") return S.tour && S.tour.goals[sel.index];
  return (sel.kind === "case" ? S.map.cases : S.map.obstacles)[sel.index];
}

// Apply `fn` as one undoable step; a step that changes nothing is not recorded.
export function edit(fn) {
  const before = snapshot();
  fn();
  if (snapshot() !== before) {
    S.undo.push(before);
    if (S.undo.length > UNDO_LIMIT) S.undo.shift();
    S.redo = [];
  }
  changed();
}

export function undo() {
  if (!S.undo.length) return;
  S.redo.push(snapshot());
  restore(S.undo.pop());
  changed();
  setMessage("undone");
}

export function redo() {
  if (!S.redo.length) return;
  S.undo.push(snapshot());
  restore(S.redo.pop());
  changed();
  setMessage("redone");
}

export function isDirty() {
  return snapshot() !== S.saved;
}

export function changed() {
  redraw();
  scheduleValidate();
  scheduleReach();
}

export function redraw() {
  render(svg, S, S.view);
  renderPanels();
}

// ---- live checks ----------------------------------------------------------------------------

let validateTimer = null;
let validateSeq = 0;
let checkedIssues = [];

function scheduleValidate() {
  clearTimeout(validateTimer);
  validateTimer = setTimeout(validateNow, 120);
}

async function validateNow() {
  const seq = ++validateSeq;
  const { status, data } = await api("/api/validate", { map: S.map, tour: S.tour, sound_ids: S.soundIds });
  if (seq !== validateSeq) return;
  checkedIssues = status === 200 ? data.issues : [{ level: "error", code: "validate", kind: "map", index: null, marks: [], message: data.error }];
  mergeIssues();
}

function mergeIssues() {
  S.issues = checkedIssues.concat((S.reach && S.reach.issues) || []);
  redraw();
}

let reachTimer = null;
let reachSeq = 0;

export function reachSettings() {
  const num = (id, fallback) => {
    const v = parseFloat(document.getElementById(id).value);
    return Number.isFinite(v) ? v : fallback;
  };
  return {
    radius_m: num("reach-radius", 0.2),
    safety_m: num("reach-safety", 0.6),
    max_replan: Math.round(num("reach-replan", 3)),
    min_safety_m: num("reach-min-safety", null),
  };
}

export function scheduleReach(force = false) {
  clearTimeout(reachTimer);
  if (!force && !document.getElementById("reach-auto").checked) return;
  reachTimer = setTimeout(reachNow, force ? 0 : 700);
}

async function reachNow() {
  const seq = ++reachSeq;
  const settings = reachSettings();
  S.robotRadiusM = settings.radius_m;
  S.reachMessage = "checking…";
  renderPanels();
  const { status, data } = await api("/api/reach", { map: S.map, tour: S.tour, ...settings });
  if (seq !== reachSeq) return;
  if (status === 200) {
    S.reach = data;
    S.reachMessage = data.message;
  } else {
    S.reach = null;
    S.reachMessage = `reachability check failed: ${data.error}`;
  }
  mergeIssues();
}

// ---- view -----------------------------------------------------------------------------

export function fit() {
  const rect = svg.getBoundingClientRect();
  const margin = 30;
  const w = Math.max(rect.width - 2 * margin, 50), h = Math.max(rect.height - 2 * margin, 50);
  const scale = Math.min(w / (S.map.ancho || 1), h / (S.map.alto || 1));
  S.view.scale = scale > 0 && Number.isFinite(scale) ? scale : 0.1;
  S.view.ox = margin + (w - S.map.ancho * S.view.scale) / 2;
  const top = margin + (h - S.map.alto * S.view.scale) / 2;
  S.view.oy = S.view.yUp ? top + S.map.alto * S.view.scale : top;
  redraw();
}

export function zoomAt(factor, sx, sy) {
  const [wx, wy] = screenToWorld(S.view, [sx, sy]);
  S.view.scale = Math.min(Math.max(S.view.scale * factor, 1e-4), 1e3);
  const [nx, ny] = worldToScreen(S.view, [wx, wy]);
  S.view.ox += sx - nx;
  S.view.oy += sy - ny;
  redraw();
}

// Pan (keeping the zoom) so that world point p is in the middle of the canvas.
export function centerOn(p) {
  const [sx, sy] = worldToScreen(S.view, p);
  S.view.ox += svg.clientWidth / 2 - sx;
  S.view.oy += svg.clientHeight / 2 - sy;
}

function localPoint(event) {
  const rect = svg.getBoundingClientRect();
  return [event.clientX - rect.left, event.clientY - rect.top];
}

// Snap to an existing vertex within a few pixels, else to the grid (Alt: no snap).
// `moving` is the polygon being dragged (its own vertices are not snap targets) and,
// for a vertex drag, which vertex.
function snapped(event, screen, moving = null) {
  const world = screenToWorld(S.view, screen);
  if (!document.getElementById("snap").checked || event.altKey) return world.map((v) => Math.round(v));
  let best = null, bestD = HIT_PX;
  const consider = (kind, index) => (p, i) => {
    if (moving && moving.kind === kind && moving.index === index && (moving.vertex === undefined || moving.vertex === i)) return;
    const [sx, sy] = worldToScreen(S.view, p);
    const d = Math.hypot(sx - screen[0], sy - screen[1]);
    if (d < bestD) { best = p; bestD = d; }
  };
  S.map.obstacles.forEach((o, k) => o.points.forEach(consider("obstacle", k)));
  S.map.cases.forEach((c, k) => c.points.forEach(consider("case", k)));
  S.draft.slice(1).forEach(consider("draft", -1));
  if (best) return [best[0], best[1]];
  const cm = Math.max(parseFloat(document.getElementById("snap-cm").value) || 10, 0.01);
  const step = cm * (S.map.pxcm || 1);
  return world.map((v) => Math.round(v / step) * step);
}

// ---- hit testing ------------------------------------------------------------------------------

function inside(p, poly) {
  let hit = false;
  for (let i = 0, j = poly.length - 1; i < poly.length; j = i++) {
    const [xi, yi] = poly[i], [xj, yj] = poly[j];
    if ((yi > p[1]) !== (yj > p[1]) && p[0] < ((xj - xi) * (p[1] - yi)) / (yj - yi) + xi) hit = !hit;
  }
  return hit;
}

function hit(screen) {
  if (S.tour) {
    for (let i = S.tour.goals.length - 1; i >= 0; i--) {
      const g = S.tour.goals[i];
      const [sx, sy] = worldToScreen(S.view, [g.x, g.y]);
      if (Math.hypot(sx - screen[0], sy - screen[1]) <= HIT_PX) return { kind: "goal", index: i };
    }
  }
  const world = screenToWorld(S.view, screen);
  for (let i = S.map.cases.length - 1; i >= 0; i--) if (inside(world, S.map.cases[i].points)) return { kind: "case", index: i };
  for (let i = S.map.obstacles.length - 1; i >= 0; i--) if (inside(world, S.map.obstacles[i].points)) return { kind: "obstacle", index: i };
  return null;
}

function hitVertex(screen) {
  const sel = S.selection;
  if (!sel || sel.kind === "goal") return null;
  const poly = itemAt(sel);
  if (!poly) return null;
  for (let i = 0; i < poly.points.length; i++) {
    const [sx, sy] = worldToScreen(S.view, poly.points[i]);
    if (Math.abs(sx - screen[0]) <= HIT_PX && Math.abs(sy - screen[1]) <= HIT_PX) return i;
  }
  return null;
}

// ---- mouse tools ------------------------------------------------------------------------------

let drag = null; // {mode: "pan" | "move" | "vertex" | "goal", start, before, ...}

function nextCaseId() {
  const ids = new Set(S.map.cases.map((c) => c.id));
  let n = S.map.cases.length + 1;
  while (ids.has(`Vitrina${n}`)) n++;
  return `Vitrina${n}`;
}

function nextGoalId() {
  const ids = new Set((S.tour ? S.tour.goals : []).map((g) => g.id));
  let n = (S.tour ? S.tour.goals.length : 0) + 1;
  while (ids.has(`objetivo${n}`)) n++;
  return `objetivo${n}`;
}

export function finishDraft() {
  if (S.draft.length < 3) {
    setMessage("a polygon needs at least 3 vertices", true);
    return;
  }
  const points = S.draft;
  S.draft = [];
  S.cursor = null;
  const kind = S.tool === "case" ? "case" : "obstacle";
  edit(() => {
    if (kind === "case") {
      S.map.cases.push({ id: nextCaseId(), points });
      S.selection = { kind, index: S.map.cases.length - 1 };
    } else {
      S.map.obstacles.push({ id: "", points });
      S.selection = { kind, index: S.map.obstacles.length - 1 };
    }
  });
  setMessage(`${kind} added (${points.length} vertices)`);
}

export function cancelDraft() {
  S.draft = [];
  S.cursor = null;
  redraw();
}

export function deleteItem(sel) {
  edit(() => {
    if (sel.kind === "goal") S.tour.goals.splice(sel.index, 1);
    else (sel.kind === "case" ? S.map.cases : S.map.obstacles).splice(sel.index, 1);
    S.selection = null;
  });
  setMessage(`${sel.kind} deleted`);
}

export function addGoal(p) {
  edit(() => {
    if (!S.tour) S.tour = { id: "recorrido1", goals: [] };
    S.tour.goals.push({ id: nextGoalId(), x: p[0], y: p[1], sonido: "", tipo: "paso", tiempo_accion: 0, tiempo_salida: 0 });
    S.selection = { kind: "goal", index: S.tour.goals.length - 1 };
  });
}

// Double clicks are detected here: the canvas is redrawn on every press, which makes
// the browser's own dblclick unreliable (its target element is gone).
let lastDown = null;

function onPointerDown(event) {
  const screen = localPoint(event);
  svg.setPointerCapture(event.pointerId);
  const now = performance.now();
  const double = event.button === 0 && lastDown && now - lastDown.t < 450 &&
    Math.hypot(screen[0] - lastDown.s[0], screen[1] - lastDown.s[1]) < 6;
  lastDown = double ? null : { t: now, s: screen };
  if (double) return onDoubleClick(event, screen);
  if (event.button === 1 || (event.button === 0 && spaceHeld)) {
    drag = { mode: "pan", start: screen, ox: S.view.ox, oy: S.view.oy };
    return;
  }
  if (event.button !== 0) return;
  const tool = S.tool;
  if (tool === "obstacle" || tool === "case") {
    const p = snapped(event, screen);
    if (S.draft.length >= 3) {
      const [fx, fy] = worldToScreen(S.view, S.draft[0]);
      if (Math.hypot(fx - screen[0], fy - screen[1]) <= HIT_PX) return finishDraft();
    }
    const last = S.draft[S.draft.length - 1];
    if (!last || last[0] !== p[0] || last[1] !== p[1]) S.draft.push(p);
    redraw();
    return;
  }
  if (tool === "goal") return addGoal(snapped(event, screen));
  let target = hit(screen);
  // A click just outside the selected polygon, on its outline, keeps it selected (to
  // double-click its edges).
  if (!target && tool === "select" && nearSelectedEdge(screen) !== null) target = S.selection;
  if (tool === "delete") {
    if (target) deleteItem(target);
    else setMessage("nothing there to delete: click inside an obstacle or case, or on a goal");
    return;
  }
  const vertex = hitVertex(screen);
  if (vertex !== null) {
    drag = { mode: "vertex", vertex, before: snapshot(), start: screen };
    return;
  }
  S.selection = target;
  redraw();
  if (!target) {
    drag = { mode: "pan", start: screen, ox: S.view.ox, oy: S.view.oy };
    return;
  }
  const world = screenToWorld(S.view, screen);
  const item = itemAt(target);
  const orig = target.kind === "goal" ? [[item.x, item.y]] : item.points.map((p) => [p[0], p[1]]);
  drag = { mode: target.kind === "goal" ? "goal" : "move", start: screen, world, orig, before: snapshot(), moved: false };
}

function onPointerMove(event) {
  const screen = localPoint(event);
  const world = screenToWorld(S.view, screen);
  const m = S.map;
  const units = m.pxcm > 0 ? m.pxcm * 100 : 1;
  document.getElementById("cursor").textContent =
    `x ${Math.round(world[0])}  y ${Math.round(world[1])}  (${(world[0] / units).toFixed(2)} m, ${(world[1] / units).toFixed(2)} m)`;
  if (!drag) {
    if ((S.tool === "obstacle" || S.tool === "case") && S.draft.length) {
      S.cursor = snapped(event, screen);
      render(svg, S, S.view);
    }
    return;
  }
  if (drag.mode === "pan") {
    S.view.ox = drag.ox + screen[0] - drag.start[0];
    S.view.oy = drag.oy + screen[1] - drag.start[1];
    render(svg, S, S.view);
    return;
  }
  if (Math.hypot(screen[0] - drag.start[0], screen[1] - drag.start[1]) < 3 && !drag.moved) return;
  drag.moved = true;
  const sel = S.selection;
  if (drag.mode === "vertex") {
    itemAt(sel).points[drag.vertex] = snapped(event, screen, { ...sel, vertex: drag.vertex });
  } else {
    // Move by a snapped offset so a snapped shape stays on the grid.
    const target = [drag.orig[0][0] + world[0] - drag.world[0], drag.orig[0][1] + world[1] - drag.world[1]];
    const p = snapped(event, worldToScreen(S.view, target), sel);
    const dx = p[0] - drag.orig[0][0], dy = p[1] - drag.orig[0][1];
    const item = itemAt(sel);
    if (drag.mode === "goal") { item.x = drag.orig[0][0] + dx; item.y = drag.orig[0][1] + dy; }
    else item.points = drag.orig.map((q) => [q[0] + dx, q[1] + dy]);
  }
  render(svg, S, S.view);
}

function onPointerUp() {
  if (drag && drag.before && drag.before !== snapshot()) {
    S.undo.push(drag.before);
    S.redo = [];
    changed();
  }
  drag = null;
}

function onWheel(event) {
  event.preventDefault();
  const [sx, sy] = localPoint(event);
  zoomAt(event.deltaY < 0 ? 1.15 : 1 / 1.15, sx, sy);
}

// Distance in pixels from screen point p to the segment a-b (screen coordinates).
function segmentDistance(p, a, b) {
  const dx = b[0] - a[0], dy = b[1] - a[1];
  const len2 = dx * dx + dy * dy;
  const t = len2 ? Math.max(0, Math.min(1, ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2)) : 0;
  return Math.hypot(p[0] - a[0] - t * dx, p[1] - a[1] - t * dy);
}

// Index of the selected polygon's edge within a few pixels of `screen`, or null.
function nearSelectedEdge(screen) {
  const sel = S.selection;
  if (!sel || sel.kind === "goal") return null;
  const poly = itemAt(sel);
  if (!poly) return null;
  const n = poly.points.length;
  for (let i = 0; i < n; i++) {
    const a = worldToScreen(S.view, poly.points[i]);
    const b = worldToScreen(S.view, poly.points[(i + 1) % n]);
    if (segmentDistance(screen, a, b) <= HIT_PX) return i;
  }
  return null;
}

// Select tool: double-click a vertex of the selected polygon to remove it, an edge to add one.
function onDoubleClick(event, screen) {
  if ((S.tool === "obstacle" || S.tool === "case") && S.draft.length >= 3) return finishDraft();
  if (S.tool !== "select" || !S.selection || S.selection.kind === "goal") return;
  const poly = itemAt(S.selection);
  const vertex = hitVertex(screen);
  if (vertex !== null) {
    if (poly.points.length <= 3) return setMessage("a polygon keeps at least 3 vertices", true);
    edit(() => { poly.points.splice(vertex, 1); });
    return setMessage(`vertex ${vertex + 1} removed`);
  }
  const i = nearSelectedEdge(screen);
  if (i === null) return;
  const n = poly.points.length;
  const p = snapped(event, screen);
  edit(() => { poly.points.splice(i + 1, 0, p); });
  setMessage(`vertex added between ${i + 1} and ${(i + 1) % n + 1}`);
}

// ---- tools and keys ---------------------------------------------------------------------------

export function setTool(tool) {
  if (S.draft.length && tool !== S.tool) cancelDraft();
  S.tool = tool;
  for (const b of document.querySelectorAll("[data-tool]")) b.classList.toggle("active", b.dataset.tool === tool);
  const hints = {
    select: "Click to select, drag to move; drag a white square to move a vertex, double-click it to remove it, double-click an edge to add one; drag empty space to pan; wheel zooms.",
    obstacle: "Click the vertices; click the first (yellow) one, double-click or Enter to finish; Backspace removes the last, Esc cancels.",
    case: "Click the vertices of the exhibit case; click the first one, double-click or Enter to finish. Set its id on the right.",
    goal: "Click where the robot should stop; goals are visited in list order.",
    delete: "Click inside an obstacle or case, or on a goal, to delete it.",
  };
  document.getElementById("hint").textContent = hints[tool];
}

let spaceHeld = false;

function onKey(event) {
  const typing = ["INPUT", "TEXTAREA"].includes(document.activeElement.tagName);
  const mod = event.ctrlKey || event.metaKey;
  if (mod && event.key.toLowerCase() === "s") { event.preventDefault(); save(); return; }
  if (typing) return;
  if (mod && event.key.toLowerCase() === "z") { event.preventDefault(); event.shiftKey ? redo() : undo(); return; }
  if (mod && event.key.toLowerCase() === "y") { event.preventDefault(); redo(); return; }
  if (mod) return;
  if (event.key === " ") { spaceHeld = true; event.preventDefault(); return; }
  if (event.key === "Escape") { if (S.draft.length) cancelDraft(); else { S.selection = null; redraw(); } return; }
  if (event.key === "Enter" && S.draft.length) { finishDraft(); return; }
  if (event.key === "Backspace" && S.draft.length) { S.draft.pop(); redraw(); return; }
  if ((event.key === "Delete" || event.key === "Backspace") && S.selection) { deleteItem(S.selection); return; }
  const tools = { v: "select", o: "obstacle", c: "case", g: "goal", d: "delete" };
  if (tools[event.key]) { setTool(tools[event.key]); return; }
  if (event.key === "f") fit();
  if (event.key === "+" || event.key === "=") zoomAt(1.25, svg.clientWidth / 2, svg.clientHeight / 2);
  if (event.key === "-") zoomAt(0.8, svg.clientWidth / 2, svg.clientHeight / 2);
}

// ---- files ------------------------------------------------------------------------------

function confirmDiscard() {
  return !isDirty() || window.confirm("The map has unsaved changes. Discard them?");
}

function resetHistory() {
  S.undo = [];
  S.redo = [];
  S.selection = null;
  S.draft = [];
  S.reach = null;
  S.saved = snapshot();
}

export async function openMap(path, tourPath, options = {}) {
  if (!path) { setMessage("type the map file's path first", true); return false; }
  if (!confirmDiscard()) return false;
  const { status, data } = await api("/api/load", { map_path: path, tour_path: tourPath || null });
  if (status === 404 && data.missing && options.quietIfMissing) {
    S.mapPath = path;
    S.saved = "";
    redraw();
    setMessage(`${path} does not exist yet: draw the new map here, Save creates it`);
    return false;
  }
  if (status !== 200) {
    showFileError(`Cannot load ${path}:\n${data.error}`);
    setMessage(`not loaded: ${data.error}`, true);
    return false;
  }
  showFileError(data.tour_error ? `The tour could not be loaded:\n${data.tour_error}` : "");
  S.map = data.map;
  S.tour = data.tour;
  S.mapPath = data.map_path;
  S.mapDigest = data.map_digest;
  S.tourPath = data.tour_path || "";
  S.tourDigest = data.tour_digest;
  S.soundIds = data.sound_ids;
  S.warnings = data.warnings;
  resetHistory();
  fit();
  changed();
  const tourNote = data.tour ? ` and ${data.tour_path} (${data.tour.goals.length} goals)` : "";
  setMessage(`loaded ${data.map_path}${tourNote}`);
  return true;
}

export async function loadTour(path) {
  if (!path) { setMessage("type the tour file's path first", true); return; }
  const { status, data } = await api("/api/load_tour", { tour_path: path });
  if (status !== 200) {
    showFileError(`Cannot load the tour ${path}:\n${data.error}`);
    setMessage(`tour not loaded: ${data.error}`, true);
    return;
  }
  showFileError("");
  edit(() => { S.tour = data.tour; S.selection = null; });
  S.tourPath = data.tour_path;
  S.tourDigest = data.tour_digest;
  S.warnings = S.warnings.concat(data.warnings);
  setMessage(`loaded tour ${data.tour_path} (${data.tour.goals.length} goals)`);
}

export function newMap(fields) {
  if (!confirmDiscard()) return;
  S.map = { ...defaultMap(), ...fields.map };
  S.tour = null;
  S.mapPath = fields.path || "";
  S.tourPath = "";
  S.mapDigest = null;
  S.tourDigest = null;
  S.soundIds = null;
  S.warnings = [];
  showFileError("");
  resetHistory();
  S.saved = ""; // a new map is unsaved until it is written
  fit();
  changed();
  setMessage(`new map ${S.map.id}: draw obstacles and cases, add tour goals, then Save`);
}

function dirname(path) {
  const i = path.lastIndexOf("/");
  return i < 0 ? "" : path.slice(0, i + 1);
}

export async function save(options = {}) {
  let mapPath = options.path || S.mapPath;
  if (!mapPath) {
    mapPath = window.prompt("Save the map as (path of the .xml file):", "maps/nuevo/map.xml");
    if (!mapPath) return false;
  }
  const samePath = mapPath === S.mapPath;
  let tourPath = S.tourPath;
  if (S.tour && (!tourPath || !samePath && options.path)) tourPath = dirname(mapPath) + "tour.xml";
  const body = {
    map_path: mapPath,
    map: S.map,
    map_digest: samePath ? S.mapDigest : null,
    tour_path: S.tour ? tourPath : null,
    tour: S.tour,
    tour_digest: S.tour && tourPath === S.tourPath ? S.tourDigest : null,
    sound_ids: S.soundIds,
    confirm_invalid: false,
    confirm_overwrite: false,
  };
  for (;;) {
    const { status, data } = await api("/api/save", body);
    if (status === 200) {
      S.mapPath = data.map_path;
      S.mapDigest = data.map_digest;
      if (data.tour_path) { S.tourPath = data.tour_path; S.tourDigest = data.tour_digest; }
      S.saved = snapshot();
      redraw();
      setMessage(`saved ${data.saved.join(" and ")}`);
      return true;
    }
    if (status === 422 && data.need === "confirm_invalid") {
      const list = data.issues.slice(0, 8).map((i) => `• ${i.message}`).join("\n");
      const more = data.issues.length > 8 ? `\n… and ${data.issues.length - 8} more` : "";
      if (!window.confirm(`${data.message}; the robot's map service will refuse it:\n${list}${more}\n\nSave anyway?`)) {
        setMessage("not saved: fix the problems listed on the right, or save anyway", true);
        return false;
      }
      body.confirm_invalid = true;
      continue;
    }
    if (status === 409 && data.need === "confirm_overwrite") {
      if (!window.confirm(`${data.message}.\n\nOverwrite it with the map in the editor? (Cancel keeps the file on disk as it is.)`)) {
        setMessage("not saved: the file on disk was left as it is", true);
        return false;
      }
      body.confirm_overwrite = true;
      continue;
    }
    setMessage(`not saved: ${data.error}`, true);
    return false;
  }
}

// ---- start ------------------------------------------------------------------------------

function init() {
  svg.addEventListener("pointerdown", onPointerDown);
  svg.addEventListener("pointermove", onPointerMove);
  svg.addEventListener("pointerup", onPointerUp);
  svg.addEventListener("pointercancel", onPointerUp);
  svg.addEventListener("wheel", onWheel, { passive: false });
  svg.addEventListener("pointerleave", () => { S.cursor = null; if (S.draft.length) render(svg, S, S.view); });
  window.addEventListener("keydown", onKey);
  window.addEventListener("keyup", (e) => { if (e.key === " ") spaceHeld = false; });
  window.addEventListener("resize", () => render(svg, S, S.view));
  window.addEventListener("beforeunload", (e) => { if (isDirty()) e.preventDefault(); });
  for (const b of document.querySelectorAll("[data-tool]")) b.addEventListener("click", () => setTool(b.dataset.tool));
  document.getElementById("undo").addEventListener("click", undo);
  document.getElementById("redo").addEventListener("click", redo);
  document.getElementById("save").addEventListener("click", () => save());
  document.getElementById("save-as").addEventListener("click", () => {
    const path = window.prompt("Save the map as (path of the .xml file):", S.mapPath || "maps/nuevo/map.xml");
    if (path) save({ path });
  });
  document.getElementById("open").addEventListener("click", () => openMap(document.getElementById("map-path").value.trim()));
  document.getElementById("map-path").addEventListener("keydown", (e) => { if (e.key === "Enter") openMap(e.target.value.trim()); });
  document.getElementById("zoom-in").addEventListener("click", () => zoomAt(1.25, svg.clientWidth / 2, svg.clientHeight / 2));
  document.getElementById("zoom-out").addEventListener("click", () => zoomAt(0.8, svg.clientWidth / 2, svg.clientHeight / 2));
  document.getElementById("zoom-fit").addEventListener("click", fit);
  document.getElementById("y-up").addEventListener("change", (e) => { S.view.yUp = e.target.checked; fit(); });
  bindPanels();
  setTool("select");
  S.saved = snapshot();
  fit();
  changed();
  api("/api/session").then(({ data }) => {
    S.session = data;
    if (data.map_path) {
      document.getElementById("map-path").value = data.map_path;
      openMap(data.map_path, data.tour_path, { quietIfMissing: true });
    }
  });
  window.guiaEditor = { S, worldToScreen: (p) => worldToScreen(S.view, p), isDirty };
}

init();
