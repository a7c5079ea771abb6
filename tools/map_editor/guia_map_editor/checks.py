"""Checks run while editing: what is wrong with a map and a tour, in words and places.

Each problem is an :class:`Issue` naming the item (a case, an obstacle, a tour goal or
the map itself), a level (``error``: the map service or the robot cannot use it;
``warning``: usable but probably not meant) and the points to mark on the canvas.
Reachability is not here: it needs the planner (see ``planner.py``).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import Any

from .geometry import Where, cross, locate, self_crossings, signed_area
from .model import MapDoc, Point, Tour
from .xmltree import format_number

ERROR = "error"
WARNING = "warning"


@dataclass
class Issue:
    level: str
    code: str
    message: str
    # "map", "case", "obstacle", "beacon" or "goal", and the index in its list (None for "map").
    kind: str
    index: int | None = None
    # Places to mark on the canvas, in map units.
    marks: list[Point] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        return {
            "level": self.level,
            "code": self.code,
            "message": self.message,
            "kind": self.kind,
            "index": self.index,
            "marks": [list(p) for p in self.marks],
        }


def _xy(p: Point) -> str:
    return f"({format_number(round(p[0], 1))}, {format_number(round(p[1], 1))})"


def _edge(i: int, n: int) -> str:
    """Edge i (from vertex i to i+1, 0-based) as the person sees it: 1-based vertex numbers."""
    return f"{i + 1}-{(i + 1) % n + 1}"


def _collinear(points: list[Point]) -> bool:
    a = points[0]
    b = next((p for p in points if p != a), None)
    return b is None or all(cross(a, b, p) == 0 for p in points)


def _polygon_issues(
    points: list[Point], doc: MapDoc, name: str, kind: str, index: int
) -> list[Issue]:
    issues: list[Issue] = []

    def add(code: str, message: str, marks: list[Point] | None = None) -> None:
        issues.append(Issue(ERROR, code, f"{name}: {message}", kind, index, marks or []))

    n = len(points)
    if n < 3:
        add(
            "too_few_points",
            f"has {n} point{'s' if n != 1 else ''}; a polygon needs at least 3",
            list(points),
        )
        return issues
    if _collinear(points):
        add("zero_area", "has no area (all its points lie on one line)", list(points))
        return issues
    seen: dict[Point, int] = {}
    for i, p in enumerate(points):
        if p in seen:
            j = seen[p]
            if i == j + 1 or (j == 0 and i == n - 1):
                add(
                    "repeated_vertex",
                    f"vertices {j + 1} and {i + 1} are the same point {_xy(p)}",
                    [p],
                )
            else:
                add("self_intersection", f"vertices {j + 1} and {i + 1} meet at {_xy(p)}", [p])
        else:
            seen[p] = i
    repeated = {p for p in points if points.count(p) > 1}
    for i, j, hit in self_crossings(points):
        if hit in repeated:
            continue  # already said: the same vertex twice
        add(
            "self_intersection",
            f"crosses itself: edge {_edge(i, n)} meets edge {_edge(j, n)} at {_xy(hit)}",
            [hit],
        )
    if signed_area(points) == 0 and not issues:
        add("zero_area", "has no area (its parts cancel out)", list(points))
    outside = [
        (i, p)
        for i, p in enumerate(points)
        if not (0 <= p[0] <= doc.ancho and 0 <= p[1] <= doc.alto)
    ]
    if outside:
        listed = ", ".join(f"{i + 1} {_xy(p)}" for i, p in outside[:4])
        more = f" and {len(outside) - 4} more" if len(outside) > 4 else ""
        add(
            "outside_map",
            f"vertex {listed}{more} outside the map (0..{format_number(doc.ancho)} x "
            f"0..{format_number(doc.alto)})",
            [p for _, p in outside],
        )
    return issues


def check_map(doc: MapDoc) -> list[Issue]:
    """Every problem of the map alone."""
    issues: list[Issue] = []
    for name in ("ancho", "alto", "pxcm"):
        if getattr(doc, name) <= 0:
            issues.append(Issue(ERROR, "bad_attribute", f"map {name} must be > 0", "map"))
    if doc.pared < 0:
        issues.append(Issue(ERROR, "bad_attribute", "map pared must be >= 0", "map"))
    elif doc.pxcm > 0 and 2 * doc.wall_units() >= min(doc.ancho, doc.alto) > 0:
        issues.append(
            Issue(
                ERROR, "bad_attribute", "map wall band (pared) leaves no free space inside", "map"
            )
        )
    if not doc.id.strip():
        issues.append(Issue(ERROR, "bad_attribute", "map id is empty", "map"))
    ids = Counter(c.id for c in doc.cases)
    for i, case in enumerate(doc.cases):
        name = f"case '{case.id}'" if case.id else f"case {i + 1}"
        if not case.id.strip():
            issues.append(
                Issue(
                    ERROR, "empty_id", f"{name} has no id (tours refer to cases by id)", "case", i
                )
            )
        elif ids[case.id] > 1:
            issues.append(
                Issue(
                    ERROR,
                    "duplicate_id",
                    f"{name}: the id is used by {ids[case.id]} cases",
                    "case",
                    i,
                )
            )
        issues.extend(_polygon_issues(case.points, doc, name, "case", i))
    for i, obstacle in enumerate(doc.obstacles):
        name = f"obstacle {i + 1}" + (f" '{obstacle.id}'" if obstacle.id else "")
        issues.extend(_polygon_issues(obstacle.points, doc, name, "obstacle", i))
    issues.extend(_beacon_issues(doc))
    return issues


def _named_polygons(doc: MapDoc) -> list[tuple[str, list[Point]]]:
    return [(f"case '{c.id}'", c.points) for c in doc.cases] + [
        (f"obstacle {i + 1}" + (f" '{o.id}'" if o.id else ""), o.points)
        for i, o in enumerate(doc.obstacles)
    ]


def _beacon_issues(doc: MapDoc) -> list[Issue]:
    """What the map service refuses of a beacon: no id, a repeated id, outside the map,
    inside a case or an obstacle."""
    issues: list[Issue] = []
    ids = Counter(b.id for b in doc.beacons)
    polygons = [(name, pts) for name, pts in _named_polygons(doc) if len(pts) >= 3]
    for i, beacon in enumerate(doc.beacons):
        p = (beacon.x, beacon.y)
        name = f"beacon '{beacon.id}'" if beacon.id.strip() else f"beacon {i + 1}"

        def add(code: str, message: str, name: str = name, i: int = i, p: Point = p) -> None:
            issues.append(Issue(ERROR, code, f"{name}: {message}", "beacon", i, [p]))

        if not beacon.id.strip():
            add("empty_id", "has no id")
        elif ids[beacon.id] > 1:
            add("duplicate_id", f"the id is used by {ids[beacon.id]} beacons")
        if not (0 <= beacon.x <= doc.ancho and 0 <= beacon.y <= doc.alto):
            add("beacon_outside_map", f"{_xy(p)} is outside the map")
            continue
        for poly_name, points in polygons:
            if locate(p, points) is Where.INSIDE:
                add("beacon_in_obstacle", f"{_xy(p)} is inside {poly_name}")
    return issues


def check_tour(tour: Tour, doc: MapDoc, *, sound_ids: list[str] | None = None) -> list[Issue]:
    """Problems of the tour on this map (goals outside, in an obstacle, unknown sounds...)."""
    issues: list[Issue] = []
    case_ids = {c.id for c in doc.cases}
    goal_ids = Counter(g.id for g in tour.goals)
    wall = doc.wall_units()
    named = _named_polygons(doc)
    # Bounding boxes first: a goal is tested exactly only against the few that hold it.
    polygons = [
        (name, pts, min(x for x, _ in pts), min(y for _, y in pts),
         max(x for x, _ in pts), max(y for _, y in pts))
        for name, pts in named
        if len(pts) >= 3
    ]  # fmt: skip
    for i, goal in enumerate(tour.goals):
        name = f"tour goal {i + 1} '{goal.id}'"
        p = (goal.x, goal.y)

        def add(
            level: str, code: str, message: str, name: str = name, i: int = i, p: Point = p
        ) -> None:
            issues.append(Issue(level, code, f"{name}: {message}", "goal", i, [p]))

        if not goal.id.strip():
            add(ERROR, "empty_id", "has no id")
        elif goal_ids[goal.id] > 1:
            add(WARNING, "duplicate_id", f"the id is used by {goal_ids[goal.id]} goals")
        if not (0 <= goal.x <= doc.ancho and 0 <= goal.y <= doc.alto):
            add(ERROR, "goal_outside_map", f"{_xy(p)} is outside the map")
            continue
        if not (wall <= goal.x <= doc.ancho - wall and wall <= goal.y <= doc.alto - wall):
            add(WARNING, "goal_in_wall", f"{_xy(p)} lies in the wall band (pared)")
        for poly_name, points, x0, y0, x1, y1 in polygons:
            if not (x0 <= p[0] <= x1 and y0 <= p[1] <= y1):
                continue
            if locate(p, points) is not Where.OUTSIDE:
                add(ERROR, "goal_in_obstacle", f"{_xy(p)} is inside {poly_name}")
        if goal.tipo == "vitrina" and goal.id not in case_ids:
            add(WARNING, "unknown_case", "is of type vitrina but no case of the map has that id")
        if sound_ids is not None and goal.sonido and goal.sonido not in sound_ids:
            add(WARNING, "unknown_sound", f"sound '{goal.sonido}' is not in the sound list")
        if goal.tiempo_salida < 0:
            add(
                WARNING,
                "negative_leave_time",
                "tiempo_salida is negative (the wait after the action)",
            )
    return issues


def check_all(doc: MapDoc, tour: Tour | None, *, sound_ids: list[str] | None = None) -> list[Issue]:
    issues = check_map(doc)
    if tour is not None:
        issues.extend(check_tour(tour, doc, sound_ids=sound_ids))
    return issues
