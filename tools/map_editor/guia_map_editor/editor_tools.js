// The mouse tools on the canvas (select and move, insert an obstacle or a case, add a
// goal, delete) and the tool buttons' hints. Each finished gesture is one undo step.

import { S, edit, commit, isPointKind, itemAt, redraw, redrawCanvas, snapshot } from "./editor_state.js";
import { screenToWorld, worldToScreen } from "./editor_draw.js";
import { setMessage } from "./editor_messages.js";
import { HIT_PX, hit, hitVertex, localPoint, nearSelectedEdge, snapped, zoomAt } from "./editor_view.js";

const svg = document.getElementById("canvas");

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

function nextBeaconId() {
  const ids = new Set(S.map.beacons.map((b) => b.id));
  let n = S.map.beacons.length + 1;
  while (ids.has(`b${n}`)) n++;
  return `b${n}`;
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
    else if (sel.kind === "beacon") S.map.beacons.splice(sel.index, 1);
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

export function addBeacon(p) {
  edit(() => {
    S.map.beacons.push({ id: nextBeaconId(), x: p[0], y: p[1], comments: [] });
    S.selection = { kind: "beacon", index: S.map.beacons.length - 1 };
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
  if (tool === "beacon") return addBeacon(snapped(event, screen));
  let target = hit(screen);
  // A click just outside the selected polygon, on its outline, keeps it selected (to
  // double-click its edges).
  if (!target && tool === "select" && nearSelectedEdge(screen) !== null) target = S.selection;
  if (tool === "delete") {
    if (target) deleteItem(target);
    else setMessage("nothing there to delete: click inside an obstacle or case, or on a goal or beacon");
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
  const point = isPointKind(target.kind);
  const orig = point ? [[item.x, item.y]] : item.points.map((p) => [p[0], p[1]]);
  drag = { mode: point ? "point" : "move", start: screen, world, orig, before: snapshot(), moved: false };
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
      redrawCanvas();
    }
    return;
  }
  if (drag.mode === "pan") {
    S.view.ox = drag.ox + screen[0] - drag.start[0];
    S.view.oy = drag.oy + screen[1] - drag.start[1];
    redrawCanvas();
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
    if (drag.mode === "point") { item.x = drag.orig[0][0] + dx; item.y = drag.orig[0][1] + dy; }
    else item.points = drag.orig.map((q) => [q[0] + dx, q[1] + dy]);
  }
  redrawCanvas();
}

function onPointerUp() {
  if (drag && drag.before) commit(drag.before);
  drag = null;
}

function onWheel(event) {
  event.preventDefault();
  const [sx, sy] = localPoint(event);
  zoomAt(event.deltaY < 0 ? 1.15 : 1 / 1.15, sx, sy);
}

// Select tool: double-click a vertex of the selected polygon to remove it, an edge to add one.
function onDoubleClick(event, screen) {
  if ((S.tool === "obstacle" || S.tool === "case") && S.draft.length >= 3) return finishDraft();
  if (S.tool !== "select" || !S.selection || isPointKind(S.selection.kind)) return;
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

// ---- tool buttons ----------------------------------------------------------------------------

export function setTool(tool) {
  if (S.draft.length && tool !== S.tool) cancelDraft();
  S.tool = tool;
  for (const b of document.querySelectorAll("[data-tool]")) b.classList.toggle("active", b.dataset.tool === tool);
  const hints = {
    select: "Click to select, drag to move; drag a white square to move a vertex, double-click it to remove it, double-click an edge to add one; drag empty space to pan; wheel zooms.",
    obstacle: "Click the vertices; click the first (yellow) one, double-click or Enter to finish; Backspace removes the last, Esc cancels.",
    case: "Click the vertices of the exhibit case; click the first one, double-click or Enter to finish. Set its id on the right.",
    goal: "Click where the robot should stop; goals are visited in list order.",
    beacon: "Click where a range beacon hangs (on a wall, outside every obstacle); set its id on the right.",
    delete: "Click inside an obstacle or case, or on a goal or beacon, to delete it.",
  };
  document.getElementById("hint").textContent = hints[tool];
}

let spaceHeld = false;

// Space held down: a left drag pans (the page's keyboard handler says when).
export function setSpaceHeld(held) {
  spaceHeld = held;
}

export function bindCanvas() {
  svg.addEventListener("pointerdown", onPointerDown);
  svg.addEventListener("pointermove", onPointerMove);
  svg.addEventListener("pointerup", onPointerUp);
  svg.addEventListener("pointercancel", onPointerUp);
  svg.addEventListener("wheel", onWheel, { passive: false });
  svg.addEventListener("pointerleave", () => { S.cursor = null; if (S.draft.length) redrawCanvas(); });
}
