"""Reachability through the global planner's CLI: missing, failing, and the real guia-plan."""

from __future__ import annotations

import json
import random
import shutil
import subprocess
from pathlib import Path

import pytest
from guia_map_editor.checks import check_map
from guia_map_editor.fileformats import write_map
from guia_map_editor.model import Case, MapDoc, Obstacle, Tour, TourGoal
from guia_map_editor.planner import PlanSettings, Reachability, find_planner


def planta3() -> MapDoc:
    """The seed's planta3: a 6 m x 2 m corridor, a 4.4 m x 1 m table, 50 cm gaps."""
    table = [(800.0, 500.0), (5200.0, 500.0), (5200.0, 1500.0), (800.0, 1500.0)]
    return MapDoc(
        id="planta3", ancho=6000, alto=2000, pxcm=10, pared=0, obstacles=[Obstacle(table)]
    )


def ends_tour() -> Tour:
    """Both ends of planta3, 40 cm from the border."""
    return Tour(goals=[TourGoal("oeste", 400, 1000), TourGoal("este", 5600, 1000)])


def test_missing_planner_is_reported_not_raised(monkeypatch, tmp_path):
    monkeypatch.setenv("GUIA_PLAN", str(tmp_path / "no-such-binary"))
    planner, searched = find_planner()
    assert planner is None and "GUIA_PLAN=" in searched
    reply = Reachability(planner, searched).check(planta3(), ends_tour(), PlanSettings())
    assert reply["available"] is False
    assert "guia-plan was not found" in reply["message"] and "cargo build" in reply["message"]
    assert reply["issues"] == []


@pytest.mark.parametrize("program", ["false", "echo"])
def test_a_planner_that_answers_no_json_is_an_error_per_leg(program):
    path = shutil.which(program)
    if path is None:
        pytest.skip(f"{program} not on PATH")
    reply = Reachability(Path(path), path).check(planta3(), ends_tour(), PlanSettings())
    assert reply["available"] is True
    assert [leg["status"] for leg in reply["legs"]] == ["planner_failed"] * 3
    assert all(i["code"] == "planner_error" for i in reply["issues"])
    assert "no JSON on stdout" in reply["issues"][0]["message"]


def test_no_goals_means_nothing_to_check():
    reply = Reachability(Path("/bin/true"), "x").check(planta3(), None, PlanSettings())
    assert reply["message"] == "no tour goals to check"


REAL, _ = find_planner()
needs_planner = pytest.mark.skipif(
    REAL is None, reason="guia-plan not built (cargo build --release -p guia-global-planner)"
)
# Away from everything in an empty 6 m x 2 m corridor.
INNER = Tour(goals=[TourGoal("oeste", 1000, 1000), TourGoal("este", 5000, 1000)])


@needs_planner
def test_real_planner_open_corridor_is_reachable():
    doc = MapDoc(id="vacio", ancho=6000, alto=2000, pxcm=10, pared=0)
    reply = Reachability(REAL, str(REAL)).check(doc, INNER, PlanSettings())
    assert [leg["status"] for leg in reply["legs"]] == ["ok", "ok", "ok"]
    assert reply["issues"] == []
    assert reply["message"].startswith("all 2 goals and 1 legs reachable")
    path = reply["legs"][2]["path"]
    # Back in map units.
    assert path[0] == pytest.approx([1000, 1000], abs=1)
    assert path[-1] == pytest.approx([5000, 1000], abs=1)
    assert reply["legs"][2]["cost_m"] == pytest.approx(4.0, abs=1e-6)


@needs_planner
def test_real_planner_goal_too_close_to_the_border_is_blocked_with_the_reason():
    # 40 cm from the border: closer than radius + the lowest safety the replans reach.
    reply = Reachability(REAL, str(REAL)).check(planta3(), ends_tour(), PlanSettings())
    assert reply["legs"][0]["status"] == "start_blocked"
    first = reply["issues"][0]
    assert first["index"] == 0 and "free area" in first["message"]
    # Goal 1 blocks legs 1 and 1 -> 2 alike: said once; goal 2 too close as well.
    assert [(i["code"], i["index"]) for i in reply["issues"]] == [
        ("goal_blocked", 0),
        ("goal_blocked", 1),
    ]


