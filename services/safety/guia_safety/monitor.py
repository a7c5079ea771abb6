"""The collision monitor: raw range readings in, the allowed velocity out.

It sits in the base's own path, between whatever commands the base (the
planners, teleop) and the motors, and trusts nothing but the ring: no map,
no planner. Each reading is a point in the robot frame (on the beam's axis,
and on its two edges, at the range from the rim). A point in a zone acts
only on the motion that closes on it: one ahead of the centre caps forward
speed, one behind caps reverse, and turning is never capped (the base is a
disc: turning in place brings its rim no nearer anything). So a stop never
wedges the robot: it can turn away, or back off, and go on.

- **stop**: a point in the zone, the speed toward it is 0;
- **slow**: a point in the zone, at most the zone's `max_speed_m_s`;
- **approach**: a point on the robot's straight course (its disc, inflated
  by `contact_margin_m`, would touch it) caps the speed at
  `distance to contact / approach_time_s`: the time to contact never falls
  under `approach_time_s` (Nav2's APPROACH, on a straight course), and a cap
  under `APPROACH_MIN_M_S` is a stop (at rest, not creeping on);
- **no scan**: no readings for `scan_timeout_s`: both directions held at 0.

A missed echo does not clear a point at once: a sensor's last echo is kept
for `echo_hold_s` against later no-echo readings (5 % of the echoes of a
real ring go missing). Points are kept in the odometry frame of the scan and
brought to the robot's current pose at each decision, so the monitor acts on
where the robot is now, not where it was at the last scan. Deterministic:
time and poses are passed in.

>>> from guia_safety.zones import Action
>>> monitor = CollisionMonitor(MonitorParams())
>>> monitor.observe([RangeReading(0, 0.0, 0.05, True)], pose=(0.0, 0.0, 0.0), stamp_s=0.0)
>>> d = monitor.limit(0.4, 0.0, pose=(0.0, 0.0, 0.0), stamp_s=0.05)
>>> d.linear_m_s, d.action is Action.STOP, d.zone
(0.0, True, 'stop')
>>> monitor.limit(0.0, 1.0, pose=(0.0, 0.0, 0.0), stamp_s=0.05).angular_rad_s  # turning away
1.0
>>> monitor.limit(-0.2, 0.0, pose=(0.0, 0.0, 0.0), stamp_s=0.05).linear_m_s  # backing off
-0.2
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

from .zones import Action, Zone, rectangle

Pose = tuple[float, float, float]  # x_m, y_m, yaw_rad in the odometry frame


@dataclass(frozen=True)
class RangeReading:
    """One sensor of the ring: its index, bearing (robot frame), range from the rim."""

    index: int
    bearing_rad: float
    range_m: float
    hit: bool
    beam_width_rad: float = 0.0


# An approach cap under this is 0: the robot comes to rest (at 1 s, some 5 cm
# short of the inflated rim's contact) rather than creeping on for ever.
APPROACH_MIN_M_S = 0.05


def default_zones(robot_radius_m: float = 0.19) -> tuple[Zone, ...]:
    """The zones of deploy/sim and deploy/robot for a disc of `robot_radius_m`: stop
    0.05 m beyond the rim ahead and behind (0.01 m wider than the body: no deeper
    than the planners' least clearance, or it wedges the robot in a door they
    pass at a few cm; the approach has slowed it by then), slow to 0.3 m/s within
    0.5 m of the rim (0.11 m wider a side), approach at 1 s within 1.2 m."""
    r = robot_radius_m
    return (
        Zone("stop", Action.STOP, rectangle(-(r + 0.05), r + 0.05, r + 0.01)),
        Zone("slow", Action.SLOW, rectangle(-(r + 0.5), r + 0.5, r + 0.11), max_speed_m_s=0.3),
        Zone(
            "approach",
            Action.APPROACH,
            rectangle(-(r + 1.2), r + 1.2, r + 0.11),
            approach_time_s=1.0,
        ),
    )


@dataclass(frozen=True)
class MonitorParams:
    robot_radius_m: float = 0.19
    zones: tuple[Zone, ...] = field(default_factory=default_zones)
    # The disc of the approach is this much bigger than the body.
    contact_margin_m: float = 0.02
    # No scan for this long: hold both directions (0: never).
    scan_timeout_s: float = 0.5
    # A sensor's echo is kept this long against later "no echo" readings.
    echo_hold_s: float = 0.25
    # Points a reading stands for, across its beam (1: the axis only).
    beam_points: int = 3

    def validate(self) -> None:
        for name in ("robot_radius_m",):
            if not getattr(self, name) > 0:
                raise ValueError(f"safety monitor: {name} must be > 0")
        for name in ("contact_margin_m", "scan_timeout_s", "echo_hold_s"):
            value = getattr(self, name)
            if not (value >= 0 and math.isfinite(value)):
                raise ValueError(f"safety monitor: {name} must be a finite number >= 0")
        if self.beam_points < 1:
            raise ValueError("safety monitor: beam_points must be >= 1")
        names = [z.name for z in self.zones]
        if len(set(names)) != len(names):
            raise ValueError(f"safety monitor: zone names repeat: {names}")


@dataclass(frozen=True)
class Cap:
    """The speed allowed in one direction (ahead or behind) and what set it."""

    speed_m_s: float = math.inf
    action: Action = Action.NONE
    zone: str = ""
    reading: int = -1  # sensor index, -1: none
    range_m: float = math.nan  # that reading's range from the rim

    def tighter(self, other: Cap) -> bool:
        if self.speed_m_s != other.speed_m_s:
            return self.speed_m_s < other.speed_m_s
        return self.action.value > other.action.value


FREE = Cap()


@dataclass(frozen=True)
class Decision:
    """What the monitor lets through, and why."""

    linear_m_s: float
    angular_rad_s: float
    commanded_linear_m_s: float
    forward: Cap
    reverse: Cap
    holding: bool  # the command was cut
    stamp_s: float

    @property
    def acting(self) -> Cap:
        """The cap on the commanded direction (the forward one when standing)."""
        return self.reverse if self.commanded_linear_m_s < 0 else self.forward

    @property
    def action(self) -> Action:
        return self.acting.action

    @property
    def zone(self) -> str:
        return self.acting.zone

    @property
    def stopped(self) -> bool:
        """Held at 0 toward what it was told to drive to."""
        return self.holding and self.acting.speed_m_s == 0.0


@dataclass
class _Echo:
    points: list[tuple[float, float]]  # odometry frame
    stamp_s: float
    range_m: float


class CollisionMonitor:
    def __init__(self, params: MonitorParams) -> None:
        params.validate()
        self.params = params
        self._echoes: dict[int, _Echo] = {}
        self._last_scan_s: float | None = None
        self._bumper_forward = False
        self._bumper_reverse = False
        self._caps_key: tuple | None = None
        self._caps: tuple[Cap, Cap] = (FREE, FREE)

    # ----- inputs ---------------------------------------------------------
    def observe(self, readings: Iterable[RangeReading], *, pose: Pose, stamp_s: float) -> None:
        """A scan taken at `pose` (odometry frame) at `stamp_s`."""
        p = self.params
        x, y, yaw = pose
        c, s = math.cos(yaw), math.sin(yaw)
        for r in readings:
            if not r.hit or not math.isfinite(r.range_m):
                old = self._echoes.get(r.index)
                if old is not None and stamp_s - old.stamp_s > p.echo_hold_s:
                    del self._echoes[r.index]
                continue
            reach = p.robot_radius_m + max(0.0, r.range_m)
            n = p.beam_points
            offsets = (
                [0.0]
                if n == 1 or r.beam_width_rad <= 0
                else [r.beam_width_rad * (k / (n - 1) - 0.5) for k in range(n)]
            )
            points = []
            for off in offsets:
                bx, by = (
                    reach * math.cos(r.bearing_rad + off),
                    reach * math.sin(r.bearing_rad + off),
                )
                points.append((x + c * bx - s * by, y + s * bx + c * by))
            self._echoes[r.index] = _Echo(points, stamp_s, r.range_m)
        self._last_scan_s = (
            stamp_s if self._last_scan_s is None else max(self._last_scan_s, stamp_s)
        )
        self._caps_key = None

    def bumpers(self, pressed: Sequence[bool]) -> None:
        """The bumpers (front, left, back, right): a pressed one holds the motion into it."""
        self._bumper_forward = bool(pressed[0]) if len(pressed) > 0 else False
        self._bumper_reverse = bool(pressed[2]) if len(pressed) > 2 else False
        self._caps_key = None

    def reset(self) -> None:
        """Forget every reading (the odometry was reset: its frame moved)."""
        self._echoes.clear()
        self._last_scan_s = None
        self._caps_key = None

    # ----- decisions ------------------------------------------------------
    def caps(self, *, pose: Pose, stamp_s: float) -> tuple[Cap, Cap]:
        """The forward and reverse caps at `pose` (odometry frame) and `stamp_s`."""
        key = (pose, stamp_s)
        if key == self._caps_key:
            return self._caps
        p = self.params
        forward, reverse = FREE, FREE
        timeout = p.scan_timeout_s
        if timeout > 0 and (self._last_scan_s is None or stamp_s - self._last_scan_s > timeout):
            held = Cap(0.0, Action.NO_SCAN)
            self._caps_key, self._caps = key, (held, held)
            return self._caps
        x, y, yaw = pose
        c, s = math.cos(yaw), math.sin(yaw)
        rc = p.robot_radius_m + p.contact_margin_m
        for index, echo in self._echoes.items():
            if timeout > 0 and stamp_s - echo.stamp_s > timeout:
                continue
            for ox, oy in echo.points:
                dx, dy = ox - x, oy - y
                px, py = c * dx + s * dy, -s * dx + c * dy  # robot frame now
                if px == 0.0:
                    continue
                cap = self._point_cap(px, py, rc, index, echo.range_m)
                if cap is None:
                    continue
                if px > 0 and cap.tighter(forward):
                    forward = cap
                elif px < 0 and cap.tighter(reverse):
                    reverse = cap
        if self._bumper_forward:
            forward = Cap(0.0, Action.BUMPER, "bumper")
        if self._bumper_reverse:
            reverse = Cap(0.0, Action.BUMPER, "bumper")
        self._caps_key, self._caps = key, (forward, reverse)
        return self._caps

    def _point_cap(self, px: float, py: float, rc: float, index: int, range_m: float) -> Cap | None:
        best: Cap | None = None
        for zone in self.params.zones:
            if not zone.contains(px, py):
                continue
            if zone.action is Action.STOP:
                cap = Cap(0.0, Action.STOP, zone.name, index, range_m)
            elif zone.action is Action.SLOW:
                cap = Cap(zone.max_speed_m_s, Action.SLOW, zone.name, index, range_m)
            else:
                if abs(py) >= rc:
                    continue  # beside the straight course: never touched going straight
                to_contact = max(0.0, abs(px) - math.sqrt(rc * rc - py * py))
                speed = to_contact / zone.approach_time_s
                # Slower than this is a stop: the approach ends at rest, not in a creep.
                speed = speed if speed >= APPROACH_MIN_M_S else 0.0
                cap = Cap(speed, Action.APPROACH, zone.name, index, range_m)
            if best is None or cap.tighter(best):
                best = cap
        return best

    def limit(
        self, linear_m_s: float, angular_rad_s: float, *, pose: Pose, stamp_s: float
    ) -> Decision:
        """The commanded (v, w) as the monitor lets it through: the speed toward a point
        capped, the turn rate never."""
        forward, reverse = self.caps(pose=pose, stamp_s=stamp_s)
        v = linear_m_s
        if v > forward.speed_m_s:
            v = forward.speed_m_s
        elif v < -reverse.speed_m_s:
            v = -reverse.speed_m_s
        return Decision(
            linear_m_s=v,
            angular_rad_s=angular_rad_s,
            commanded_linear_m_s=linear_m_s,
            forward=forward,
            reverse=reverse,
            holding=v != linear_m_s,
            stamp_s=stamp_s,
        )
