"""Whole tours in simulation, seeded and accelerated, judged by the report's numbers.

Each run starts deploy/sim (map, both planners, brain, timer, sound,
simulator) on an isolated mesh through the scenario runner.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from guia_scenario.manifest import Overrides
from guia_scenario.report import passed
from guia_scenario.runner import ScenarioOptions, run_scenario
from guia_testing.tours import expect_failure_if_diverged, given_up_without_incident

REPO = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
SPEEDUP = 10.0


def museum_tours() -> list[tuple[str, str, str | None]]:
    """(map, tour, sounds) for every tour file under maps/ (except planta3, below)."""
    out = []
    for tour in sorted((REPO / "maps").glob("*/tour*.xml")):
        if tour.parent.name == "planta3":
            continue
        sounds = tour.parent / "sounds.xml"
        out.append(
            (
                str(tour.parent / "map.xml"),
                str(tour),
                str(sounds) if sounds.is_file() else None,
            )
        )
    return out


def run(map_xml, tour_xml, sounds=None, *, tmp_path, timeout_s=400.0, **kw):
    settings = kw.pop("settings", [])
    takeover = kw.pop("takeover_after_s", None)
    o = Overrides(
        map=str(map_xml),
        tour=str(tour_xml),
        sounds=sounds and str(sounds),
        speedup=kw.pop("speedup", SPEEDUP),
        seed=kw.pop("seed", 1),
        settings=settings,
        **kw,
    )
    result = run_scenario(
        ScenarioOptions(
            overrides=o, timeout_s=timeout_s, takeover_after_s=takeover, keep_logs=tmp_path
        )
    )
    print(result.report)
    return result


def statuses(report):
    return [(g["id"], g["status"]) for g in report["goals"]]


TOURS = museum_tours()


# mapaEjemplo's 8 m x 5 m room has one exhibit, and the visitors crowd it (exhibit bias
# 0.7) and its door: the robot never touches one, and it reaches nine goals in ten (54 of
# 60 over 30 seeds), but now and then a visitor stands on a goal until the robot gives it
# up (with its incident), and on 1 seed in 80 it gave up both. There, reaching half the
# goals is not asked; no collision and a finished tour are.
CROWDED = {"mapaEjemplo"}


@pytest.mark.scenario
@pytest.mark.parametrize("seed", range(1, 11))
@pytest.mark.parametrize(
    ("map_xml", "tour_xml", "sounds"),
    TOURS,
    ids=[Path(t[1]).parent.name + "/" + Path(t[1]).stem for t in TOURS],
)
def test_every_tour_completes_with_no_collision(map_xml, tour_xml, sounds, seed, tmp_path, request):
    result = run(
        map_xml,
        tour_xml,
        sounds,
        seed=seed,
        visitors=5,
        tmp_path=tmp_path,
        speedup=20.0,
        timeout_s=1500.0,
    )
    r = result.report
    expect_failure_if_diverged(r, request)
    assert not result.error, result.error
    assert r["completed"], statuses(r)
    assert r["collisions"] == 0, [i for i in r["incidents"] if i["kind"] == "collision"]
    assert not given_up_without_incident(r), statuses(r)
    reached = sum(g["status"] == "reached" for g in r["goals"])
    if Path(tour_xml).parent.name not in CROWDED:
        assert reached >= len(r["goals"]) // 2, statuses(r)
    assert r["min_clearance_m"] is not None and r["min_clearance_m"] > 0
    assert passed(r)


def test_there_are_museum_tours_to_run():
    assert TOURS, "no maps/*/tour*.xml: the scenario suite would test nothing"


@pytest.mark.scenario
def test_planta3_passes_by_reducing_the_safety_distance(tmp_path):
    """The seed's own demo (chapter 6): both 50 cm gaps look closed with the
    default inflation; the robot gets through only with a reduced safety distance.
    Steps of 75 % (maps/README.md: the seed's 20 % never open a 50 cm gap in 3 tries).

    On the perfect robot, as the seed ran it: the gaps leave 5 cm of play a side
    at the minimum safety distance, and the realistic robot's pose is only good
    to a few centimetres (issue 17's tours); this test is about the safety
    reduction, not about threading a pose error through 5 cm."""
    d = REPO / "maps" / "planta3"
    sounds = d / "sounds.xml"
    result = run(
        d / "map.xml",
        d / "tour.xml",
        sounds if sounds.is_file() else None,
        tmp_path=tmp_path,
        settings=[
            "global_planner.reduce_percent=75",
            "local_planner.reduce_percent=75",
            "local_planner.min_safety_m=0.04",
            "base.perfect=true",
            "localizer.see_glass=true",
        ],
    )
    r = result.report
    assert r["completed"] and r["collisions"] == 0, (result.error, statuses(r))
    assert r["safety_reductions"] > 0
    assert all(g["status"] in ("reached", "skipped") for g in r["goals"]), statuses(r)


@pytest.mark.scenario
def test_walled_in_goal_is_unreachable_and_the_tour_goes_on(tmp_path):
    d = HERE / "maps" / "walled"
    result = run(d / "map.xml", d / "tour.xml", d / "sounds.xml", tmp_path=tmp_path)
    r = result.report
    assert r["completed"] and r["collisions"] == 0, (result.error, statuses(r))
    assert statuses(r) == [
        ("entrada", "skipped"),
        ("este", "reached"),
        ("encerrada", "unreachable"),
        ("oeste", "reached"),
    ]
    assert any(i["kind"] == "unreachable" and "encerrada" in i["detail"] for i in r["incidents"])


@pytest.mark.scenario
def test_low_battery_charges_and_the_tour_resumes(tmp_path):
    d = HERE / "maps" / "room"
    result = run(
        d / "map.xml",
        d / "tour.xml",
        d / "sounds.xml",
        battery=0.30,
        tmp_path=tmp_path,
        settings=[
            "base.battery_drain_per_m=0.02",
            "base.battery_charge_per_s=0.05",
            "brain.battery_low_fraction=0.25",
            "brain.battery_full_fraction=0.9",
            # The room's own charging station, the same for the brain and the base.
            "brain.charger_x_m=1.2",
            "brain.charger_y_m=2.5",
            "base.charger_x_m=1.2",
            "base.charger_y_m=2.5",
        ],
    )
    r = result.report
    assert r["charges"] >= 1
    assert any(i["kind"] == "battery_low" for i in r["incidents"])
    assert r["completed"] and r["collisions"] == 0, (result.error, statuses(r))
    assert all(g["status"] in ("reached", "skipped") for g in r["goals"]), statuses(r)


@pytest.mark.scenario
def test_user_takeover_mid_leg_stops_the_robot_at_once(tmp_path):
    """The preempt reaches the base within 200 ms of sim time; the body then
    brakes at the base's deceleration limit (here 3 m/s^2, so about 0.2 s more
    from 0.5 m/s). At real time: a reaction time is wall time through the
    console, the brain and the base, and a speedup of 10 would shrink its
    budget to 20 ms (a loaded machine's scheduling delay alone)."""
    d = HERE / "maps" / "room"
    result = run(
        d / "map.xml",
        d / "tour.xml",
        d / "sounds.xml",
        takeover_after_s=6.0,
        speedup=1.0,
        tmp_path=tmp_path,
        settings=["base.max_accel_m_s2=3.0", "base.pose_period_s=0.02"],
    )
    t = result.takeover
    assert t is not None, result.error
    assert t.speed_m_s > 0.1  # it was moving: mid-leg
    assert t.react_s is not None and t.react_s <= 0.2
    assert t.stop_s is not None and t.stop_s <= 0.2 + t.speed_m_s / 3.0 + 0.1
    assert not result.report["completed"]