@needs_planner
def test_real_planner_wall_across_the_corridor_is_unreachable():
    wall = Obstacle([(2900.0, 0.0), (3100.0, 0.0), (3100.0, 2000.0), (2900.0, 2000.0)])
    doc = MapDoc(id="cortado", ancho=6000, alto=2000, pxcm=10, pared=0, obstacles=[wall])
    reply = Reachability(REAL, str(REAL)).check(doc, INNER, PlanSettings())
    statuses = [leg["status"] for leg in reply["legs"]]
    assert statuses[:2] == ["ok", "ok"] and statuses[2] != "ok"
    [issue] = reply["issues"]
    assert issue["level"] == "error" and issue["kind"] == "goal" and issue["index"] == 1
    assert "oeste" in issue["message"] and "este" in issue["message"]


@needs_planner
def test_real_planner_planta3_needs_reduced_safety_through_the_gaps():
    # The seed's chapter 6 demo: 50 cm gaps look closed at 0.20 + 0.60 m; the robot
    # (radius 0.20 m) fits a 0.25 m half-gap only once safety is under 0.05 m, which
    # 20 % reductions from 0.60 m reach after 12 replans.
    reply = Reachability(REAL, str(REAL)).check(planta3(), ends_tour(), PlanSettings(max_replan=12))
    leg = reply["legs"][2]
    assert (leg["from"], leg["to"]) == (0, 1)
    assert leg["status"] == "ok" and leg["replans"] == 12 and leg["safety_m"] < 0.05
    [warning] = [i for i in reply["issues"] if i["index"] == 1]
    assert warning["level"] == "warning" and warning["code"] == "reduced_safety"
    assert "0.04 m (12 replans)" in warning["message"]


@needs_planner
def test_real_planner_goal_next_to_the_table_is_blocked():
    table = [(800.0, 500.0), (5200.0, 500.0), (5200.0, 1500.0), (800.0, 1500.0)]
    doc = MapDoc(id="sala", ancho=6000, alto=4000, pxcm=10, pared=0, obstacles=[Obstacle(table)])
    tour = Tour(goals=[TourGoal("libre", 3000, 3000), TourGoal("pegado", 3000, 1520)])
    reply = Reachability(REAL, str(REAL)).check(doc, tour, PlanSettings(max_replan=0))
    assert [leg["status"] for leg in reply["legs"]] == ["ok", "start_blocked", "goal_blocked"]
    [issue] = reply["issues"]
    assert issue["index"] == 1 and "does not fit" in issue["message"]
    assert "inflated obstacle" in issue["message"]


@needs_planner
def test_real_planner_min_safety_is_passed_on():
    # With the floor at 0.30 m the gaps of planta3 never open, however many replans.
    settings = PlanSettings(max_replan=12, min_safety_m=0.3)
    reply = Reachability(REAL, str(REAL)).check(planta3(), ends_tour(), settings)
    assert reply["legs"][2]["status"] != "ok"
    assert "down to 0.3 m" in reply["message"]


@needs_planner
@pytest.mark.parametrize("seed", range(2))
def test_editor_errors_agree_with_the_map_loader_of_the_robot(seed, tmp_path):
    """An independent check of the checks: guia-plan loads maps with services/map's loader.

    Random small polygons on a coarse lattice (so touching, collinear and repeated
    vertices are common), some poking out of the map, some cases sharing an id: the
    editor flags an error exactly when the robot's loader refuses the map.
    """
    rng = random.Random(seed)
    disagreements = []
    for k in range(120):
        n = rng.randint(3, 6)
        points = [
            (1000 + 100 * rng.randint(0, 6), 1000 + 100 * rng.randint(0, 6)) for _ in range(n)
        ]
        if rng.random() < 0.1:
            points[0] = (rng.choice([-100, 9100]), points[0][1])
        doc = MapDoc(id="m", ancho=9000, alto=9000, pxcm=10, pared=0)
        if rng.random() < 0.3:
            doc.cases = [
                Case("V", [(100, 100), (200, 100), (150, 200)]),
                Case(rng.choice("VW"), points),
            ]
        else:
            doc.obstacles = [Obstacle(points)]
        errors = [i.code for i in check_map(doc) if i.level == "error"]
        map_file = tmp_path / f"m{k}.xml"
        map_file.write_bytes(write_map(doc))
        done = subprocess.run(
            [str(REAL), "--map", str(map_file), "--from", "0.5,0.5", "--to", "0.6,0.5"],
            capture_output=True, text=True, timeout=30,
        )  # fmt: skip
        refused = json.loads(done.stdout.strip().splitlines()[-1])["status"] == "map_error"
        if bool(errors) != refused:
            disagreements.append((points, errors, done.stderr.strip()))
    assert disagreements == []
