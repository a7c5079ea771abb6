"""The editor's domain types: a map and a tour in the seed's units, and their JSON form.

Coordinates stay in map units (``pxcm`` units per centimetre) exactly as the files hold
them; only the reachability check converts to metres for the planner. The JSON form is
what the browser edits and sends back; :func:`map_from_json` and :func:`tour_from_json`
validate it once at the boundary and name the field that is wrong.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

Point = tuple[float, float]


class DocumentError(ValueError):
    """A JSON document from the browser that does not describe a map or a tour."""


@dataclass
class Case:
    """An exhibit case (the seed's ``objetivo``): an obstacle with an id tours refer to."""

    id: str
    points: list[Point]
    # Comments just before it in the file, kept with it.
    comments: list[str] = field(default_factory=list)
    # A glass case (``vidrio="true"``): the range sensors see through it.
    glass: bool = False


@dataclass
class Obstacle:
    """A plain obstacle (the seed's ``obstaculo``); the id is optional, the map service keeps it."""

    points: list[Point]
    id: str = ""
    comments: list[str] = field(default_factory=list)
    glass: bool = False


@dataclass
class Beacon:
    """A range beacon (``<baliza id x y/>`` in ``<balizas>``), in map units."""

    id: str
    x: float
    y: float
    comments: list[str] = field(default_factory=list)


@dataclass
class MapDoc:
    """A map file: its attributes, exhibit cases and obstacles."""

    id: str = "mapa"
    ruta: str = ""
    ancho: float = 8000.0
    alto: float = 5000.0
    pxcm: float = 10.0
    pared: float = 20.0
    cases: list[Case] = field(default_factory=list)
    obstacles: list[Obstacle] = field(default_factory=list)
    beacons: list[Beacon] = field(default_factory=list)
    # System id of a `<!DOCTYPE mapa SYSTEM "...">` line, kept so a round trip keeps it.
    doctype: str | None = None
    # The file's header comments (before <mapa>).
    comments: list[str] = field(default_factory=list)

    def units_per_m(self) -> float:
        return self.pxcm * 100.0

    def wall_units(self) -> float:
        """The wall band (``pared``, in cm) in map units."""
        return self.pared * self.pxcm


@dataclass
class TourGoal:
    """One goal of a tour file, visited in file order; times in seconds."""

    id: str
    x: float
    y: float
    sonido: str = ""
    tipo: str = "paso"
    tiempo_accion: float = 0.0
    tiempo_salida: float = 0.0
    comments: list[str] = field(default_factory=list)


@dataclass
class Tour:
    id: str = "recorrido1"
    goals: list[TourGoal] = field(default_factory=list)
    comments: list[str] = field(default_factory=list)


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise DocumentError(f"{where}: expected a number, got {value!r}")
    if not math.isfinite(value):
        raise DocumentError(f"{where}: expected a finite number, got {value!r}")
    return float(value)


def _text(value: Any, where: str) -> str:
    if not isinstance(value, str):
        raise DocumentError(f"{where}: expected a string, got {value!r}")
    return value


def _object(value: Any, where: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise DocumentError(f"{where}: expected an object, got {type(value).__name__}")
    return value


def _list(value: Any, where: str) -> list[Any]:
    if not isinstance(value, list):
        raise DocumentError(f"{where}: expected a list, got {type(value).__name__}")
    return value


def _points(value: Any, where: str) -> list[Point]:
    points: list[Point] = []
    for i, p in enumerate(_list(value, where)):
        pair = _list(p, f"{where}[{i}]")
        if len(pair) != 2:
            raise DocumentError(f"{where}[{i}]: expected [x, y], got {pair!r}")
        points.append((_number(pair[0], f"{where}[{i}].x"), _number(pair[1], f"{where}[{i}].y")))
    return points


def map_to_json(doc: MapDoc) -> dict[str, Any]:
    return {
        "id": doc.id,
        "ruta": doc.ruta,
        "ancho": doc.ancho,
        "alto": doc.alto,
        "pxcm": doc.pxcm,
        "pared": doc.pared,
        "doctype": doc.doctype,
        "comments": list(doc.comments),
        "cases": [
            {
                "id": c.id,
                "points": [list(p) for p in c.points],
                "comments": list(c.comments),
                "glass": c.glass,
            }
            for c in doc.cases
        ],
        "obstacles": [
            {
                "id": o.id,
                "points": [list(p) for p in o.points],
                "comments": list(o.comments),
                "glass": o.glass,
            }
            for o in doc.obstacles
        ],
        "beacons": [
            {"id": b.id, "x": b.x, "y": b.y, "comments": list(b.comments)} for b in doc.beacons
        ],
    }


def _flag(value: Any, where: str) -> bool:
    if not isinstance(value, bool):
        raise DocumentError(f"{where}: expected true or false, got {value!r}")
    return value


def _comments(value: Any, where: str) -> list[str]:
    return [_text(c, f"{where}[{i}]") for i, c in enumerate(_list(value, where))]


def map_from_json(value: Any) -> MapDoc:
    obj = _object(value, "map")
    doctype = obj.get("doctype")
    cases = []
    for i, c in enumerate(_list(obj.get("cases", []), "map.cases")):
        where = f"map.cases[{i}]"
        c = _object(c, where)
        cases.append(
            Case(
                id=_text(c.get("id"), f"{where}.id"),
                points=_points(c.get("points"), f"{where}.points"),
                comments=_comments(c.get("comments", []), f"{where}.comments"),
                glass=_flag(c.get("glass", False), f"{where}.glass"),
            )
        )
    obstacles = []
    for i, o in enumerate(_list(obj.get("obstacles", []), "map.obstacles")):
        where = f"map.obstacles[{i}]"
        o = _object(o, where)
        obstacles.append(
            Obstacle(
                points=_points(o.get("points"), f"{where}.points"),
                id=_text(o.get("id", ""), f"{where}.id"),
                comments=_comments(o.get("comments", []), f"{where}.comments"),
                glass=_flag(o.get("glass", False), f"{where}.glass"),
            )
        )
    beacons = []
    for i, b in enumerate(_list(obj.get("beacons", []), "map.beacons")):
        where = f"map.beacons[{i}]"
        b = _object(b, where)
        beacons.append(
            Beacon(
                id=_text(b.get("id"), f"{where}.id"),
                x=_number(b.get("x"), f"{where}.x"),
                y=_number(b.get("y"), f"{where}.y"),
                comments=_comments(b.get("comments", []), f"{where}.comments"),
            )
        )
    return MapDoc(
        id=_text(obj.get("id"), "map.id"),
        ruta=_text(obj.get("ruta", ""), "map.ruta"),
        ancho=_number(obj.get("ancho"), "map.ancho"),
        alto=_number(obj.get("alto"), "map.alto"),
        pxcm=_number(obj.get("pxcm"), "map.pxcm"),
        pared=_number(obj.get("pared"), "map.pared"),
        cases=cases,
        obstacles=obstacles,
        beacons=beacons,
        doctype=None if doctype is None else _text(doctype, "map.doctype"),
        comments=_comments(obj.get("comments", []), "map.comments"),
    )


def tour_to_json(tour: Tour) -> dict[str, Any]:
    return {
        "id": tour.id,
        "comments": list(tour.comments),
        "goals": [
            {
                "id": g.id,
                "x": g.x,
                "y": g.y,
                "sonido": g.sonido,
                "tipo": g.tipo,
                "tiempo_accion": g.tiempo_accion,
                "tiempo_salida": g.tiempo_salida,
                "comments": list(g.comments),
            }
            for g in tour.goals
        ],
    }


def tour_from_json(value: Any) -> Tour:
    obj = _object(value, "tour")
    goals = []
    for i, g in enumerate(_list(obj.get("goals", []), "tour.goals")):
        where = f"tour.goals[{i}]"
        g = _object(g, where)
        goals.append(
            TourGoal(
                id=_text(g.get("id"), f"{where}.id"),
                x=_number(g.get("x"), f"{where}.x"),
                y=_number(g.get("y"), f"{where}.y"),
                sonido=_text(g.get("sonido", ""), f"{where}.sonido"),
                tipo=_text(g.get("tipo", "paso"), f"{where}.tipo"),
                tiempo_accion=_number(g.get("tiempo_accion", 0.0), f"{where}.tiempo_accion"),
                tiempo_salida=_number(g.get("tiempo_salida", 0.0), f"{where}.tiempo_salida"),
                comments=_comments(g.get("comments", []), f"{where}.comments"),
            )
        )
    return Tour(
        id=_text(obj.get("id"), "tour.id"),
        goals=goals,
        comments=_comments(obj.get("comments", []), "tour.comments"),
    )
