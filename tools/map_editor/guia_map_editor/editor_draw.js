// Drawing the map on the SVG canvas. Everything is redrawn from the state on each change:
// maps are tens to a few thousand polygons, far below what makes that slow.

const SVG_NS = "http://www.w3.org/2000/svg";

export function el(tag, attrs, parent) {
  const node = document.createElementNS(SVG_NS, tag);
  for (const [k, v] of Object.entries(attrs || {})) node.setAttribute(k, v);
  if (parent) parent.appendChild(node);
  return node;
}

// The view: screen = origin + world * scale, with y flipped when yUp.
export function worldToScreen(view, p) {
  return [view.ox + p[0] * view.scale, view.yUp ? view.oy - p[1] * view.scale : view.oy + p[1] * view.scale];
}

export function screenToWorld(view, s) {
  return [(s[0] - view.ox) / view.scale, view.yUp ? (view.oy - s[1]) / view.scale : (s[1] - view.oy) / view.scale];
}

function pointsAttr(view, points) {
  return points.map((p) => worldToScreen(view, p).map((v) => v.toFixed(1)).join(",")).join(" ");
}

function centroid(points) {
  let a = 0, cx = 0, cy = 0;
  for (let i = 0; i < points.length; i++) {
    const [x0, y0] = points[i];
    const [x1, y1] = points[(i + 1) % points.length];
    const f = x0 * y1 - x1 * y0;
    a += f; cx += (x0 + x1) * f; cy += (y0 + y1) * f;
  }
  if (Math.abs(a) < 1e-9) {
    const n = points.length || 1;
    return [points.reduce((s, p) => s + p[0], 0) / n, points.reduce((s, p) => s + p[1], 0) / n];
  }
  return [cx / (3 * a), cy / (3 * a)];
}

// A "nice" length (1, 2 or 5 times a power of ten) close to `target`.
export function niceStep(target) {
  const p = Math.pow(10, Math.floor(Math.log10(target)));
  for (const m of [1, 2, 5, 10]) if (m * p >= target) return m * p;
  return 10 * p;
}

function drawFloor(svg, S, view) {
  const m = S.map;
  const [x0, y0] = worldToScreen(view, [0, 0]);
  const [x1, y1] = worldToScreen(view, [m.ancho, m.alto]);
  const left = Math.min(x0, x1), top = Math.min(y0, y1);
  const w = Math.abs(x1 - x0), h = Math.abs(y1 - y0);
  el("rect", { x: left, y: top, width: w, height: h, class: "floor" }, svg);
  // A light grid every metre (or every 10 m when zoomed far out).
  const unitsPerM = m.pxcm * 100;
  if (unitsPerM > 0) {
    let step = unitsPerM;
    while (step * view.scale < 12) step *= 10;
    const g = el("g", {}, svg);
    for (let x = step; x < m.ancho; x += step) {
      const [sx] = worldToScreen(view, [x, 0]);
      el("line", { x1: sx, y1: top, x2: sx, y2: top + h, class: "gridline" }, g);
    }
    for (let y = step; y < m.alto; y += step) {
      const [, sy] = worldToScreen(view, [0, y]);
      el("line", { x1: left, y1: sy, x2: left + w, y2: sy, class: "gridline" }, g);
    }
  }
  const wallPx = m.pared * m.pxcm * view.scale;
  if (wallPx > 0 && 2 * wallPx < Math.min(w, h)) {
    const outer = `M${left},${top}h${w}v${h}h${-w}z`;
    const inner = `M${left + wallPx},${top + wallPx}v${h - 2 * wallPx}h${w - 2 * wallPx}v${-(h - 2 * wallPx)}z`;
    el("path", { d: outer + inner, class: "wall" }, svg);
  }
  el("rect", { x: left, y: top, width: w, height: h, class: "floor", "fill-opacity": 0 }, svg);
  // Origin and axis hint.
  const [ox, oy] = worldToScreen(view, [0, 0]);
  const t = el("text", { x: ox + 3, y: view.yUp ? oy + 12 : oy - 4, class: "axis-text" }, svg);
  t.textContent = view.yUp ? "0,0  (x →, y ↑)" : "0,0  (x →, y ↓)";
}

