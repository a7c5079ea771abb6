// The side panels: map attributes, the selected item, the tour list, problems,
// reachability and typed vertices. Inputs apply on "change" (one undo step each) and
// are never overwritten while the person is typing in them.

import { S, edit, redraw, isDirty, itemAt } from "./editor_state.js";
import { worldToScreen } from "./editor_draw.js";
import { setMessage } from "./editor_messages.js";
import { scheduleReach } from "./editor_checks.js";
import { centerOn } from "./editor_view.js";
import { deleteItem } from "./editor_tools.js";
import { loadTour, newMap } from "./editor_files.js";

const $ = (id) => document.getElementById(id);

function setValue(input, value) {
  if (document.activeElement !== input) input.value = value;
}

function fmt(v) {
  return Number.isInteger(v) ? String(v) : String(Math.round(v * 1000) / 1000);
}

function number(input) {
  const v = Number(input.value.trim());
  const ok = input.value.trim() !== "" && Number.isFinite(v);
  input.classList.toggle("bad", !ok);
  if (!ok) setMessage(`${input.id}: "${input.value}" is not a number`, true);
  return ok ? v : null;
}

// "x, y" per line (commas, spaces or semicolons between); errors name the line.
export function parsePoints(text) {
  const points = [];
  const lines = text.split("\n");
  for (let i = 0; i < lines.length; i++) {
    const line = lines[i].trim();
    if (!line) continue;
    const parts = line.split(/[\s,;]+/).filter(Boolean);
    const nums = parts.map(Number);
    if (parts.length !== 2 || !nums.every(Number.isFinite)) {
      return { error: `line ${i + 1}: "${line}" is not "x, y"` };
    }
    points.push(nums);
  }
  if (points.length < 3) return { error: `${points.length} vertices: a polygon needs at least 3` };
  return { points };
}

// ---- map attributes -------------------------------------------------------------------

const MAP_FIELDS = ["id", "ruta", "ancho", "alto", "pxcm", "pared"];

function renderMap() {
  const m = S.map;
  for (const f of MAP_FIELDS) setValue($(`map-${f}`), typeof m[f] === "number" ? fmt(m[f]) : m[f]);
  const u = m.pxcm * 100;
  $("map-size").textContent = u > 0
    ? `${(m.ancho / u).toFixed(2)} m × ${(m.alto / u).toFixed(2)} m, wall ${(m.pared / 100).toFixed(2)} m, ` +
      `${m.cases.length} cases (${m.cases.filter((c) => c.glass).length} glass), ` +
      `${m.obstacles.length} obstacles, ${m.beacons.length} beacons`
    : "pxcm must be > 0";
  setValue($("map-path"), S.mapPath);
}

// ---- selection --------------------------------------------------------------------------

let selectionKey = "";

function selectionItem() {
  return S.selection ? itemAt(S.selection) : null;
}

function polygonArea(points) {
  let a = 0;
  for (let i = 0; i < points.length; i++) {
    const [x0, y0] = points[i], [x1, y1] = points[(i + 1) % points.length];
    a += x0 * y1 - x1 * y0;
  }
  return Math.abs(a) / 2;
}

function field(label, id, attrs = {}) {
  const l = document.createElement("label");
  l.textContent = label + " ";
  const input = document.createElement("input");
  input.id = id;
  for (const [k, v] of Object.entries(attrs)) input.setAttribute(k, v);
  l.appendChild(input);
  return l;
}

function button(text, id, onClick) {
  const b = document.createElement("button");
  b.textContent = text;
  b.id = id;
  b.addEventListener("click", onClick);
  return b;
}

function datalist(id, values) {
  let list = document.getElementById(id);
  if (!list) {
    list = document.createElement("datalist");
    list.id = id;
    document.body.appendChild(list);
  }
  list.replaceChildren(...values.map((v) => Object.assign(document.createElement("option"), { value: v })));
}

function summaryAndComments(body) {
  const head = document.createElement("div");
  head.id = "sel-summary";
  body.appendChild(head);
  const notes = document.createElement("div");
  notes.id = "sel-comments";
  notes.className = "note comments";
  notes.title = "Comments from the file, kept with this item on save";
  body.appendChild(notes);
}

