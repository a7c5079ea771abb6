"""The page in headless Chromium (Debian's, driven by Playwright): the person's view of the editor.

Create a map by clicks, add a case and a goal, save, reload and read the XML back; an
invalid polygon is flagged and saving it asks first; undo and redo; a file changed on
disk is not overwritten silently; a broken file shows its line.
"""

from __future__ import annotations

import os
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from guia_map_editor.planner import Reachability, find_planner
from guia_map_editor.server import EditorServer

CHROMIUM = Path(os.environ.get("GUIA_CHROMIUM", "/usr/bin/chromium"))
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
DATA = Path(__file__).parent / "data"
REPO = Path(__file__).resolve().parents[3]

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(
        not CHROMIUM.exists(),
        reason=f"{CHROMIUM} not found: install Debian's chromium (`just system-deps`)",
    ),
]


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        yield b
        b.close()


@pytest.fixture
def editor(tmp_path, browser):
    """Start an editor server on tmp_path and open its page; yields (page, server)."""
    servers = []
    pages = []

    def start(map_path=None, reachability=None):
        srv = EditorServer(
            port=0,
            base_dir=tmp_path,
            map_path=map_path,
            tour_path=None,
            reachability=reachability or Reachability(None, "target/*/guia-plan"),
        )
        srv.start_in_thread()
        servers.append(srv)
        page = browser.new_page(viewport={"width": 1400, "height": 900})
        errors = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(srv.url)
        page.wait_for_function("() => window.guiaEditor !== undefined")
        page.js_errors = errors
        pages.append(page)
        return page, srv

    yield start
    for page in pages:
        assert page.js_errors == [], page.js_errors
        page.close()
    for srv in servers:
        srv.shutdown()
        srv.server_close()


def click_world(page, x, y, **kw):
    sx, sy = page.evaluate("p => guiaEditor.worldToScreen(p)", [x, y])
    box = page.locator("#canvas").bounding_box()
    page.mouse.click(box["x"] + sx, box["y"] + sy, **kw)


def screen_of(page, x, y):
    sx, sy = page.evaluate("p => guiaEditor.worldToScreen(p)", [x, y])
    box = page.locator("#canvas").bounding_box()
    return box["x"] + sx, box["y"] + sy


def draw(page, tool, points, *, close="click"):
    page.click(f"#tool-{tool}")
    for x, y in points:
        click_world(page, x, y)
    if close == "click":
        click_world(page, *points[0])
    else:
        page.keyboard.press("Enter")


def state(page, expr):
    return page.evaluate(f"() => {expr}")


def new_map(page, path="sala/map.xml", **fields):
    page.click("#new")
    values = {"path": path, "id": "sala", "ancho": 6000, "alto": 4000, "pxcm": 10, "pared": 20}
    values.update(fields)
    for name, value in values.items():
        page.fill(f"#new-{name}", str(value))
    page.click("#new-create")
    page.wait_for_function("() => !document.getElementById('new-dialog').open")


def wait_message(page, text):
    page.wait_for_function(
        "t => document.getElementById('message').textContent.includes(t)", arg=text
    )


