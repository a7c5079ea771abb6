// The map editor page: wires the modules together, the keyboard and the toolbar.
// The state and undo are in editor_state.js, drawing in editor_draw.js, the view and
// hit tests in editor_view.js, the mouse tools in editor_tools.js, the live checks in
// editor_checks.js, files in editor_files.js and the side panels in editor_panels.js;
// the server (guia_map_editor/server.py) reads, checks and writes the files.

import { S, api, changed, isDirty, onChanged, redo as redoStep, redraw, setViews, snapshot, undo as undoStep } from "./editor_state.js";
import { render, worldToScreen } from "./editor_draw.js";
import { setMessage } from "./editor_messages.js";
import { scheduleReach, scheduleValidate } from "./editor_checks.js";
import { fit, zoomAt } from "./editor_view.js";
import { bindCanvas, cancelDraft, deleteItem, finishDraft, setSpaceHeld, setTool } from "./editor_tools.js";
import { openMap, save } from "./editor_files.js";
import { bindPanels, renderPanels } from "./editor_panels.js";

const svg = document.getElementById("canvas");

function undo() {
  if (undoStep()) setMessage("undone");
}

function redo() {
  if (redoStep()) setMessage("redone");
}

// ---- keys -------------------------------------------------------------------------------

function onKey(event) {
  const typing = ["INPUT", "TEXTAREA"].includes(document.activeElement.tagName);
  const mod = event.ctrlKey || event.metaKey;
  if (mod && event.key.toLowerCase() === "s") { event.preventDefault(); save(); return; }
  if (typing) return;
  if (mod && event.key.toLowerCase() === "z") { event.preventDefault(); event.shiftKey ? redo() : undo(); return; }
  if (mod && event.key.toLowerCase() === "y") { event.preventDefault(); redo(); return; }
  if (mod) return;
  if (event.key === " ") { setSpaceHeld(true); event.preventDefault(); return; }
  if (event.key === "Escape") { if (S.draft.length) cancelDraft(); else { S.selection = null; redraw(); } return; }
  if (event.key === "Enter" && S.draft.length) { finishDraft(); return; }
  if (event.key === "Backspace" && S.draft.length) { S.draft.pop(); redraw(); return; }
  if ((event.key === "Delete" || event.key === "Backspace") && S.selection) { deleteItem(S.selection); return; }
  const tools = { v: "select", o: "obstacle", c: "case", g: "goal", b: "beacon", d: "delete" };
  if (tools[event.key]) { setTool(tools[event.key]); return; }
  if (event.key === "f") fit();
  if (event.key === "+" || event.key === "=") zoomAt(1.25, svg.clientWidth / 2, svg.clientHeight / 2);
  if (event.key === "-") zoomAt(0.8, svg.clientWidth / 2, svg.clientHeight / 2);
}

// ---- start ------------------------------------------------------------------------------

function init() {
  setViews({ canvas: () => render(svg, S, S.view), panels: renderPanels });
  onChanged(() => { scheduleValidate(); scheduleReach(); });
  bindCanvas();
  window.addEventListener("keydown", onKey);
  window.addEventListener("keyup", (e) => { if (e.key === " ") setSpaceHeld(false); });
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