function buildPolygonPanel(body, sel) {
  summaryAndComments(body);
  const grid = document.createElement("div");
  grid.className = "grid2";
  const idField = field(sel.kind === "case" ? "case id" : "id (optional)", "sel-poly-id");
  grid.appendChild(idField);
  body.appendChild(grid);
  const idInput = idField.querySelector("input");
  idInput.addEventListener("change", () => {
    const v = idInput.value.trim();
    edit(() => { selectionItem().id = v; });
  });
  const glassLabel = document.createElement("label");
  glassLabel.title = 'vidrio="true": a glass case; the planners keep clear of it as of any obstacle, the range sensors see through it';
  const glass = Object.assign(document.createElement("input"), { type: "checkbox", id: "sel-glass" });
  glass.addEventListener("change", () => edit(() => { selectionItem().glass = glass.checked; }));
  glassLabel.append(glass, " glass (vidrio)");
  grid.appendChild(glassLabel);
  const ta = document.createElement("textarea");
  ta.id = "sel-points";
  ta.rows = 6;
  ta.title = "One vertex per line: x, y (map units)";
  body.appendChild(ta);
  const row = document.createElement("div");
  row.className = "row";
  row.append(
    button("Apply vertices", "sel-apply", () => {
      const parsed = parsePoints(ta.value);
      ta.classList.toggle("bad", !!parsed.error);
      if (parsed.error) return setMessage(`vertices not applied: ${parsed.error}`, true);
      edit(() => { selectionItem().points = parsed.points; });
      setMessage("vertices applied");
    }),
    button(sel.kind === "case" ? "Make obstacle" : "Make case", "sel-convert", () => {
      const s = S.selection;
      edit(() => {
        const item = selectionItem();
        if (s.kind === "case") {
          S.map.cases.splice(s.index, 1);
          S.map.obstacles.push({ id: "", points: item.points, comments: item.comments || [], glass: !!item.glass });
          S.selection = { kind: "obstacle", index: S.map.obstacles.length - 1 };
        } else {
          S.map.obstacles.splice(s.index, 1);
          S.map.cases.push({ id: item.id || `Vitrina${S.map.cases.length + 1}`, points: item.points, comments: item.comments || [], glass: !!item.glass });
          S.selection = { kind: "case", index: S.map.cases.length - 1 };
        }
      });
    }),
    button("Delete", "sel-delete", () => deleteItem(S.selection)),
  );
  body.appendChild(row);
}

const GOAL_FIELDS = [
  ["id", "text"], ["x", "number"], ["y", "number"], ["sonido", "text"], ["tipo", "text"],
  ["tiempo_accion", "number"], ["tiempo_salida", "number"],
];

function buildGoalPanel(body) {
  summaryAndComments(body);
  const grid = document.createElement("div");
  grid.className = "grid2";
  for (const [name, type] of GOAL_FIELDS) {
    const attrs = type === "number" ? { type: "number", step: "any" } : {};
    if (name === "id") attrs.list = "case-ids";
    if (name === "sonido") attrs.list = "sound-ids";
    if (name === "tipo") attrs.list = "goal-types";
    const label = { tiempo_accion: "tiempo_accion (s)", tiempo_salida: "tiempo_salida (s)" }[name] || name;
    const f = field(label, `sel-goal-${name}`, attrs);
    const input = f.querySelector("input");
    input.addEventListener("change", () => {
      const value = type === "number" ? number(input) : input.value.trim();
      if (value === null) return;
      edit(() => { selectionItem()[name] = value; });
    });
    grid.appendChild(f);
  }
  body.appendChild(grid);
  const row = document.createElement("div");
  row.className = "row";
  row.append(
    button("↑ earlier", "sel-goal-up", () => moveGoal(S.selection.index, -1)),
    button("↓ later", "sel-goal-down", () => moveGoal(S.selection.index, +1)),
    button("Delete", "sel-delete", () => deleteItem(S.selection)),
  );
  body.appendChild(row);
}

const BEACON_FIELDS = [["id", "text"], ["x", "number"], ["y", "number"]];

function buildBeaconPanel(body) {
  summaryAndComments(body);
  const grid = document.createElement("div");
  grid.className = "grid2";
  for (const [name, type] of BEACON_FIELDS) {
    const f = field(name, `sel-beacon-${name}`, type === "number" ? { type: "number", step: "any" } : {});
    const input = f.querySelector("input");
    input.addEventListener("change", () => {
      const value = type === "number" ? number(input) : input.value.trim();
      if (value === null) return;
      edit(() => { selectionItem()[name] = value; });
    });
    grid.appendChild(f);
  }
  body.appendChild(grid);
  const row = document.createElement("div");
  row.className = "row";
  row.append(button("Delete", "sel-delete", () => deleteItem(S.selection)));
  body.appendChild(row);
}

