"""The setpoints the planner gave the base and the PIC has not passed yet.

A setpoint batch goes down as short SETPOINTS frames (at a per-byte error
rate a frame's odds fall with its length). On a noisy line a frame now and
then stays unacknowledged for `give_up_s` although the line is alive; the
link then resynchronises, and the SYNC stops the PIC and drops its queue:
a stop the planner did not ask for and, on the simulator, never sees. The
bridge keeps the plan so that it can give the PIC back the rest of it at
once, with the planner's own batch ids and indices (what `base/progress`
reports), as if nothing had happened. Pure: no port, no mesh.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

from . import protocol as p


def setpoint_frames(
    batch_id: int,
    first_index: int,
    points: Sequence[p.Setpoint],
    replace: bool,
    per_frame: int,
) -> list[p.Setpoints]:
    """`points` (indices from `first_index`) as frames of `per_frame`; only the first replaces."""
    n = max(1, min(p.MAX_SETPOINTS_PER_FRAME, per_frame))
    return [
        p.Setpoints(batch_id, first_index + i, replace and i == 0, tuple(points[i : i + n]))
        for i in range(0, len(points), n)
    ]


@dataclass(frozen=True)
class Planned:
    batch_id: int
    index: int
    point: p.Setpoint


class SetpointPlan:
    def __init__(self) -> None:
        self._items: list[Planned] = []

    def __len__(self) -> int:
        return len(self._items)

    def batch(self, batch_id: int, points: Sequence[p.Setpoint], replace: bool) -> None:
        """A batch from the planner, as the base queues it."""
        if replace:
            self._items = []
        self._items += [Planned(batch_id, i, pt) for i, pt in enumerate(points)]

    def passed(self, batch_id: int, next_index: int) -> None:
        """The PIC's progress: everything before (batch_id, next_index) is done."""
        keep = 0
        for item in self._items:
            if item.batch_id < batch_id or (item.batch_id == batch_id and item.index < next_index):
                keep += 1
            else:
                break
        del self._items[:keep]

    def clear(self) -> None:
        """A stop, a velocity or teleop command, or a line that was really down."""
        self._items = []

    def frames(self, per_frame: int) -> list[p.Setpoints]:
        """The rest of the plan, to give back to a PIC whose queue is empty."""
        out: list[p.Setpoints] = []
        for batch_id, group in itertools.groupby(self._items, lambda item: item.batch_id):
            items = list(group)
            out += setpoint_frames(
                batch_id, items[0].index, [i.point for i in items], not out, per_frame
            )
        return out
