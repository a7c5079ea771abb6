"""Plain geometry for drawing: circles, closed polygons, beams. No Rerun, no mesh."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

Point = tuple[float, float]


def circle(center: Point, radius_m: float, *, segments: int = 48) -> list[Point]:
    """A closed polyline approximating a circle (first point repeated at the end)."""
    cx, cy = center
    ring = [
        (
            cx + radius_m * math.cos(2.0 * math.pi * i / segments),
            cy + radius_m * math.sin(2.0 * math.pi * i / segments),
        )
        for i in range(segments)
    ]
    return closed(ring)


def closed(points: Sequence[Point]) -> list[Point]:
    """The polygon as a closed polyline: its first vertex repeated at the end."""
    ring = list(points)
    if len(ring) >= 2 and ring[0] != ring[-1]:
        ring.append(ring[0])
    return ring


def rectangle(x0: float, y0: float, x1: float, y1: float) -> list[Point]:
    """A closed axis-aligned rectangle."""
    return [(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)]


def heading_vector(yaw_rad: float, length_m: float) -> Point:
    """The vector of `length_m` pointing along `yaw_rad` (counter-clockwise from +x)."""
    return (length_m * math.cos(yaw_rad), length_m * math.sin(yaw_rad))


def beam_end(robot: Point, robot_yaw_rad: float, bearing_rad: float, range_m: float) -> Point:
    """Where a range beam ends in the map frame, from the robot pose and the beam's bearing."""
    angle = robot_yaw_rad + bearing_rad
    return (robot[0] + range_m * math.cos(angle), robot[1] + range_m * math.sin(angle))


def centroid(points: Iterable[Point]) -> Point:
    """Mean of the vertices (where a polygon's label goes)."""
    pts = list(points)
    if not pts:
        return (0.0, 0.0)
    return (sum(p[0] for p in pts) / len(pts), sum(p[1] for p in pts) / len(pts))


def covariance_ellipse(
    center: Point, cxx: float, cxy: float, cyy: float, *, sigmas: float = 2.0, segments: int = 48
) -> list[Point]:
    """The closed `sigmas`-σ ellipse of a 2x2 position covariance (m²) around `center`.

    A covariance that is not positive semi-definite (a bad message) is clipped
    at zero along the offending axis rather than raising.
    """
    half_trace = 0.5 * (cxx + cyy)
    spread = math.hypot(0.5 * (cxx - cyy), cxy)
    major = sigmas * math.sqrt(max(half_trace + spread, 0.0))
    minor = sigmas * math.sqrt(max(half_trace - spread, 0.0))
    axis = 0.5 * math.atan2(2.0 * cxy, cxx - cyy)
    c, s = math.cos(axis), math.sin(axis)
    ring = []
    for i in range(segments):
        u = major * math.cos(2.0 * math.pi * i / segments)
        v = minor * math.sin(2.0 * math.pi * i / segments)
        ring.append((center[0] + c * u - s * v, center[1] + s * u + c * v))
    return closed(ring)


def wedge(
    center: Point, yaw_rad: float, half_angle_rad: float, length_m: float, *, segments: int = 12
) -> list[Point]:
    """A closed circular sector: from `center`, `length_m` long, `yaw_rad` ± `half_angle_rad`."""
    half = min(abs(half_angle_rad), math.pi)
    arc = [
        beam_end(center, yaw_rad, -half + 2.0 * half * i / segments, length_m)
        for i in range(segments + 1)
    ]
    return [center, *arc, center]
