"""Which of the services the brain needs are up, from their liveliness (`alive/<name>`).

`ServiceWatch` turns each token's coming and going into what the brain reports:
the services missing now (in its state) and the changes worth an incident
(gone, back), with a service that keeps going reported once rather than at
every crash of a loop. Pure: names and mesh times in, decisions out.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

# The default set: each entry one service, or alternatives joined by "|" (the
# base is the simulator or the PIC bridge; either will do).
DEFAULT_REQUIRED = "map,global_planner,local_planner,localizer,timer,sound,simulator|pic_bridge"

GONE = "gone"
BACK = "back"
UP = "up"  # first seen: no incident


def parse_required(text: str) -> list[tuple[str, ...]]:
    """`"map,simulator|pic_bridge"` -> [("map",), ("simulator", "pic_bridge")]."""
    entries = []
    for part in text.split(","):
        names = tuple(n.strip() for n in part.split("|") if n.strip())
        if names:
            entries.append(names)
    return entries


@dataclass
class Change:
    """A required entry went (`gone`) or came (`up` the first time, `back` after)."""

    entry: str  # "map", "simulator|pic_bridge"
    name: str  # the token that changed
    what: str
    # Report it (an incident)? False while the entry is flapping (already reported).
    report: bool = True
    # The entry has gone this many times within the flap window (on `gone`).
    recent_gone: int = 0


@dataclass
class _Entry:
    names: tuple[str, ...]
    ever_up: bool = False
    up_since_s: float | None = None
    gone_at: deque[float] = field(default_factory=deque)
    flapping: bool = False

    @property
    def label(self) -> str:
        return "|".join(self.names)


class ServiceWatch:
    """The required services' liveliness, as the brain has heard it."""

    def __init__(self, required: str, *, flap_count: int, flap_window_s: float) -> None:
        self.entries = [_Entry(names) for names in parse_required(required)]
        self.flap_count = flap_count
        self.flap_window_s = flap_window_s
        self.up: set[str] = set()

    def _satisfied(self, e: _Entry) -> bool:
        return any(n in self.up for n in e.names)

    def missing(self) -> list[str]:
        """Required entries with no token up now, in the configured order."""
        return [e.label for e in self.entries if not self._satisfied(e)]

    def is_up(self, name: str) -> bool:
        return name in self.up

    def update(self, name: str, up: bool, now_s: float) -> Change | None:
        """A token came (`up`) or went; the change of a required entry, if any."""
        entry = next((e for e in self.entries if name in e.names), None)
        before = entry is not None and self._satisfied(entry)
        if up:
            self.up.add(name)
        else:
            self.up.discard(name)
        if entry is None:
            return None
        after = self._satisfied(entry)
        if before == after:
            return None
        if after:
            what = BACK if entry.ever_up else UP
            entry.ever_up = True
            entry.up_since_s = now_s
            return Change(entry.label, name, what, report=what == BACK and not entry.flapping)
        entry.up_since_s = None
        # Up again for a whole window since it last flapped: report it afresh.
        while entry.gone_at and now_s - entry.gone_at[0] > self.flap_window_s:
            entry.gone_at.popleft()
        if entry.flapping and not entry.gone_at:
            entry.flapping = False
        entry.gone_at.append(now_s)
        recent = len(entry.gone_at)
        report = not entry.flapping
        if recent >= self.flap_count:
            entry.flapping = True  # this report is the last until it stays up
        return Change(entry.label, name, GONE, report=report, recent_gone=recent)

    def flapping(self, entry: str) -> bool:
        return any(e.label == entry and e.flapping for e in self.entries)

    def settled(self, now_s: float) -> list[str]:
        """Flapping entries that have now stayed up a whole window: reported again from here."""
        out = []
        for e in self.entries:
            if (
                e.flapping
                and e.up_since_s is not None
                and now_s - e.up_since_s >= self.flap_window_s
            ):
                e.flapping = False
                e.gone_at.clear()
                out.append(e.label)
        return out
