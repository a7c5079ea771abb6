"""Read and write the seed's map, tour and sound-list XML (docs/formats.md).

Reading is strict about structure (malformed XML, a wrong root, a missing or
non-numeric required attribute: an XmlFileError naming file, line and element) and
lenient about content: a polygon with two points or one that crosses itself still
loads, so the editor can show it and the person can fix it; the checks flag it.
Unknown elements and attributes are warnings, because they are not kept on save.

Comments are kept where a person would expect them: the file's header (before the root
element) and the comments just before a case, an obstacle or a tour goal, which travel
with that item when it is moved, reordered or converted. Other comments are warnings.
"""

from __future__ import annotations

import math

from .model import Beacon, Case, MapDoc, Obstacle, Point, Tour, TourGoal
from .xmltree import (
    COMMENT,
    Element,
    XmlFileError,
    comment_xml,
    escape_attr,
    format_number,
    parse_document,
)

MAP_ATTRS = ("id", "ruta", "ancho", "alto", "pxcm", "pared")
BEACON_ATTRS = ("id", "x", "y")
# `vidrio` as the map service and the simulator read it (any case).
_TRUE = ("true", "1", "si", "sí")
_FALSE = ("false", "0", "no")
GOAL_ATTRS = ("id", "x", "y", "sonido", "tipo", "tiempo_accion", "tiempo_salida")


class _Reader:
    def __init__(self, path: str):
        self.path = path
        self.warnings: list[str] = []

    def warn(self, element: Element, message: str) -> None:
        self.warnings.append(f"{self.path}:{element.line}: <{element.tag}>: {message}")

    def fail(self, element: Element, message: str) -> XmlFileError:
        return XmlFileError(self.path, element.line, message, element=element.tag)

    def known_attrs(self, element: Element, known: tuple[str, ...]) -> None:
        for name in element.attrs:
            if name not in known:
                self.warn(
                    element, f'unknown attribute {name}="{element.attrs[name]}" is not kept on save'
                )

    def text(self, element: Element, name: str, default: str | None = None) -> str:
        if name in element.attrs:
            return element.attrs[name]
        if default is None:
            raise self.fail(element, f"missing attribute {name}")
        return default

    def number(self, element: Element, name: str, default: float | None = None) -> float:
        if name not in element.attrs:
            if default is None:
                raise self.fail(element, f"missing attribute {name}")
            return default
        raw = element.attrs[name]
        try:
            value = float(raw.strip())
        except ValueError:
            raise self.fail(element, f'attribute {name}="{raw}" is not a number') from None
        if not math.isfinite(value):
            raise self.fail(element, f'attribute {name}="{raw}" is not a finite number')
        return value

    def flag(self, element: Element, name: str) -> bool:
        """An optional yes/no attribute (absent: no); anything but true/false, 1/0, si/no
        (any case) is an error, never a silent no."""
        raw = element.attrs.get(name)
        if raw is None:
            return False
        word = raw.strip().lower()
        if word in _TRUE or word in _FALSE:
            return word in _TRUE
        raise self.fail(element, f'attribute {name}="{raw}" is not true/false (1/0, si/no)')

    def orphan(self, comment: Element, where: str) -> None:
        self.warnings.append(f"{self.path}:{comment.line}: a comment {where} is not kept on save")

    def items(self, section: Element, tag: str) -> list[tuple[Element, list[str]]]:
        """The ``tag`` children of ``section``, each with the comments just before it."""
        found: list[tuple[Element, list[str]]] = []
        pending: list[Element] = []
        for child in section.children:
            if child.tag == COMMENT:
                pending.append(child)
            elif child.tag != tag:
                self.warn(child, f"unknown element inside <{section.tag}> is not kept on save")
                for c in pending:
                    self.orphan(c, f"before an unknown <{child.tag}>")
                pending = []
            else:
                found.append((child, [c.text for c in pending]))
                pending = []
        for c in pending:
            self.orphan(c, f"at the end of <{section.tag}>")
        return found

    def points(self, element: Element) -> list[Point]:
        points: list[Point] = []
        for child in element.children:
            if child.tag == COMMENT:
                self.orphan(child, f"inside <{element.tag}>")
                continue
            if child.tag != "punto":
                self.warn(child, f"unknown element inside <{element.tag}> is not kept on save")
                continue
            self.known_attrs(child, ("x", "y"))
            points.append((self.number(child, "x"), self.number(child, "y")))
        return points

    def no_text(self, element: Element) -> None:
        if element.text.strip():
            self.warn(element, f"text {element.text.strip()[:40]!r} is ignored")


