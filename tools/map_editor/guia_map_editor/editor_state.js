// The editor's state: the document (map and tour), the view, undo and redo, and the
// server's API. It imports no other editor module: the page (editor.js) tells it how
// to draw (setViews) and what to do after each change (onChanged).

const TOKEN = document.querySelector('meta[name="guia-token"]').content;
const UNDO_LIMIT = 300;

export const S = {
  map: defaultMap(),
  tour: null,
  mapPath: "",
  tourPath: "",
  mapDigest: null,
  tourDigest: null,
  soundIds: null,
  warnings: [],
  selection: null, // {kind: "case" | "obstacle" | "goal" | "beacon", index}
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
  return { id: "mapa", ruta: "", ancho: 8000, alto: 5000, pxcm: 10, pared: 20, doctype: null, comments: [], cases: [], obstacles: [], beacons: [] };
}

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

// ---- drawing and change hooks (set by the page) ---------------------------------------------

const views = { canvas: () => {}, panels: () => {} };
const changeHooks = [];

// `canvas()` draws the map, `panels()` the side panels.
export function setViews({ canvas, panels }) {
  views.canvas = canvas;
  views.panels = panels;
}

// `fn()` runs after every change of the document, once it is redrawn.
export function onChanged(fn) {
  changeHooks.push(fn);
}

export function redraw() {
  views.canvas();
  views.panels();
}

// Only the canvas (while dragging or pointing: the panels stay as they are).
export function redrawCanvas() {
  views.canvas();
}

export function redrawPanels() {
  views.panels();
}

export function changed() {
  redraw();
  for (const fn of changeHooks) fn();
}

// ---- document, undo and redo --------------------------------------------------------------

export function snapshot() {
  return JSON.stringify({ map: S.map, tour: S.tour });
}

function restore(text) {
  const value = JSON.parse(text);
  S.map = value.map;
  S.tour = value.tour;
  const sel = S.selection;
  if (sel && !itemAt(sel)) S.selection = null;
}

// Goals and beacons are points (x, y); cases and obstacles are polygons.
export function isPointKind(kind) {
  return kind === "goal" || kind === "beacon";
}

export function itemAt(sel) {
  if (sel.kind === "goal") return S.tour && S.tour.goals[sel.index];
  if (sel.kind === "beacon") return S.map.beacons[sel.index];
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

// Record a step made in place (a drag) from the snapshot taken before it.
export function commit(before) {
  if (before === snapshot()) return;
  S.undo.push(before);
  S.redo = [];
  changed();
}

// Undo one step; false when there is none.
export function undo() {
  if (!S.undo.length) return false;
  S.redo.push(snapshot());
  restore(S.undo.pop());
  changed();
  return true;
}

export function redo() {
  if (!S.redo.length) return false;
  S.undo.push(snapshot());
  restore(S.redo.pop());
  changed();
  return true;
}

export function isDirty() {
  return snapshot() !== S.saved;
}

// A document just loaded or created: no history, nothing selected or being drawn.
export function resetHistory() {
  S.undo = [];
  S.redo = [];
  S.selection = null;
  S.draft = [];
  S.reach = null;
  S.saved = snapshot();
}
