"""Chaos, the short version of `just chaos`: the local planner and the brain,
each SIGKILLed once while the robot drives a museo tour with 5 visitors. The
base stops the robot within 0.5 s, having driven at most 0.15 m blind, the
launcher has the service back within 2 s, the tour completes, and nothing is
hit. The full suite (every service, 3 seeds, the bridge through the emulated
PIC) is `just chaos`.
"""

from __future__ import annotations

import pytest
from guia_scenario.chaos_suite import run_one, table, verdict

pytestmark = [pytest.mark.scenario, pytest.mark.chaos]


@pytest.mark.parametrize("service", ["local_planner", "brain"])
def test_a_commander_killed_while_driving_stops_the_robot_and_the_tour_goes_on(service, tmp_path):
    row = run_one(service, 1, visitors=5, speedup=10.0, log_dir=tmp_path / service)
    print(table([row]))
    assert row["killed"], f"never killed: {row['error']} (logs {row['logs']})"
    assert row["speed_m_s"] > 0.2
    assert not verdict(row), f"{verdict(row)} (logs {row['logs']})"
