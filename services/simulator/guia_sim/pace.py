"""The pace: an accelerated world never runs ahead of the planner that drives in it.

Sim time may run at most `lead_s` past the newest sensor frame the local
planner answered (its `map/local_obstacles` carries the frame's stamp),
while a newer frame waits for its answer. A loaded machine then slows the
world, not the reactions in it. A planner silent on a frame for
`give_up_s` of wall time is gone, not slow: pacing stops until it answers
again. Plain state, no transport: the simulator and the emulated PIC each
feed it their frames and the answers.
"""

from __future__ import annotations

from collections.abc import Callable

# Pacing on the local planner stops when it has not answered for this long (wall s).
GIVE_UP_S = 5.0


class PlannerPace:
    def __init__(
        self,
        lead_s: float,
        *,
        give_up_s: float = GIVE_UP_S,
        on_change: Callable[[bool], None] = lambda pacing: None,
    ) -> None:
        """`lead_s` <= 0: never pacing. `on_change(False)` when the planner is
        given up, `on_change(True)` when it answers again."""
        self.lead_s = lead_s
        self.give_up_s = give_up_s
        self._on_change = on_change
        self.answered_s: float | None = None
        # (stamp, wall) of the newest frame sent; `frames` counts them.
        self.last_frame: tuple[float, float] | None = None
        self.frames = 0
        self.off = False

    @property
    def enabled(self) -> bool:
        return self.lead_s > 0

    def frame(self, stamp_s: float, wall_s: float) -> None:
        """A sensor frame stamped `stamp_s` (sim s) went out at `wall_s`."""
        self.last_frame = (stamp_s, wall_s)
        self.frames += 1

    def answer(self, stamp_s: float) -> None:
        """The planner answered the frame stamped `stamp_s`."""
        if self.answered_s is None or stamp_s >= self.answered_s:
            self.answered_s = stamp_s
        if self.off:
            self.off = False
            self._on_change(True)

    def gone(self) -> None:
        """The planner is known gone (its liveliness token went): stop pacing on
        it now rather than after `give_up_s`, until it answers again."""
        if not self.off and self.answered_s is not None:
            self.off = True
            self._on_change(False)

    def limit(self, wall_s: float) -> float | None:
        """How far sim time may run now; None when not pacing: off, no
        planner yet, every frame answered, or the planner given up."""
        answered_s = self.answered_s
        if not self.enabled or answered_s is None or self.last_frame is None or self.off:
            return None
        frame_s, frame_wall = self.last_frame
        if answered_s >= frame_s - 1e-9:
            return None
        if wall_s - frame_wall > self.give_up_s:
            self.off = True  # until it answers again
            self._on_change(False)
            return None
        return answered_s + self.lead_s

    def give_up_at(self) -> float | None:
        """When (wall) the planner will be given up on the newest frame."""
        return None if self.last_frame is None else self.last_frame[1] + self.give_up_s