function drawScaleBar(svg, S, view, height) {
  const unitsPerM = S.map.pxcm * 100;
  if (!(unitsPerM > 0)) return;
  const metres = niceStep(80 / (view.scale * unitsPerM));
  const px = metres * unitsPerM * view.scale;
  const x = 12, y = height - 14;
  el("line", { x1: x, y1: y, x2: x + px, y2: y, class: "scalebar" }, svg);
  el("line", { x1: x, y1: y - 4, x2: x, y2: y + 4, class: "scalebar" }, svg);
  el("line", { x1: x + px, y1: y - 4, x2: x + px, y2: y + 4, class: "scalebar" }, svg);
  const t = el("text", { x: x + px + 6, y: y + 4, class: "scalebar-text" }, svg);
  t.textContent = metres >= 1 ? `${metres} m` : `${Math.round(metres * 100)} cm`;
}

function drawPolygon(svg, S, view, kind, index, item, bad) {
  const points = item.points;
  const selected = S.selection && S.selection.kind === kind && S.selection.index === index;
  const cls = [kind, item.glass ? "glass" : "", bad ? "invalid" : "", selected ? "selected-shape" : ""]
    .filter(Boolean).join(" ");
  const shape = points.length >= 3
    ? el("polygon", { points: pointsAttr(view, points), class: cls }, svg)
    : el("polyline", { points: pointsAttr(view, points), class: cls, fill: "none" }, svg);
  shape.dataset.kind = kind;
  shape.dataset.index = String(index);
  return shape;
}

function drawTour(svg, S, view, badGoals) {
  const goals = S.tour ? S.tour.goals : [];
  if (!goals.length) return;
  const legs = (S.reach && S.reach.legs) || [];
  const drawn = new Set();
  for (const leg of legs) {
    if (leg.from === leg.to || leg.to >= goals.length) continue;
    drawn.add(leg.to);
    if (leg.status === "ok" && leg.path.length >= 2) {
      el("polyline", { points: pointsAttr(view, leg.path), class: "path-ok" }, svg);
    } else if (leg.status !== "ok") {
      const a = goals[leg.from], b = goals[leg.to];
      el("polyline", { points: pointsAttr(view, [[a.x, a.y], [b.x, b.y]]), class: "path-bad" }, svg);
    }
  }
  for (let i = 1; i < goals.length; i++) {
    if (drawn.has(i)) continue;
    const a = goals[i - 1], b = goals[i];
    el("polyline", { points: pointsAttr(view, [[a.x, a.y], [b.x, b.y]]), class: "tour-line" }, svg);
  }
  const radiusUnits = S.robotRadiusM * S.map.pxcm * 100;
  // Goals at one place (a tour that comes back) share one label: "1 izquierda · 3 vuelta".
  const labels = new Map();
  goals.forEach((g, i) => {
    const key = `${g.x},${g.y}`;
    if (!labels.has(key)) labels.set(key, []);
    labels.get(key).push(`${i + 1} ${g.id}`);
  });
  goals.forEach((g, i) => {
    const [sx, sy] = worldToScreen(view, [g.x, g.y]);
    const rpx = radiusUnits * view.scale;
    if (rpx > 4) el("circle", { cx: sx, cy: sy, r: rpx, class: "robot-disc" }, svg);
    const selected = S.selection && S.selection.kind === "goal" && S.selection.index === i;
    const c = el("circle", { cx: sx, cy: sy, r: 6, class: `goal${badGoals.has(i) ? " bad" : ""}${selected ? " selected" : ""}` }, svg);
    c.dataset.kind = "goal";
    c.dataset.index = String(i);
    const text = labels.get(`${g.x},${g.y}`);
    if (!text) return;
    labels.delete(`${g.x},${g.y}`);
    const t = el("text", { x: sx + 9, y: sy - 7, class: "goal-label" }, svg);
    t.textContent = text.join(" · ");
  });
}

