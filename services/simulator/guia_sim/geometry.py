"""Vectorised plane geometry for the simulator: rays, segments, discs.

Everything works on numpy arrays so one call answers many rays or many
obstacles; metres throughout. Segments are rows `(x1, y1, x2, y2)`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

NO_HIT = math.inf


def polygon_segments(polygons: Sequence[Sequence[tuple[float, float]]]) -> np.ndarray:
    """The edges of closed polygons as an (N, 4) float array."""
    rows: list[tuple[float, float, float, float]] = []
    for points in polygons:
        count = len(points)
        for i in range(count):
            x1, y1 = points[i]
            x2, y2 = points[(i + 1) % count]
            rows.append((x1, y1, x2, y2))
    return np.asarray(rows, dtype=float).reshape(-1, 4)


def box_segments(box: tuple[float, float, float, float]) -> np.ndarray:
    """The four edges of an axis-aligned box (x_min, y_min, x_max, y_max)."""
    x0, y0, x1, y1 = box
    return polygon_segments([[(x0, y0), (x1, y0), (x1, y1), (x0, y1)]])


def cast_rays_segments(origins: np.ndarray, dirs: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """Distance along each ray (unit `dirs`) to the first segment hit, or inf.

    >>> seg = np.array([[1.0, -1.0, 1.0, 1.0]])
    >>> float(cast_rays_segments(np.zeros((1, 2)), np.array([[1.0, 0.0]]), seg)[0])
    1.0
    """
    if segments.shape[0] == 0:
        return np.full(origins.shape[0], NO_HIT)
    ox, oy = origins[:, 0:1], origins[:, 1:2]
    dx, dy = dirs[:, 0:1], dirs[:, 1:2]
    px, py = segments[:, 0], segments[:, 1]
    ex, ey = segments[:, 2] - px, segments[:, 3] - py
    denom = dx * ey - dy * ex
    wx, wy = px - ox, py - oy
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (wx * ey - wy * ex) / denom
        u = (wx * dy - wy * dx) / denom
    valid = (np.abs(denom) > 1e-12) & (t >= 0.0) & (u >= 0.0) & (u <= 1.0)
    t = np.where(valid, t, NO_HIT)
    return t.min(axis=1)


def cast_rays_circles(
    origins: np.ndarray, dirs: np.ndarray, centers: np.ndarray, radii: np.ndarray
) -> np.ndarray:
    """Distance along each ray to the first circle it meets (0 if it starts inside), or inf.

    >>> d = cast_rays_circles(np.zeros((1, 2)), np.array([[1.0, 0.0]]),
    ...                       np.array([[3.0, 0.0]]), np.array([0.5]))
    >>> float(d[0])
    2.5
    """
    if centers.shape[0] == 0:
        return np.full(origins.shape[0], NO_HIT)
    cx = centers[:, 0] - origins[:, 0:1]
    cy = centers[:, 1] - origins[:, 1:2]
    b = cx * dirs[:, 0:1] + cy * dirs[:, 1:2]
    c = cx * cx + cy * cy - radii * radii
    disc = b * b - c
    with np.errstate(invalid="ignore"):
        root = np.sqrt(np.maximum(disc, 0.0))
    t_near = b - root
    t_far = b + root
    t = np.where(c <= 0.0, 0.0, t_near)
    valid = (disc >= 0.0) & (t_far >= 0.0) & ((c <= 0.0) | (t_near >= 0.0))
    t = np.where(valid, t, NO_HIT)
    return t.min(axis=1)


def point_segments_distance(x: float, y: float, segments: np.ndarray) -> np.ndarray:
    """Distance from one point to every segment."""
    px, py = segments[:, 0], segments[:, 1]
    ex, ey = segments[:, 2] - px, segments[:, 3] - py
    # A zero-length segment has a zero numerator too: u = 0, its point.
    length2 = np.maximum(ex * ex + ey * ey, 1e-18)
    u = np.clip(((x - px) * ex + (y - py) * ey) / length2, 0.0, 1.0)
    qx = px + u * ex - x
    qy = py + u * ey - y
    return np.sqrt(qx * qx + qy * qy)


def segment_segments_distance(
    start: tuple[float, float], end: tuple[float, float], segments: np.ndarray
) -> float:
    """Smallest distance between segment start-end and any of `segments` (0 if they cross).

    >>> float(segment_segments_distance((0, 0), (2, 0), np.array([[1.0, 1.0, 1.0, 3.0]])))
    1.0
    """
    if segments.shape[0] == 0:
        return NO_HIT
    (ax, ay), (bx, by) = start, end
    px, py, qx, qy = segments[:, 0], segments[:, 1], segments[:, 2], segments[:, 3]

    def orient(ux, uy, vx, vy, wx, wy):
        return (vx - ux) * (wy - uy) - (vy - uy) * (wx - ux)

    d1 = orient(ax, ay, bx, by, px, py)
    d2 = orient(ax, ay, bx, by, qx, qy)
    d3 = orient(px, py, qx, qy, ax, ay)
    d4 = orient(px, py, qx, qy, bx, by)
    if bool(np.any((d1 * d2 < 0) & (d3 * d4 < 0))):
        return 0.0
    # Not crossing: the nearest pair involves an end of one of the two segments.
    ends = np.minimum(
        point_segments_distance(ax, ay, segments), point_segments_distance(bx, by, segments)
    )
    ex, ey = bx - ax, by - ay
    length2 = max(ex * ex + ey * ey, 1e-18)
    xs, ys = np.concatenate((px, qx)), np.concatenate((py, qy))
    u = np.clip(((xs - ax) * ex + (ys - ay) * ey) / length2, 0.0, 1.0)
    others = np.hypot(ax + u * ex - xs, ay + u * ey - ys)
    return float(min(ends.min(), others.min()))


def points_in_polygons(x: float, y: float, segments: np.ndarray, owners: np.ndarray, count: int):
    """Even-odd test of one point against `count` polygons.

    `owners[i]` is the polygon index of segment i. Returns a bool array.
    """
    if count == 0:
        return np.zeros(0, dtype=bool)
    y1, y2 = segments[:, 1], segments[:, 3]
    x1, x2 = segments[:, 0], segments[:, 2]
    straddles = (y1 > y) != (y2 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
    crossing = straddles & (x < x_cross)
    return (np.bincount(owners[crossing], minlength=count) % 2).astype(bool)


def wrap_angle(angle_rad: float) -> float:
    """The same angle in (-pi, pi]."""
    wrapped = math.fmod(angle_rad + math.pi, 2.0 * math.pi)
    if wrapped <= 0.0:
        wrapped += 2.0 * math.pi
    return wrapped - math.pi
