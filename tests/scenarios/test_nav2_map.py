"""A museum that already runs Nav2 brings its map (issue 19): museo exported to
Nav2's map.yaml + map.pgm, imported back to the seed's format (contours traced and
simplified, no glass, no exhibit ids), and the museo tour driven on it."""

from __future__ import annotations

from pathlib import Path

import pytest
from guia_nav2.files import export_nav2, import_nav2
from guia_scenario.manifest import Overrides
from guia_scenario.runner import ScenarioOptions, run_scenario

REPO = Path(__file__).resolve().parents[2]
MUSEO = REPO / "maps" / "museo"


@pytest.mark.scenario
def test_the_museo_tour_passes_on_its_nav2_round_trip(tmp_path):
    yaml_path, _ = export_nav2(MUSEO / "map.xml", tmp_path / "nav2", 0.05)
    import_nav2(yaml_path, tmp_path / "museo_nav2.xml")
    overrides = Overrides(
        map=str(tmp_path / "museo_nav2.xml"),
        tour=str(MUSEO / "tour.xml"),
        sounds=str(MUSEO / "sounds.xml"),
        seed=1,
        visitors=0,
        speedup=10.0,
        settings=["localizer.seed=1"],
    )
    result = run_scenario(
        ScenarioOptions(overrides=overrides, timeout_s=900.0, keep_logs=tmp_path / "logs")
    )
    r = result.report
    assert not result.error, result.error
    assert r["completed"] and r["collisions"] == 0, r["incidents"]
    # The first goal is where the robot starts (skipped, as on the original map).
    statuses = [g["status"] for g in r["goals"]]
    assert statuses[0] in ("skipped", "reached") and set(statuses[1:]) == {"reached"}, statuses
