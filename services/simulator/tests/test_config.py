from __future__ import annotations

import argparse

import pytest
from guia_sim.config import add_sim_args, build_world

from .conftest import ROOM_XML


def parse(*flags: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    add_sim_args(parser)
    return parser.parse_args(list(flags))


def test_flags_build_a_world_with_a_scenario(tmp_path):
    (tmp_path / "map.xml").write_text(ROOM_XML)
    (tmp_path / "s.toml").write_text(
        "[[cart]]\npath = [[1.0, 5.0], [8.0, 5.0]]\nspeed_m_s = 0.3\n"
        "[[surprise]]\nx_m = 2.0\ny_m = 2.0\nappear_s = 1.0\n"
    )
    args = parse(
        f"--map={tmp_path / 'map.xml'}",
        f"--scenario={tmp_path / 's.toml'}",
        "--visitors=3",
        "--ultrasonic-count=10",
        "--set-pose-moves-truth=false",
    )
    world = build_world(args)
    kinds = sorted(e.kind for e in world.crowd.entities)
    assert kinds == ["cart", "surprise", "visitor", "visitor", "visitor"]
    assert len(world.sensors.specs) == 18
    assert world.params.set_pose_moves_truth is False


@pytest.mark.parametrize(
    ("scenario", "message"),
    [
        ("[[cart]]\npath = [[1.0, 1.0]]\n", "cart 1: 'path' must be a list of at least 2"),
        ("[[cart]]\npath = [[1.0, 1.0], [2.0]]\n", "cart 1: path point 2 must be [x_m, y_m]"),
        ("[[surprise]]\nx_m = 1.0\n", "surprise 1: missing 'y_m'"),
        ("[[surprise]]\nx_m = 1.0\ny_m = 'a'\n", "surprise 1: 'y_m' must be a number"),
        ("[[ghost]]\n", "unknown section(s) ['ghost']"),
        # Through exhibit V1 (x 4..5, y 2.5..3.5).
        (
            "[[cart]]\npath = [[1.0, 3.0], [8.0, 3.0]]\nloop = false\n",
            "cart 1: leg 1 from (1, 3) to (8, 3) runs into the map",
        ),
        ("[[cart\n", "malformed TOML"),
    ],
)
def test_bad_scenarios_say_what_is_wrong(tmp_path, scenario, message):
    (tmp_path / "map.xml").write_text(ROOM_XML)
    (tmp_path / "s.toml").write_text(scenario)
    args = parse(f"--map={tmp_path / 'map.xml'}", f"--scenario={tmp_path / 's.toml'}")
    with pytest.raises(ValueError) as err:
        build_world(args)
    assert message in str(err.value) and "s.toml" in str(err.value)


def test_bad_numbers_are_refused(tmp_path):
    (tmp_path / "map.xml").write_text(ROOM_XML)
    with pytest.raises(ValueError, match="--dt-s must be a finite number > 0"):
        build_world(parse(f"--map={tmp_path / 'map.xml'}", "--dt-s=0"))
    with pytest.raises(SystemExit):
        parse(f"--map={tmp_path / 'map.xml'}", "--paused=maybe")