def test_create_by_clicks_save_reload_and_read_the_xml(editor, tmp_path):
    page, _ = editor()
    new_map(page)
    assert state(page, "guiaEditor.S.map.ancho") == 6000
    obstacle = [(1000, 1000), (2000, 1000), (2000, 1500), (1000, 1500)]
    draw(page, "obstacle", obstacle)
    case = [(3500, 1000), (4500, 1000), (4500, 1800), (3500, 1800)]
    draw(page, "case", case, close="enter")
    page.fill("#sel-poly-id", "Vitrina1")
    page.press("#sel-poly-id", "Tab")
    page.click("#tool-goal")
    click_world(page, 4000, 2500)
    for name, value in [("id", "Vitrina1"), ("sonido", "vitrina1"), ("tipo", "vitrina"),
                        ("tiempo_accion", "-2"), ("tiempo_salida", "3")]:  # fmt: skip
        page.fill(f"#sel-goal-{name}", value)
        page.press(f"#sel-goal-{name}", "Tab")
    assert state(page, "guiaEditor.S.map.obstacles[0].points") == [list(p) for p in obstacle]
    assert state(page, "guiaEditor.S.map.cases[0].id") == "Vitrina1"
    assert "unsaved" in page.text_content("#dirty")
    page.click("#save")
    wait_message(page, "saved sala/map.xml and sala/tour.xml")
    assert page.text_content("#dirty") == "saved"

    root = ET.parse(tmp_path / "sala" / "map.xml").getroot()
    assert root.attrib == {
        "id": "sala", "ruta": "", "ancho": "6000", "alto": "4000", "pxcm": "10", "pared": "20"
    }  # fmt: skip
    [objetivo] = root.iter("objetivo")
    assert objetivo.get("id") == "Vitrina1"
    assert [(int(p.get("x")), int(p.get("y"))) for p in objetivo] == case
    [obstaculo] = root.iter("obstaculo")
    assert [(int(p.get("x")), int(p.get("y"))) for p in obstaculo] == obstacle
    [goal] = ET.parse(tmp_path / "sala" / "tour.xml").getroot()
    assert goal.attrib == {
        "id": "Vitrina1", "x": "4000", "y": "2500", "sonido": "vitrina1", "tipo": "vitrina",
        "tiempo_accion": "-2", "tiempo_salida": "3",
    }  # fmt: skip

    page.reload()
    page.wait_for_function("() => window.guiaEditor !== undefined")
    page.fill("#map-path", "sala/map.xml")
    page.click("#open")
    wait_message(page, "loaded sala/map.xml and sala/tour.xml (1 goals)")
    assert page.locator("#canvas polygon.obstacle").count() == 1
    assert page.locator("#canvas polygon.case").count() == 1
    assert page.locator("#tour-list li").count() == 1
    assert "Vitrina1" in page.text_content("#tour-list")
    page.wait_for_function("() => document.querySelector('#issues li.ok') !== null")


def test_invalid_polygon_is_flagged_and_saving_asks_first(editor, tmp_path):
    page, _ = editor()
    new_map(page)
    bowtie = [(1000, 1000), (2000, 2000), (2000, 1000), (1000, 2000)]
    draw(page, "obstacle", bowtie, close="enter")
    page.wait_for_selector("#issues li.error")
    assert "crosses itself" in page.text_content("#issues li.error")
    assert "(1500, 1500)" in page.text_content("#issues li.error")
    assert page.locator("#canvas polygon.obstacle.invalid").count() == 1
    assert page.locator("#canvas circle.mark").count() == 1

    dialogs = []

    def dismiss(dialog):
        dialogs.append(dialog.message)
        dialog.dismiss()

    page.once("dialog", dismiss)
    page.click("#save")
    wait_message(page, "not saved")
    assert "Save anyway?" in dialogs[0] and "crosses itself" in dialogs[0]
    assert not (tmp_path / "sala" / "map.xml").exists()

    page.once("dialog", lambda d: d.accept())
    page.click("#save")
    wait_message(page, "saved sala/map.xml")
    assert (tmp_path / "sala" / "map.xml").exists()

    # Fixing the polygon by typing its vertices clears the problem.
    page.click("#tool-select")
    click_world(page, 1800, 1500)  # inside the right-hand triangle of the bowtie
    page.fill("#sel-points", "1000, 1000\n2000, 1000\n2000, 2000\n1000, 2000")
    page.click("#sel-apply")
    page.wait_for_selector("#issues li.ok")
    assert page.locator("#canvas polygon.invalid").count() == 0


def test_undo_and_redo(editor):
    page, _ = editor()
    new_map(page)
    assert page.is_disabled("#undo")
    draw(page, "obstacle", [(1000, 1000), (2000, 1000), (1500, 2000)])
    draw(page, "case", [(3000, 1000), (4000, 1000), (3500, 2000)])
    counts = "[guiaEditor.S.map.obstacles.length, guiaEditor.S.map.cases.length]"
    assert state(page, counts) == [1, 1]
    page.click("#undo")
    assert state(page, counts) == [1, 0]
    page.click("#canvas", position={"x": 5, "y": 5})  # focus away from any input
    page.keyboard.press("Control+z")
    assert state(page, counts) == [0, 0]
    assert page.is_disabled("#undo")
    page.click("#redo")
    assert state(page, counts) == [1, 0]
    page.keyboard.press("Control+Shift+z")
    assert state(page, counts) == [1, 1]
    assert page.is_disabled("#redo")

    # Moving by dragging is one undo step.
    page.click("#tool-select")
    x, y = screen_of(page, 1500, 1300)
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x + 40, y + 5, steps=4)
    page.mouse.move(x + 80, y + 10, steps=4)
    page.mouse.up()
    moved = state(page, "guiaEditor.S.map.obstacles[0].points[0]")
    assert moved != [1000, 1000]
    page.keyboard.press("Control+z")
    assert state(page, "guiaEditor.S.map.obstacles[0].points[0]") == [1000, 1000]

    # Delete tool, then undo brings it back.
    page.click("#tool-delete")
    click_world(page, 3500, 1300)
    assert state(page, counts) == [1, 0]
    page.keyboard.press("Control+z")
    assert state(page, counts) == [1, 1]


