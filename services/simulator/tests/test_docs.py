"""The examples in the docs run: geometry's doctests and the README's core example."""

from __future__ import annotations

import doctest
import os
import re
from pathlib import Path

import guia_sim.geometry

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[2]


def test_geometry_doctests_pass():
    result = doctest.testmod(guia_sim.geometry)
    assert result.attempted >= 3 and result.failed == 0


def test_readme_core_example_runs(monkeypatch):
    readme = (HERE.parent / "README.md").read_text()
    [code] = re.findall(r"```python\n(.*?)```", readme, flags=re.S)
    monkeypatch.chdir(REPO)
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)  # noqa: S102
    world = namespace["world"]
    assert world.time_s > 0 and os.path.exists("maps/museo/map.xml")