// Range beacons: a diamond with the id beside it.
function drawBeacons(svg, S, view, badBeacons) {
  S.map.beacons.forEach((b, i) => {
    const [sx, sy] = worldToScreen(view, [b.x, b.y]);
    const selected = S.selection && S.selection.kind === "beacon" && S.selection.index === i;
    const d = 7;
    const shape = el("polygon", {
      points: `${sx},${sy - d} ${sx + d},${sy} ${sx},${sy + d} ${sx - d},${sy}`,
      class: `beacon${badBeacons.has(i) ? " bad" : ""}${selected ? " selected" : ""}`,
    }, svg);
    shape.dataset.kind = "beacon";
    shape.dataset.index = String(i);
    const t = el("text", { x: sx + 9, y: sy + 4, class: "beacon-label" }, svg);
    t.textContent = b.id;
  });
}

function drawHandles(svg, S, view) {
  const sel = S.selection;
  if (!sel || sel.kind === "goal" || sel.kind === "beacon") return;
  const list = sel.kind === "case" ? S.map.cases : S.map.obstacles;
  const poly = list[sel.index];
  if (!poly) return;
  poly.points.forEach((p, i) => {
    const [sx, sy] = worldToScreen(view, p);
    el("rect", { x: sx - 4, y: sy - 4, width: 8, height: 8, class: "handle" }, svg).dataset.vertex = String(i);
  });
}

function drawDraft(svg, S, view) {
  if (!S.draft.length) return;
  const pts = S.cursor ? [...S.draft, S.cursor] : S.draft;
  el("polygon", { points: pointsAttr(view, pts), class: "draft" }, svg);
  S.draft.forEach((p, i) => {
    const [sx, sy] = worldToScreen(view, p);
    el("rect", { x: sx - 4, y: sy - 4, width: 8, height: 8, class: i === 0 ? "handle first" : "handle" }, svg);
  });
}

function drawMarks(svg, S, view) {
  for (const issue of S.issues) {
    if (issue.level !== "error") continue;
    for (const p of issue.marks) {
      const [sx, sy] = worldToScreen(view, p);
      el("circle", { cx: sx, cy: sy, r: 9, class: "mark" }, svg);
    }
  }
}

export function render(svg, S, view) {
  while (svg.firstChild) svg.removeChild(svg.firstChild);
  const rect = svg.getBoundingClientRect();
  const badPolys = new Set();
  const badGoals = new Set();
  const badBeacons = new Set();
  for (const issue of S.issues) {
    if (issue.level !== "error") continue;
    if (issue.kind === "goal") badGoals.add(issue.index);
    else if (issue.kind === "beacon") badBeacons.add(issue.index);
    else if (issue.kind !== "map") badPolys.add(`${issue.kind}:${issue.index}`);
  }
  drawFloor(svg, S, view);
  S.map.obstacles.forEach((o, i) => drawPolygon(svg, S, view, "obstacle", i, o, badPolys.has(`obstacle:${i}`)));
  S.map.cases.forEach((c, i) => drawPolygon(svg, S, view, "case", i, c, badPolys.has(`case:${i}`)));
  S.map.cases.forEach((c) => {
    if (!c.points.length) return;
    const [sx, sy] = worldToScreen(view, centroid(c.points));
    const t = el("text", { x: sx, y: sy + 4, class: "label", "text-anchor": "middle" }, svg);
    t.textContent = c.id;
  });
  drawBeacons(svg, S, view, badBeacons);
  drawTour(svg, S, view, badGoals);
  drawMarks(svg, S, view);
  drawHandles(svg, S, view);
  drawDraft(svg, S, view);
  drawScaleBar(svg, S, view, rect.height);
}
