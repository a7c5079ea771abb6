from __future__ import annotations

import math

import pytest
from guia_sim.pacer import Pacer


def test_speedup_pause_and_resume_never_jump():
    pacer = Pacer(speedup=10.0, paused=False, wall_s=100.0, sim_s=0.0)
    assert pacer.target(101.0) == pytest.approx(10.0)
    assert pacer.wall_at(20.0) == pytest.approx(102.0)
    pacer.pause(101.0, 10.0)
    assert pacer.rate == 0.0 and pacer.target(500.0) == 10.0 and math.isinf(pacer.wall_at(11.0))
    pacer.resume(200.0, 10.0)
    assert pacer.target(200.5) == pytest.approx(15.0)
    pacer.set_speedup(2.0, 201.0, 20.0)
    assert pacer.target(202.0) == pytest.approx(22.0) and pacer.rate == 2.0
    with pytest.raises(ValueError, match="speedup"):
        pacer.set_speedup(0.0, 0.0, 0.0)
