"""Zones around the robot: simple polygons in the robot frame, checked once at start.

A zone is where a range reading makes the monitor act: `stop`, `slow` (a speed
cap) or `approach` (a cap keeping the time to contact above `approach_time_s`).
Its polygon is in the robot frame (x ahead, y to the left, metres, around the
robot's centre). One that is not a simple polygon (fewer than 3 points, zero
area, an edge crossing another, a point repeated) is refused with a
`ZoneError` naming the zone: a bowtie's inside is anybody's guess.

>>> zone = Zone("stop", Action.STOP, ((0.0, -0.2), (0.3, -0.2), (0.3, 0.2), (0.0, 0.2)))
>>> zone.contains(0.25, 0.0), zone.contains(0.35, 0.0)
(True, False)
>>> Zone("bad", Action.STOP, ((0, 0), (1, 1), (1, 0), (0, 1)))
Traceback (most recent call last):
...
guia_safety.zones.ZoneError: zone 'bad': edges 1 and 3 cross: not a simple polygon
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

Point = tuple[float, float]
EPS = 1e-9


class ZoneError(ValueError):
    """A zone that cannot be used: the message names the zone and what is wrong."""


class Action(Enum):
    """What acts on the motion, weakest first (the order breaks ties between equal caps)."""

    NONE = 0
    SLOW = 1
    APPROACH = 2
    STOP = 3
    BUMPER = 4
    NO_SCAN = 5


@dataclass(frozen=True)
class Zone:
    name: str
    action: Action
    polygon: tuple[Point, ...]
    max_speed_m_s: float = 0.0  # SLOW: the speed cap inside
    approach_time_s: float = 0.0  # APPROACH: the time to contact kept

    def __post_init__(self) -> None:
        check_simple_polygon(self.polygon, self.name)
        if self.action is Action.SLOW and not (
            self.max_speed_m_s >= 0 and math.isfinite(self.max_speed_m_s)
        ):
            raise ZoneError(f"zone '{self.name}': max_speed_m_s must be >= 0")
        if self.action is Action.APPROACH and not (
            self.approach_time_s > 0 and math.isfinite(self.approach_time_s)
        ):
            raise ZoneError(f"zone '{self.name}': approach_time_s must be > 0")
        if self.action not in (Action.STOP, Action.SLOW, Action.APPROACH):
            raise ZoneError(f"zone '{self.name}': a zone stops, slows or approaches")

    def contains(self, x_m: float, y_m: float) -> bool:
        """Inside or on the boundary (even-odd rule, exact for a simple polygon)."""
        return point_in_polygon(x_m, y_m, self.polygon)


def polygon_area(points: tuple[Point, ...]) -> float:
    """Signed area (counter-clockwise positive), the shoelace formula."""
    n = len(points)
    return 0.5 * sum(
        points[i][0] * points[(i + 1) % n][1] - points[(i + 1) % n][0] * points[i][1]
        for i in range(n)
    )


def _orient(a: Point, b: Point, c: Point) -> float:
    return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])


def _on_segment(a: Point, b: Point, c: Point) -> bool:
    """c (collinear with a-b) lies on the segment a-b."""
    return (
        min(a[0], b[0]) - EPS <= c[0] <= max(a[0], b[0]) + EPS
        and min(a[1], b[1]) - EPS <= c[1] <= max(a[1], b[1]) + EPS
    )


def segments_intersect(a: Point, b: Point, c: Point, d: Point) -> bool:
    """Closed segments a-b and c-d share a point (touching and overlapping count)."""
    o1, o2, o3, o4 = _orient(a, b, c), _orient(a, b, d), _orient(c, d, a), _orient(c, d, b)
    if ((o1 > EPS and o2 < -EPS) or (o1 < -EPS and o2 > EPS)) and (
        (o3 > EPS and o4 < -EPS) or (o3 < -EPS and o4 > EPS)
    ):
        return True
    return (
        (abs(o1) <= EPS and _on_segment(a, b, c))
        or (abs(o2) <= EPS and _on_segment(a, b, d))
        or (abs(o3) <= EPS and _on_segment(c, d, a))
        or (abs(o4) <= EPS and _on_segment(c, d, b))
    )


def check_simple_polygon(points: tuple[Point, ...], name: str) -> None:
    """ZoneError unless `points` is a simple polygon: >= 3 distinct finite points,
    non-zero area, no edge touching another but its two neighbours at their ends."""
    n = len(points)
    if n < 3:
        raise ZoneError(f"zone '{name}': {n} point(s), a polygon needs at least 3")
    for i, (x, y) in enumerate(points):
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ZoneError(f"zone '{name}': point {i + 1} is not finite")
    for i in range(n):
        for j in range(i + 1, n):
            if math.dist(points[i], points[j]) <= EPS:
                raise ZoneError(
                    f"zone '{name}': points {i + 1} and {j + 1} are the same: not a simple polygon"
                )
    edges = [(points[i], points[(i + 1) % n]) for i in range(n)]
    for i in range(n):
        for j in range(i + 1, n):
            a, b = edges[i]
            c, d = edges[j]
            if j == i + 1 or (i == 0 and j == n - 1):
                # Neighbours share one end; they must not fold back over each other.
                shared, p, q = (b, a, d) if j == i + 1 else (a, b, c)
                if abs(_orient(p, shared, q)) <= EPS and (
                    _on_segment(p, shared, q) or _on_segment(shared, q, p)
                ):
                    raise ZoneError(
                        f"zone '{name}': edges {i + 1} and {j + 1} fold back over each "
                        "other: not a simple polygon"
                    )
                continue
            if segments_intersect(a, b, c, d):
                raise ZoneError(
                    f"zone '{name}': edges {i + 1} and {j + 1} cross: not a simple polygon"
                )
    if abs(polygon_area(points)) <= EPS:
        raise ZoneError(f"zone '{name}': zero area: not a simple polygon")


def point_in_polygon(x: float, y: float, polygon: tuple[Point, ...]) -> bool:
    n = len(polygon)
    inside = False
    for i in range(n):
        (x1, y1), (x2, y2) = polygon[i], polygon[(i + 1) % n]
        if abs(_orient((x1, y1), (x2, y2), (x, y))) <= EPS and _on_segment(
            (x1, y1), (x2, y2), (x, y)
        ):
            return True
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            inside = not inside
    return inside


def rectangle(x0: float, x1: float, half_width_m: float) -> tuple[Point, ...]:
    """The rectangle x0..x1 ahead (robot frame), |y| <= half_width_m, counter-clockwise."""
    w = half_width_m
    return ((x0, -w), (x1, -w), (x1, w), (x0, w))