function renderSelection() {
  const body = $("selection-body");
  const sel = S.selection;
  const item = selectionItem();
  const key = sel && item ? `${sel.kind}:${sel.index}` : "";
  if (key !== selectionKey) {
    selectionKey = key;
    body.replaceChildren();
    body.className = key ? "" : "note";
    if (!key) body.textContent = "Nothing selected. Click an obstacle, case, goal or beacon.";
    else if (sel.kind === "goal") buildGoalPanel(body);
    else if (sel.kind === "beacon") buildBeaconPanel(body);
    else buildPolygonPanel(body, sel);
  }
  if (!key) return;
  const comments = (item.comments || []).map((c) => c.trim()).filter(Boolean);
  $("sel-comments").textContent = comments.length ? `“${comments.join(" / ")}”` : "";
  const u = S.map.pxcm * 100;
  if (sel.kind === "goal") {
    $("sel-summary").textContent = `Tour goal ${sel.index + 1} of ${S.tour.goals.length}` +
      (u > 0 ? ` at (${(item.x / u).toFixed(2)} m, ${(item.y / u).toFixed(2)} m)` : "");
    for (const [name, type] of GOAL_FIELDS) setValue($(`sel-goal-${name}`), type === "number" ? fmt(item[name]) : item[name]);
  } else if (sel.kind === "beacon") {
    $("sel-summary").textContent = `Beacon ${sel.index + 1} of ${S.map.beacons.length}` +
      (u > 0 ? ` at (${(item.x / u).toFixed(2)} m, ${(item.y / u).toFixed(2)} m)` : "");
    for (const [name, type] of BEACON_FIELDS) setValue($(`sel-beacon-${name}`), type === "number" ? fmt(item[name]) : item[name]);
  } else {
    const what = sel.kind === "case" ? `Case '${item.id}'` : `Obstacle ${sel.index + 1}${item.id ? ` '${item.id}'` : ""}`;
    const area = u > 0 ? `, ${(polygonArea(item.points) / (u * u)).toFixed(2)} m²` : "";
    $("sel-summary").textContent = `${what}: ${item.points.length} vertices${area}`;
    setValue($("sel-poly-id"), item.id || "");
    $("sel-glass").checked = !!item.glass;
    setValue($("sel-points"), item.points.map((p) => `${fmt(p[0])}, ${fmt(p[1])}`).join("\n"));
  }
}

// ---- tour ------------------------------------------------------------------------------

function moveGoal(index, delta) {
  const j = index + delta;
  if (!S.tour || j < 0 || j >= S.tour.goals.length) return;
  edit(() => {
    const goals = S.tour.goals;
    [goals[index], goals[j]] = [goals[j], goals[index]];
    S.selection = { kind: "goal", index: j };
  });
}

function renderTour() {
  const goals = S.tour ? S.tour.goals : [];
  setValue($("tour-id"), S.tour ? S.tour.id : "");
  setValue($("tour-path"), S.tourPath);
  $("tour-count").textContent = S.tour ? `${goals.length} goals` : "(none: add goals with the Goal tool)";
  const bad = new Set(S.issues.filter((i) => i.kind === "goal" && i.level === "error").map((i) => i.index));
  const list = $("tour-list");
  list.replaceChildren();
  goals.forEach((g, i) => {
    const li = document.createElement("li");
    li.dataset.index = String(i);
    if (S.selection && S.selection.kind === "goal" && S.selection.index === i) li.classList.add("selected");
    if (bad.has(i)) li.classList.add("bad");
    const num = Object.assign(document.createElement("span"), { className: "num", textContent: `${i + 1}.` });
    const name = Object.assign(document.createElement("span"), { className: "name", textContent: g.id });
    const snd = Object.assign(document.createElement("span"), {
      className: "snd", textContent: `${g.sonido || "—"} ${fmt(g.tiempo_accion)}/${fmt(g.tiempo_salida)} s`,
    });
    const up = Object.assign(document.createElement("button"), { textContent: "↑", title: "earlier" });
    const down = Object.assign(document.createElement("button"), { textContent: "↓", title: "later" });
    const del = Object.assign(document.createElement("button"), { textContent: "✕", title: "remove from the tour" });
    up.addEventListener("click", (e) => { e.stopPropagation(); moveGoal(i, -1); });
    down.addEventListener("click", (e) => { e.stopPropagation(); moveGoal(i, +1); });
    del.addEventListener("click", (e) => { e.stopPropagation(); deleteItem({ kind: "goal", index: i }); });
    li.append(num, name, snd, up, down, del);
    li.addEventListener("click", () => { S.selection = { kind: "goal", index: i }; redraw(); });
    list.appendChild(li);
  });
  datalist("case-ids", S.map.cases.map((c) => c.id));
  datalist("sound-ids", S.soundIds || []);
  datalist("goal-types", ["paso", "vitrina"]);
}

// ---- problems, reachability, warnings ---------------------------------------------------------

