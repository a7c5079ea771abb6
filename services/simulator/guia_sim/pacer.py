"""Maps wall time to sim time: speedup, pause, resume, re-anchoring.

Sim time runs at `speedup` sim seconds per wall second from an anchor
(wall, sim); pausing freezes it, every change re-anchors so sim time never
jumps. Wall times are `time.monotonic()` seconds.
"""

from __future__ import annotations

import math


class Pacer:
    def __init__(self, *, speedup: float, paused: bool, wall_s: float, sim_s: float) -> None:
        if not (speedup > 0 and math.isfinite(speedup)):
            raise ValueError(f"speedup must be a finite number > 0, got {speedup}")
        self.speedup = speedup
        self.paused = paused
        self._wall0 = wall_s
        self._sim0 = sim_s

    @property
    def rate(self) -> float:
        """Sim seconds per wall second now (0 when paused)."""
        return 0.0 if self.paused else self.speedup

    def target(self, wall_s: float) -> float:
        """Where sim time should be at `wall_s`."""
        if self.paused:
            return self._sim0
        return self._sim0 + (wall_s - self._wall0) * self.speedup

    def wall_at(self, sim_s: float) -> float:
        """When (wall) sim time reaches `sim_s`; inf while paused."""
        if self.paused:
            return math.inf
        return self._wall0 + (sim_s - self._sim0) / self.speedup

    def rebase(self, wall_s: float, sim_s: float) -> None:
        """Re-anchor at the sim time actually reached (after a pause, a step, a lag)."""
        self._wall0, self._sim0 = wall_s, sim_s

    def pause(self, wall_s: float, sim_s: float) -> None:
        self.rebase(wall_s, sim_s)
        self.paused = True

    def resume(self, wall_s: float, sim_s: float) -> None:
        self.rebase(wall_s, sim_s)
        self.paused = False

    def set_speedup(self, speedup: float, wall_s: float, sim_s: float) -> None:
        if not (speedup > 0 and math.isfinite(speedup)):
            raise ValueError(f"speedup must be a finite number > 0, got {speedup}")
        self.rebase(wall_s, sim_s)
        self.speedup = speedup
