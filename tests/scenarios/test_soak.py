"""Soak, the short version of `just soak --km 20`: a few mapaEjemplo tours back
to back in one stack, with visitors and random obstacles: no collision, the
distance counted across the tours, every service's memory read at the first
kilometre's mark (here: the end of the run) and at the end, and the JSON line
`just soak` ends with."""

from __future__ import annotations

import json

import pytest
from guia_scenario import soak

pytestmark = pytest.mark.scenario


def test_tours_back_to_back_count_distance_collisions_and_memory(capsys, tmp_path):
    code = soak.main(
        ["--km", "0.03", "--maps", "mapaEjemplo", "--speedup", "20", "--logs", str(tmp_path)]
    )
    out = capsys.readouterr().out
    print(out)
    figures = json.loads(out.strip().splitlines()[-1])
    assert code == 0 and figures["collisions"] == 0
    assert figures["km"] >= 0.03
    assert {"interventions_per_km", "memory_growth_ratio"} <= set(figures)
    memory = figures["memory_kib"]["mapaEjemplo"]
    # Every service of the stack read, Rust and Python alike.
    assert {"map", "brain", "local_planner", "base"} <= set(memory["end"])
    assert "tour 2 completed" in out