function renderIssues() {
  const list = $("issues");
  list.replaceChildren();
  const errors = S.issues.filter((i) => i.level === "error").length;
  const warnings = S.issues.length - errors;
  $("issue-count").textContent = S.issues.length ? `${errors} errors, ${warnings} warnings` : "";
  if (!S.issues.length) {
    list.appendChild(Object.assign(document.createElement("li"), { className: "ok", textContent: "No problems found." }));
  }
  for (const issue of S.issues) {
    const li = Object.assign(document.createElement("li"), { className: issue.level, textContent: issue.message });
    li.dataset.code = issue.code;
    if (issue.kind !== "map") {
      li.addEventListener("click", () => {
        S.selection = { kind: issue.kind, index: issue.index };
        if (issue.marks.length) {
          // Bring the place into view only when it is off the canvas.
          const [sx, sy] = worldToScreen(S.view, issue.marks[0]);
          const svg = $("canvas");
          if (sx < 0 || sy < 0 || sx > svg.clientWidth || sy > svg.clientHeight) centerOn(issue.marks[0]);
        }
        redraw();
      });
    }
    list.appendChild(li);
  }
  $("reach-status").textContent = S.reachMessage;
  $("warnings").replaceChildren(...S.warnings.map((w) => Object.assign(document.createElement("li"), { textContent: w })));
  $("warning-count").textContent = S.warnings.length ? `(${S.warnings.length})` : "(none)";
}

export function renderPanels() {
  renderMap();
  renderSelection();
  renderTour();
  renderIssues();
  $("undo").disabled = !S.undo.length;
  $("redo").disabled = !S.redo.length;
  const dirty = isDirty();
  $("dirty").textContent = dirty ? "● unsaved changes" : "saved";
  document.title = `${dirty ? "● " : ""}${S.mapPath || S.map.id} · guia map editor`;
}

// ---- wiring ------------------------------------------------------------------------------

export function bindPanels() {
  for (const f of MAP_FIELDS) {
    const input = $(`map-${f}`);
    input.addEventListener("change", () => {
      const value = f === "id" || f === "ruta" ? input.value : number(input);
      if (value === null) return;
      input.classList.remove("bad");
      edit(() => { S.map[f] = value; });
    });
  }
  $("tour-id").addEventListener("change", (e) => {
    const id = e.target.value.trim();
    edit(() => { if (!S.tour) S.tour = { id, goals: [] }; else S.tour.id = id; });
  });
  $("tour-path").addEventListener("change", (e) => { S.tourPath = e.target.value.trim(); S.tourDigest = null; });
  $("tour-load").addEventListener("click", () => loadTour($("tour-path").value.trim()));
  for (const id of ["reach-radius", "reach-safety", "reach-replan", "reach-min-safety"]) $(id).addEventListener("change", () => scheduleReach(true));
  $("reach-auto").addEventListener("change", () => scheduleReach());
  $("reach-now").addEventListener("click", () => scheduleReach(true));
  const typed = (kind) => {
    const parsed = parsePoints($("typed-points").value);
    $("typed-points").classList.toggle("bad", !!parsed.error);
    if (parsed.error) return setMessage(`not added: ${parsed.error}`, true);
    edit(() => {
      if (kind === "case") {
        S.map.cases.push({ id: $("typed-case-id").value.trim() || `Vitrina${S.map.cases.length + 1}`, points: parsed.points });
        S.selection = { kind, index: S.map.cases.length - 1 };
      } else {
        S.map.obstacles.push({ id: "", points: parsed.points });
        S.selection = { kind, index: S.map.obstacles.length - 1 };
      }
    });
    $("typed-points").value = "";
    setMessage(`${kind} added from typed vertices`);
  };
  $("typed-obstacle").addEventListener("click", () => typed("obstacle"));
  $("typed-case").addEventListener("click", () => typed("case"));
  // New map dialog.
  const dialog = $("new-dialog");
  const size = () => {
    const u = Number($("new-pxcm").value) * 100;
    $("new-size").textContent = u > 0
      ? `${(Number($("new-ancho").value) / u).toFixed(2)} m × ${(Number($("new-alto").value) / u).toFixed(2)} m`
      : "pxcm must be > 0";
  };
  for (const id of ["new-ancho", "new-alto", "new-pxcm"]) $(id).addEventListener("input", size);
  $("new").addEventListener("click", () => { size(); dialog.showModal(); });
  $("new-create").addEventListener("click", (e) => {
    const nums = ["ancho", "alto", "pxcm", "pared"].map((f) => [f, number($(`new-${f}`))]);
    if (nums.some(([, v]) => v === null || v < 0) || nums.slice(0, 3).some(([, v]) => v <= 0)) {
      e.preventDefault();
      setMessage("new map: ancho, alto and pxcm must be numbers > 0, pared >= 0", true);
      return;
    }
    newMap({ path: $("new-path").value.trim(), map: { id: $("new-id").value.trim() || "mapa", ruta: $("new-ruta").value, ...Object.fromEntries(nums) } });
  });
}