def parse_map(data: bytes, path: str) -> tuple[MapDoc, list[str]]:
    """Parse a map file's bytes; returns the map and the warnings (unknown parts)."""
    document = parse_document(data, path)
    reader = _Reader(path)
    root = document.root
    if root.tag != "mapa":
        raise reader.fail(root, "the root element must be <mapa>")
    reader.known_attrs(root, MAP_ATTRS)
    doc = MapDoc(
        id=reader.text(root, "id"),
        ruta=reader.text(root, "ruta", ""),
        ancho=reader.number(root, "ancho"),
        alto=reader.number(root, "alto"),
        pxcm=reader.number(root, "pxcm"),
        pared=reader.number(root, "pared", 0.0),
        doctype=document.doctype_system,
        comments=list(document.prolog_comments),
    )
    if "pared" not in root.attrs:
        reader.warn(root, "missing attribute pared: taking 0 (no wall band)")
    if document.has_internal_subset:
        reader.warn(root, "the DOCTYPE's internal subset is not kept on save")
    for line in document.trailing_comment_lines:
        reader.warnings.append(f"{path}:{line}: a comment after </mapa> is not kept on save")
    reader.no_text(root)
    for section in root.children:
        if section.tag == COMMENT:
            reader.orphan(section, "between the sections of <mapa>")
            continue
        reader.no_text(section)
        if section.tag == "objetivos":
            reader.known_attrs(section, ())
            for child, comments in reader.items(section, "objetivo"):
                reader.known_attrs(child, ("id", "vidrio"))
                doc.cases.append(
                    Case(
                        id=reader.text(child, "id"),
                        points=reader.points(child),
                        comments=comments,
                        glass=reader.flag(child, "vidrio"),
                    )
                )
        elif section.tag == "obstaculos":
            reader.known_attrs(section, ())
            for child, comments in reader.items(section, "obstaculo"):
                reader.known_attrs(child, ("id", "vidrio"))
                doc.obstacles.append(
                    Obstacle(
                        points=reader.points(child),
                        id=reader.text(child, "id", ""),
                        comments=comments,
                        glass=reader.flag(child, "vidrio"),
                    )
                )
        elif section.tag == "balizas":
            reader.known_attrs(section, ())
            for child, comments in reader.items(section, "baliza"):
                reader.known_attrs(child, BEACON_ATTRS)
                for c in child.children:
                    reader.warn(c, "unknown element inside <baliza> is not kept on save")
                doc.beacons.append(
                    Beacon(
                        id=reader.text(child, "id"),
                        x=reader.number(child, "x"),
                        y=reader.number(child, "y"),
                        comments=comments,
                    )
                )
        else:
            reader.warn(section, "unknown element inside <mapa> is not kept on save")
    return doc, reader.warnings


def parse_tour(data: bytes, path: str) -> tuple[Tour, list[str]]:
    """Parse a tour file's bytes (the seed's ``mapaGuia.xml``)."""
    document = parse_document(data, path)
    reader = _Reader(path)
    root = document.root
    if root.tag != "guia":
        raise reader.fail(root, "the root element must be <guia>")
    reader.known_attrs(root, ("id",))
    reader.no_text(root)
    tour = Tour(id=reader.text(root, "id", ""), comments=list(document.prolog_comments))
    if "id" not in root.attrs:
        reader.warn(root, "missing attribute id")
    for line in document.trailing_comment_lines:
        reader.warnings.append(f"{path}:{line}: a comment after </guia> is not kept on save")
    for child, comments in reader.items(root, "objetivo"):
        reader.known_attrs(child, GOAL_ATTRS)
        for c in child.children:
            if c.tag == COMMENT:
                reader.orphan(c, "inside <objetivo>")
            else:
                reader.warn(c, "unknown element inside <objetivo> is not kept on save")
        tour.goals.append(
            TourGoal(
                id=reader.text(child, "id"),
                x=reader.number(child, "x"),
                y=reader.number(child, "y"),
                sonido=reader.text(child, "sonido", ""),
                tipo=reader.text(child, "tipo", "paso"),
                tiempo_accion=reader.number(child, "tiempo_accion", 0.0),
                tiempo_salida=reader.number(child, "tiempo_salida", 0.0),
                comments=comments,
            )
        )
    return tour, reader.warnings