def test_double_click_adds_and_removes_vertices(editor):
    page, _ = editor()
    new_map(page)
    draw(page, "obstacle", [(1000, 1000), (3000, 1000), (3000, 2000), (1000, 2000)])
    page.click("#tool-select")
    click_world(page, 2000, 1500)
    points = "guiaEditor.S.map.obstacles[0].points"
    click_world(page, 2000, 1000, click_count=2)  # on the bottom edge
    assert state(page, points) == [[1000, 1000], [2000, 1000], [3000, 1000], [3000, 2000],
                                   [1000, 2000]]  # fmt: skip
    click_world(page, 3000, 2000, click_count=2)  # on a vertex
    assert state(page, points) == [[1000, 1000], [2000, 1000], [3000, 1000], [1000, 2000]]
    page.keyboard.press("Control+z")
    assert len(state(page, points)) == 5


def test_tour_editing_reorder_remove_and_attributes_are_saved(editor, tmp_path):
    (tmp_path / "m").mkdir()
    shutil.copy(DATA / "fig37.xml", tmp_path / "m" / "map.xml")
    shutil.copy(DATA / "fig37_tour.xml", tmp_path / "m" / "tour.xml")
    page, _ = editor(map_path="m/map.xml")
    wait_message(page, "loaded m/map.xml and m/tour.xml (3 goals)")
    ids = "guiaEditor.S.tour.goals.map(g => g.id)"
    assert state(page, ids) == ["entrada", "Vitrina1", "salida"]
    page.click("#tour-list li:nth-child(1) button[title=later]")
    assert state(page, ids) == ["Vitrina1", "entrada", "salida"]
    page.click("#tour-list li:nth-child(3)")  # select "salida"
    page.click("#sel-goal-up")
    assert state(page, ids) == ["Vitrina1", "salida", "entrada"]
    page.click("#tour-list li:nth-child(3) button[title='remove from the tour']")
    assert state(page, ids) == ["Vitrina1", "salida"]
    page.click("#tour-list li:nth-child(2)")
    page.fill("#sel-goal-sonido", "despedida2")
    page.press("#sel-goal-sonido", "Tab")
    page.fill("#sel-goal-tiempo_salida", "4.5")
    page.press("#sel-goal-tiempo_salida", "Tab")
    page.fill("#map-id", "museo_nuevo")
    page.press("#map-id", "Tab")
    page.fill("#tour-id", "corto")
    page.press("#tour-id", "Tab")
    # Fix Fig 37's crossed "puerta" by typing its vertices, so saving does not ask.
    page.click("#issues li.error")
    page.fill("#sel-points", "450, 1440\n380, 2080\n90, 2100\n90, 1460")
    page.click("#sel-apply")
    page.wait_for_selector("#issues li.ok")
    page.click("#save")
    wait_message(page, "saved m/map.xml and m/tour.xml")
    tour = ET.parse(tmp_path / "m" / "tour.xml").getroot()
    assert tour.get("id") == "corto"
    assert [(g.get("id"), g.get("sonido"), g.get("tiempo_salida")) for g in tour] == [
        ("Vitrina1", "vitrina1", "3"),
        ("salida", "despedida2", "4.5"),
    ]
    assert ET.parse(tmp_path / "m" / "map.xml").getroot().get("id") == "museo_nuevo"


