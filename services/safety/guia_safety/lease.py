"""What commands the base, watched by the base: setpoint leases and the
liveliness of its commanders. Pure (time passed in, no transport).

A setpoint batch may carry a lease (`SetpointBatch.lease_s`): the queue holds
while its holder renews the lease (`base/lease`), and the base stops and
clears it once a renewal is `lease_s` late. A process that hangs stops
renewing; one that dies also drops its liveliness token, which the base sees
at once (`Commanders`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Generic, TypeVar

B = TypeVar("B")


class Lease:
    """The lease of the base's setpoint queue, on the base's clock."""

    def __init__(self) -> None:
        self.holder = ""
        self.lease_s = 0.0
        self.renewed_s = -math.inf
        self.expired = 0  # how many leases ran out

    @property
    def held(self) -> bool:
        return self.lease_s > 0

    @property
    def expires_s(self) -> float:
        """When it runs out unless renewed (inf when no lease is held)."""
        return self.renewed_s + self.lease_s if self.held else math.inf

    def grant(self, lease_s: float, now_s: float, holder: str = "") -> None:
        """A batch arrived with its lease (0: no lease, the queue holds as it is)."""
        if not math.isfinite(lease_s) or lease_s < 0:
            raise ValueError(f"lease_s {lease_s} is not a duration")
        self.lease_s = lease_s
        self.renewed_s = now_s
        self.holder = holder

    def renew(self, now_s: float, lease_s: float = 0.0) -> bool:
        """A renewal; True when it renewed a held lease (nothing to renew otherwise)."""
        if not self.held:
            return False
        if math.isfinite(lease_s) and lease_s > 0:
            self.lease_s = lease_s
        self.renewed_s = max(self.renewed_s, now_s)
        return True

    def release(self) -> None:
        """The queue ended or was stopped: nothing to hold."""
        self.lease_s = 0.0
        self.renewed_s = -math.inf

    def check(self, now_s: float) -> bool:
        """True once when the held lease has run out; it is then released."""
        if self.held and now_s > self.expires_s:
            self.expired += 1
            self.release()
            return True
        return False


@dataclass
class Commanders:
    """The services that command the base (by liveliness name). A commander
    once seen and now gone holds the base: it stops and refuses motion until
    that commander is back. One never seen does not (a test driving the base
    by hand, a base started before the rest)."""

    names: tuple[str, ...]
    seen: set[str] = field(default_factory=set)
    present: set[str] = field(default_factory=set)

    def appeared(self, name: str) -> bool:
        """`name`'s token is up; True when it is a watched one coming back."""
        if name not in self.names or name in self.present:
            return False
        back = name in self.seen
        self.seen.add(name)
        self.present.add(name)
        return back

    def vanished(self, name: str) -> bool:
        """`name`'s token went away; True when that holds the base now."""
        if name not in self.present:
            return False
        self.present.discard(name)
        return True

    @property
    def missing(self) -> list[str]:
        """The commanders seen once and gone now, in watch order."""
        return [n for n in self.names if n in self.seen and n not in self.present]

    @property
    def holding(self) -> bool:
        return bool(self.missing)


class Settle(Generic[B]):
    """After a stop for a lost commander: a stop is a stop. The newest batch that
    comes meanwhile waits (`hold`) until the robot has been at rest `settle_s`
    (`observe` gives it back then), however fast the commander is back."""

    def __init__(self, settle_s: float = 0.3) -> None:
        self.settle_s = settle_s
        self.active = False
        self._rest_since: float | None = None
        self._deferred: B | None = None

    def start(self) -> None:
        self.active, self._rest_since = True, None

    def hold(self, batch: B) -> bool:
        """True when `batch` must wait (it is kept, replacing an older one)."""
        if self.active:
            self._deferred = batch
        return self.active

    def observe(self, moving: bool, now_s: float) -> B | None:
        """The robot's motion now; the held batch once it has been at rest long enough."""
        if not self.active:
            return None
        if moving:
            self._rest_since = None
            return None
        if self._rest_since is None:
            self._rest_since = now_s
        if now_s - self._rest_since < self.settle_s - 1e-9:
            return None
        self.active = False
        deferred, self._deferred = self._deferred, None
        return deferred
