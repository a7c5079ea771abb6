"""Plane geometry the checks need: segment crossings, point in polygon, area.

Exact predicates on floats (the seed's coordinates are integers in map units), no
tolerance: two edges that touch at one point do touch.
"""

from __future__ import annotations

from enum import Enum

from .model import Point


def cross(o: Point, a: Point, b: Point) -> float:
    """Twice the signed area of triangle o-a-b: > 0 counter-clockwise, 0 collinear."""
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _on_segment(p: Point, a: Point, b: Point) -> bool:
    """``p`` collinear with a-b lies within its bounding box."""
    return min(a[0], b[0]) <= p[0] <= max(a[0], b[0]) and min(a[1], b[1]) <= p[1] <= max(a[1], b[1])


def segment_intersection(a: Point, b: Point, c: Point, d: Point) -> Point | None:
    """A point shared by segments a-b and c-d (crossing, touching or overlapping), or None.

    >>> segment_intersection((0, 0), (2, 2), (0, 2), (2, 0))
    (1.0, 1.0)
    >>> segment_intersection((0, 0), (1, 0), (0, 1), (1, 1)) is None
    True
    """
    d1 = cross(c, d, a)
    d2 = cross(c, d, b)
    d3 = cross(a, b, c)
    d4 = cross(a, b, d)
    if ((d1 > 0 > d2) or (d1 < 0 < d2)) and ((d3 > 0 > d4) or (d3 < 0 < d4)):
        t = d1 / (d1 - d2)
        return (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]))
    for value, p, s0, s1 in ((d1, a, c, d), (d2, b, c, d), (d3, c, a, b), (d4, d, a, b)):
        if value == 0 and _on_segment(p, s0, s1):
            return (float(p[0]), float(p[1]))
    return None


def signed_area(points: list[Point]) -> float:
    """Shoelace area: positive when the vertices run counter-clockwise (y up)."""
    n = len(points)
    total = 0.0
    for i in range(n):
        x0, y0 = points[i]
        x1, y1 = points[(i + 1) % n]
        total += x0 * y1 - x1 * y0
    return total / 2.0


class Where(Enum):
    INSIDE = "inside"
    BOUNDARY = "boundary"
    OUTSIDE = "outside"


def locate(p: Point, polygon: list[Point]) -> Where:
    """Where ``p`` lies relative to a simple polygon (even-odd rule, edges exact).

    >>> locate((1, 1), [(0, 0), (2, 0), (2, 2), (0, 2)]).value
    'inside'
    >>> locate((2, 1), [(0, 0), (2, 0), (2, 2), (0, 2)]).value
    'boundary'
    """
    n = len(polygon)
    inside = False
    x, y = p
    for i in range(n):
        a = polygon[i]
        b = polygon[(i + 1) % n]
        if cross(a, b, p) == 0 and _on_segment(p, a, b):
            return Where.BOUNDARY
        if (a[1] > y) != (b[1] > y):
            x_cross = a[0] + (y - a[1]) * (b[0] - a[0]) / (b[1] - a[1])
            if x < x_cross:
                inside = not inside
    return Where.INSIDE if inside else Where.OUTSIDE


def self_crossings(points: list[Point]) -> list[tuple[int, int, Point]]:
    """Pairs of edges (by index; edge i runs from vertex i to i+1) that meet where they should not.

    Non-adjacent edges must not share any point; adjacent edges must not fold back
    over each other (a spike). Repeated vertices are reported by the caller.
    """
    n = len(points)
    found: list[tuple[int, int, Point]] = []
    if n < 3:
        return found
    for i in range(n):
        a, b = points[i], points[(i + 1) % n]
        c = points[(i + 2) % n]
        # Adjacent edges i and i+1 share vertex b: they overlap only when collinear and
        # the second turns straight back along the first.
        if (
            cross(a, b, c) == 0
            and (a[0] - b[0]) * (c[0] - b[0]) + (a[1] - b[1]) * (c[1] - b[1]) > 0
        ):
            found.append((i, (i + 1) % n, (float(b[0]), float(b[1]))))
        for j in range(i + 2, n):
            if i == 0 and j == n - 1:
                continue  # edges 0 and n-1 are adjacent through vertex 0
            hit = segment_intersection(a, b, points[j], points[(j + 1) % n])
            if hit is not None:
                found.append((i, j, hit))
    return found
