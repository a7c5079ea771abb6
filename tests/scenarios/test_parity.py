"""Sim-to-real parity: a tour through the PIC bridge, a real pty pair (socat)
and the emulated PIC with the line faults on (5 % of the bytes corrupted and
2 % dropped, both ways), against the same tour in plain simulation
(deploy/sim, the simulator's direct keys). Both must complete with no
collision and end every goal the same way.

Three kinds of world: mapaEjemplo (the seed's room, at a low speedup),
seeded random halls of rotated cases (`guia_scenario.halls`, made by the
test: the worlds nothing was tuned on) and the museum floor. `just test`
runs hall seed 1; `just parity` runs seeds 1 to 10 (`GUIA_PARITY_FULL=1`).

No visitors: whole tours with visitors still collide now and then in plain
simulation (issue 6), which would make the comparison say nothing about the
serial line. The tour is mapaEjemplo's (the shortest in maps/, about 40 s of
sim time); the emulated PIC runs on its sim clock at SPEEDUP (the line keeps
115200 baud in sim seconds). The museum tour was run by hand (the PIC
bridge's README gives the figures and the command).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from guia_scenario.halls import generate as generate_hall
from guia_scenario.manifest import Overrides
from guia_scenario.report import passed
from guia_scenario.runner import ScenarioOptions, ScenarioResult, run_scenario

REPO = Path(__file__).resolve().parents[2]
TOUR = REPO / "maps" / "mapaEjemplo"
# Low: the bridge's and the PIC's own latencies are wall time, so they grow
# with the speedup in sim terms; 2 keeps them near a real host's on a busy machine.
SPEEDUP = 2.0
FAULTS = (0.05, 0.02)


def run(base: str, log_dir: Path) -> ScenarioResult:
    overrides = Overrides(
        map=str(TOUR / "map.xml"),
        tour=str(TOUR / "tour.xml"),
        sounds=str(TOUR / "sounds.xml"),
        seed=1,
        visitors=0,
        speedup=SPEEDUP,
    )
    result = run_scenario(
        ScenarioOptions(
            overrides=overrides,
            timeout_s=300.0,
            keep_logs=log_dir,
            base=base,
            line_faults=FAULTS,
        )
    )
    print(base, json.dumps({k: v for k, v in result.report.items() if k != "incidents"}))
    return result


def statuses(report: dict) -> list[tuple[str, str]]:
    return [(g["id"], g["status"]) for g in report["goals"]]


@pytest.mark.scenario
def test_a_tour_through_the_faulty_serial_line_ends_as_in_simulation(tmp_path):
    sim = run("simulator", tmp_path / "sim")
    pic = run("emulated-pic", tmp_path / "pic")
    for result in (sim, pic):
        r = result.report
        assert not result.error, result.error
        assert r["completed"] and passed(r), statuses(r)
        assert r["collisions"] == 0
        assert r["min_clearance_m"] is not None and r["min_clearance_m"] > 0
    assert statuses(pic.report) == statuses(sim.report)
    assert all(s in ("reached", "skipped") for _, s in statuses(sim.report))
    assert sum(s == "reached" for _, s in statuses(sim.report)) >= 2
    # The same way round the room, give or take the odd pause on the line and the
    # realistic robot's noise (each base draws its own: the corrections differ).
    assert pic.report["distance_m"] == pytest.approx(sim.report["distance_m"], rel=0.35)
    # It really went over the damaged line, through the bridge: the emulated
    # PIC's own counts (written when it stops) show the faults at their rates
    # both ways, frames refused at its end, and commands acted on.
    stats = json.loads((tmp_path / "pic" / "pic-stats.json").read_text())
    for way in ("rx_faults", "tx_faults"):
        f = stats[way]
        assert f["bytes_in"] > 2000, stats
        assert f["corrupted"] / f["bytes_in"] == pytest.approx(FAULTS[0], abs=0.01), stats
        assert f["dropped"] / f["bytes_in"] == pytest.approx(FAULTS[1], abs=0.006), stats
    assert stats["decoder"]["corrupt"] > 0 and stats["receiver"]["acted"] > 10, stats
    assert stats["collisions"] == 0
    manifest = (tmp_path / "pic" / "manifest.toml").read_text()
    assert 'impl = "pic_bridge"' in manifest and 'impl = "simulator"' not in manifest


HALL_SEEDS = range(1, 11) if os.environ.get("GUIA_PARITY_FULL") else range(1, 2)
TOUR_SPEEDUP = 10.0
# Whole tours compared on time: a line still far noisier than a real cable
# (1 % of the bytes corrupted, 0.5 % dropped). At FAULTS' 5 % the tours still
# end the same, but the resends and the PIC's watchdog stops make them up to
# 30 % longer in sim time (hall 3: 229 s against 177 s; clean, 177 s).
TOUR_FAULTS = (0.01, 0.005)


def tour(base: str, files: tuple[Path, Path, Path], log_dir: Path) -> dict:
    map_xml, tour_xml, sounds = files
    result = run_scenario(
        ScenarioOptions(
            overrides=Overrides(
                map=str(map_xml),
                tour=str(tour_xml),
                sounds=str(sounds),
                seed=1,
                visitors=0,
                speedup=TOUR_SPEEDUP,
            ),
            timeout_s=900.0,
            keep_logs=log_dir,
            base=base,
            line_faults=TOUR_FAULTS,
        )
    )
    r = result.report
    print(
        f"{base:13s} completed={r['completed']} collisions={r['collisions']}"
        f" reached={sum(g['status'] == 'reached' for g in r['goals'])}/{len(r['goals'])}"
        f" sim_s={r['sim_time_s']} local_replans={r['replans']['local']}"
        f" global_replans={r['replans']['global']}"
    )
    assert not result.error, f"{base}: {result.error}"
    table = os.environ.get("GUIA_PARITY_REPORT")
    if table:  # `just parity` prints these rows as its table
        row = {
            "world": Path(map_xml).parent.name,
            "base": base,
            "completed": r["completed"],
            "collisions": r["collisions"],
            "reached": sum(g["status"] == "reached" for g in r["goals"]),
            "goals": len(r["goals"]),
            "sim_time_s": r["sim_time_s"],
            "local_replans": r["replans"]["local"],
            "global_replans": r["replans"]["global"],
        }
        with open(table, "a", encoding="utf-8") as f:
            f.write(json.dumps(row) + "\n")
    return r


def assert_same_ending(files: tuple[Path, Path, Path], tmp_path: Path, *, all_reached: bool):
    sim = tour("simulator", files, tmp_path / "sim")
    pic = tour("emulated-pic", files, tmp_path / "pic")
    for name, r in (("simulator", sim), ("emulated-pic", pic)):
        assert r["completed"] and passed(r), (name, statuses(r))
        assert r["collisions"] == 0, (name, r["incidents"])
        if all_reached:  # every goal of these tours is reachable
            assert all(s in ("reached", "skipped") for _, s in statuses(r)), (name, statuses(r))
    assert statuses(pic) == statuses(sim)
    # The same tour, give or take the line's resends and the PIC's watchdog stops.
    assert pic["sim_time_s"] == pytest.approx(sim["sim_time_s"], rel=0.25)


@pytest.mark.scenario
@pytest.mark.parametrize("seed", HALL_SEEDS)
def test_a_random_hall_of_rotated_cases_ends_the_same_through_both_bases(seed, tmp_path):
    hall = tmp_path / f"hall_{seed}"
    generate_hall(seed, hall)
    files = (hall / "map.xml", hall / "tour.xml", hall / "sounds.xml")
    assert_same_ending(files, tmp_path, all_reached=True)


@pytest.mark.scenario
def test_the_museum_tour_ends_the_same_through_both_bases(tmp_path):
    museo = REPO / "maps" / "museo"
    files = (museo / "map.xml", museo / "tour.xml", museo / "sounds.xml")
    assert_same_ending(files, tmp_path, all_reached=True)