def test_snap_zoom_and_pan(editor):
    page, _ = editor()
    new_map(page)
    page.click("#tool-goal")
    click_world(page, 1013, 987)
    assert state(page, "[guiaEditor.S.tour.goals[0].x, guiaEditor.S.tour.goals[0].y]") == [
        1000,
        1000,
    ]
    page.keyboard.down("Alt")
    click_world(page, 2040, 2960)
    page.keyboard.up("Alt")
    x, y = state(page, "[guiaEditor.S.tour.goals[1].x, guiaEditor.S.tour.goals[1].y]")
    assert (x, y) != (2000, 3000) and abs(x - 2040) <= 10 and abs(y - 2960) <= 10
    page.fill("#snap-cm", "50")
    click_world(page, 3230, 1260)
    assert state(page, "[guiaEditor.S.tour.goals[2].x, guiaEditor.S.tour.goals[2].y]") == [
        3000,
        1500,
    ]
    # Wheel zoom keeps the point under the cursor; dragging empty space pans.
    scale = state(page, "guiaEditor.S.view.scale")
    before = screen_of(page, 5000, 3000)
    page.mouse.move(*before)
    page.mouse.wheel(0, -200)
    page.wait_for_function("s => guiaEditor.S.view.scale > s", arg=scale)
    after = screen_of(page, 5000, 3000)
    assert abs(after[0] - before[0]) < 2 and abs(after[1] - before[1]) < 2
    page.click("#tool-select")
    start = screen_of(page, 5500, 3500)
    page.mouse.move(*start)
    page.mouse.down()
    page.mouse.move(start[0] - 100, start[1] + 50, steps=5)
    page.mouse.up()
    moved = screen_of(page, 5500, 3500)
    assert abs(moved[0] - (start[0] - 100)) < 2 and abs(moved[1] - (start[1] + 50)) < 2
    page.click("#zoom-fit")
    assert state(page, "guiaEditor.S.view.scale") == pytest.approx(scale)


def test_file_changed_on_disk_is_not_overwritten_silently(editor, tmp_path):
    (tmp_path / "m").mkdir()
    shutil.copy(DATA / "fig37.xml", tmp_path / "m" / "map.xml")
    page, _ = editor(map_path="m/map.xml")
    wait_message(page, "loaded m/map.xml")
    theirs = (tmp_path / "m" / "map.xml").read_bytes().replace(b"mapaEjemplo", b"otroMapa")
    (tmp_path / "m" / "map.xml").write_bytes(theirs)
    page.fill("#map-ancho", "8100")
    page.press("#map-ancho", "Tab")
    messages = []

    def answer(dialog):
        messages.append(dialog.message)
        # The map keeps Fig 37's crossed "puerta": accept saving it, refuse the overwrite.
        dialog.accept() if "Save anyway" in dialog.message else dialog.dismiss()

    page.on("dialog", answer)
    page.click("#save")
    wait_message(page, "the file on disk was left as it is")
    assert any("changed on disk" in m for m in messages)
    assert (tmp_path / "m" / "map.xml").read_bytes() == theirs


def test_broken_file_shows_its_line_and_loads_nothing(editor, tmp_path):
    shutil.copy(DATA / "fig37_broken.xml", tmp_path / "broken.xml")
    page, _ = editor()
    page.fill("#map-path", "broken.xml")
    page.click("#open")
    page.wait_for_selector("#file-error:not([hidden])")
    text = page.text_content("#file-error")
    assert "broken.xml:44" in text and "<obstaculos> opened on line 19" in text
    assert state(page, "guiaEditor.S.map.obstacles.length") == 0


def test_typed_vertices_and_missing_planner_message(editor):
    page, _ = editor()
    new_map(page)
    page.fill("#typed-points", "100, 100\n900 100\n900; 600")
    page.fill("#typed-case-id", "Mesa")
    page.click("#typed-case")
    assert state(page, "guiaEditor.S.map.cases[0]") == {
        "id": "Mesa",
        "points": [[100, 100], [900, 100], [900, 600]],
    }
    page.fill("#typed-points", "100, 100\nabc")
    page.click("#typed-obstacle")
    assert "line 2" in page.text_content("#message")
    page.click("#tool-goal")
    click_world(page, 3000, 2000)
    page.wait_for_function(
        "() => document.getElementById('reach-status').textContent.includes('not found')"
    )
    assert "cargo build" in page.text_content("#reach-status")