def parse_sound_ids(data: bytes, path: str) -> list[str]:
    """The ids of a sound list (the seed's ``sonidos.xml``), for hints and checks."""
    root = parse_document(data, path).root
    if root.tag != "sonidos":
        raise XmlFileError(path, root.line, "the root element must be <sonidos>", element=root.tag)
    return [c.attrs["id"] for c in root.elements() if c.tag == "sonido" and "id" in c.attrs]


def _points_xml(points: list[Point], indent: str) -> list[str]:
    return [f'{indent}<punto x="{format_number(x)}" y="{format_number(y)}"/>' for x, y in points]


def _comments_xml(comments: list[str], indent: str) -> list[str]:
    return [indent + comment_xml(c) for c in comments]


def write_map(doc: MapDoc) -> bytes:
    """The map in the seed's layout (Fig 37), UTF-8, ending with a newline."""
    lines = ['<?xml version="1.0" encoding="UTF-8"?>']
    if doc.doctype:
        lines.append(f'<!DOCTYPE mapa SYSTEM "{escape_attr(doc.doctype)}">')
    lines.extend(_comments_xml(doc.comments, ""))
    attrs = (
        f'id="{escape_attr(doc.id)}" ruta="{escape_attr(doc.ruta)}" '
        f'ancho="{format_number(doc.ancho)}" alto="{format_number(doc.alto)}" '
        f'pxcm="{format_number(doc.pxcm)}" pared="{format_number(doc.pared)}"'
    )
    lines.append(f"<mapa {attrs}>")
    lines.append("  <objetivos>")
    for case in doc.cases:
        lines.extend(_comments_xml(case.comments, "    "))
        glass = ' vidrio="true"' if case.glass else ""
        lines.append(f'    <objetivo id="{escape_attr(case.id)}"{glass}>')
        lines.extend(_points_xml(case.points, "      "))
        lines.append("    </objetivo>")
    lines.append("  </objetivos>")
    lines.append("  <obstaculos>")
    for obstacle in doc.obstacles:
        lines.extend(_comments_xml(obstacle.comments, "    "))
        attrs = f' id="{escape_attr(obstacle.id)}"' if obstacle.id else ""
        attrs += ' vidrio="true"' if obstacle.glass else ""
        lines.append(f"    <obstaculo{attrs}>")
        lines.extend(_points_xml(obstacle.points, "      "))
        lines.append("    </obstaculo>")
    lines.append("  </obstaculos>")
    if doc.beacons:  # ours, additive: a map without beacons stays the seed's layout
        lines.append("  <balizas>")
        for b in doc.beacons:
            lines.extend(_comments_xml(b.comments, "    "))
            lines.append(
                f'    <baliza id="{escape_attr(b.id)}" x="{format_number(b.x)}" '
                f'y="{format_number(b.y)}"/>'
            )
        lines.append("  </balizas>")
    lines.append("</mapa>")
    return ("\n".join(lines) + "\n").encode("utf-8")


def write_tour(tour: Tour) -> bytes:
    """The tour in the seed's layout (``mapaGuia.xml``): one element per goal, file order."""
    lines = ['<?xml version="1.0" encoding="UTF-8"?>']
    lines.extend(_comments_xml(tour.comments, ""))
    lines.append(f'<guia id="{escape_attr(tour.id)}">')
    for g in tour.goals:
        lines.extend(_comments_xml(g.comments, "  "))
        lines.append(
            f'  <objetivo id="{escape_attr(g.id)}" x="{format_number(g.x)}" '
            f'y="{format_number(g.y)}" sonido="{escape_attr(g.sonido)}" '
            f'tipo="{escape_attr(g.tipo)}" tiempo_accion="{format_number(g.tiempo_accion)}" '
            f'tiempo_salida="{format_number(g.tiempo_salida)}"/>'
        )
    lines.append("</guia>")
    return ("\n".join(lines) + "\n").encode("utf-8")
