// The view and what is under the pointer: fit, zoom and pan, snapping a point to a
// vertex or the grid, and hit tests of goals, polygons, vertices and edges.

import { S, isPointKind, itemAt, redraw } from "./editor_state.js";
import { screenToWorld, worldToScreen } from "./editor_draw.js";

export const HIT_PX = 8;

const svg = document.getElementById("canvas");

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

export function localPoint(event) {
  const rect = svg.getBoundingClientRect();
  return [event.clientX - rect.left, event.clientY - rect.top];
}

// Snap to an existing vertex within a few pixels, else to the grid (Alt: no snap).
// `moving` is the polygon being dragged (its own vertices are not snap targets) and,
// for a vertex drag, which vertex.
export function snapped(event, screen, moving = null) {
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

export function hit(screen) {
  if (S.tour) {
    for (let i = S.tour.goals.length - 1; i >= 0; i--) {
      const g = S.tour.goals[i];
      const [sx, sy] = worldToScreen(S.view, [g.x, g.y]);
      if (Math.hypot(sx - screen[0], sy - screen[1]) <= HIT_PX) return { kind: "goal", index: i };
    }
  }
  for (let i = S.map.beacons.length - 1; i >= 0; i--) {
    const b = S.map.beacons[i];
    const [sx, sy] = worldToScreen(S.view, [b.x, b.y]);
    if (Math.hypot(sx - screen[0], sy - screen[1]) <= HIT_PX) return { kind: "beacon", index: i };
  }
  const world = screenToWorld(S.view, screen);
  for (let i = S.map.cases.length - 1; i >= 0; i--) if (inside(world, S.map.cases[i].points)) return { kind: "case", index: i };
  for (let i = S.map.obstacles.length - 1; i >= 0; i--) if (inside(world, S.map.obstacles[i].points)) return { kind: "obstacle", index: i };
  return null;
}

export function hitVertex(screen) {
  const sel = S.selection;
  if (!sel || isPointKind(sel.kind)) return null;
  const poly = itemAt(sel);
  if (!poly) return null;
  for (let i = 0; i < poly.points.length; i++) {
    const [sx, sy] = worldToScreen(S.view, poly.points[i]);
    if (Math.abs(sx - screen[0]) <= HIT_PX && Math.abs(sy - screen[1]) <= HIT_PX) return i;
  }
  return null;
}
// Distance in pixels from screen point p to the segment a-b (screen coordinates).
function segmentDistance(p, a, b) {
  const dx = b[0] - a[0], dy = b[1] - a[1];
  const len2 = dx * dx + dy * dy;
  const t = len2 ? Math.max(0, Math.min(1, ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2)) : 0;
  return Math.hypot(p[0] - a[0] - t * dx, p[1] - a[1] - t * dy);
}

// Index of the selected polygon's edge within a few pixels of `screen`, or null.
export function nearSelectedEdge(screen) {
  const sel = S.selection;
  if (!sel || isPointKind(sel.kind)) return null;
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