def test_museum_floor_loads_clean_and_screenshot(editor, tmp_path):
    # maps/museo/map.xml is tracked: missing is a failure, never a skip.
    assert (REPO / "maps" / "museo" / "map.xml").is_file()
    page, _ = editor(map_path=str(REPO / "maps" / "museo" / "map.xml"))
    page.wait_for_function("() => guiaEditor.S.map.cases.length > 0")
    cases = state(page, "guiaEditor.S.map.cases.length")
    goals = state(page, "guiaEditor.S.tour ? guiaEditor.S.tour.goals.length : 0")
    assert cases >= 10 and goals >= 6
    page.wait_for_selector("#issues li")
    page.screenshot(path=str(tmp_path / "museo.png"))
    assert (tmp_path / "museo.png").stat().st_size > 10_000


PLANNER, PLANNER_SEARCHED = find_planner()


def wait_reach(page, text):
    page.wait_for_function(
        "t => document.getElementById('reach-status').textContent.includes(t)", arg=text
    )


@pytest.mark.skipif(
    PLANNER is None, reason="guia-plan not built (cargo build -p guia-global-planner)"
)
def test_reachability_paths_are_drawn_and_a_blocked_leg_is_flagged(editor):
    page, _ = editor(reachability=Reachability(PLANNER, PLANNER_SEARCHED))
    new_map(page)
    page.click("#tool-goal")
    click_world(page, 1000, 2000)
    click_world(page, 5000, 2000)
    wait_reach(page, "all 2 goals and 1 legs reachable")
    assert page.locator("#canvas polyline.path-ok").count() == 1
    # A wall across the room: the second leg is now unreachable, drawn red and listed.
    page.fill("#typed-points", "2900, 0\n3100, 0\n3100, 4000\n2900, 4000")
    page.click("#typed-obstacle")
    wait_reach(page, "0 of 2 goals blocked, 1 of 1 legs not reachable")
    assert page.locator("#canvas polyline.path-bad").count() == 1
    assert "no path for the robot" in page.text_content("#issues")
    assert page.locator("#canvas circle.goal.bad").count() == 1


def test_glass_toggle_and_beacons_are_edited_and_saved(editor, tmp_path):
    """The museum with beacons: unglaze a case and glaze another from the panel, place a
    beacon with its tool, delete one, move one; the saved XML says so, the rest is kept."""
    folder = tmp_path / "museo"
    folder.mkdir()
    shutil.copy(REPO / "maps" / "museo" / "map_beacons.xml", folder / "map.xml")
    shutil.copy(REPO / "maps" / "museo" / "tour.xml", folder / "tour.xml")
    page, _ = editor(map_path=str(folder / "map.xml"))
    page.wait_for_function("() => guiaEditor.S.map.beacons.length === 6")
    assert page.locator("#canvas polygon.case.glass").count() == 3
    assert page.locator("#canvas polygon.beacon").count() == 6
    # Select the ibm_pc case (glass) by a click inside it: the box is ticked; untick it.
    click_world(page, 2660, 1730)
    assert state(page, "guiaEditor.S.selection.kind") == "case"
    assert page.is_checked("#sel-glass")
    page.uncheck("#sel-glass")
    # The abaco case becomes glass.
    click_world(page, 160, 130)
    assert not page.is_checked("#sel-glass")
    page.check("#sel-glass")
    # A seventh beacon by the tool, renamed in the panel.
    page.click("#tool-beacon")
    click_world(page, 600, 1500)
    assert state(page, "guiaEditor.S.selection.kind") == "beacon"
    page.fill("#sel-beacon-id", "hall_norte")
    page.press("#sel-beacon-id", "Tab")
    # b5 deleted with the delete tool; b6 moved by its typed x.
    page.click("#tool-delete")
    click_world(page, 1170, 1030)
    page.click("#tool-select")
    click_world(page, 1230, 970)
    assert state(page, "guiaEditor.S.selection.kind") == "beacon"
    page.fill("#sel-beacon-x", "1250")
    page.press("#sel-beacon-x", "Tab")
    page.click("#save")
    wait_message(page, "saved")
    root = ET.parse(folder / "map.xml").getroot()
    glass = sorted(o.get("id") for o in root.iter("objetivo") if o.get("vidrio") == "true")
    assert glass == ["abaco", "altair_8800", "maquina_diferencial"]
    beacons = {b.get("id"): (float(b.get("x")), float(b.get("y"))) for b in root.iter("baliza")}
    assert set(beacons) == {"b1", "b2", "b3", "b4", "b6", "hall_norte"}
    assert beacons["b6"] == (1250.0, 970.0)
    assert len(list(root.iter("objetivo"))) == 13 and len(list(root.iter("obstaculo"))) == 10
