"""The seed's map XML (`<mapa>`), loaded into metres.

Format (docs/formats.md, "Map"): coordinates in map units,
`pxcm` map units per centimetre, `pared` the wall band inside the map
border in centimetres. Every `objetivo` (an exhibit case) is an obstacle
too; its id names it for the tour. The file's y axis is kept (y up in the
"map" frame), so a point converts as `units / pxcm / 100` metres.

`vidrio="true"` on an `obstaculo` or `objetivo` makes it a glass case: a
body for collisions, invisible to the range sensors (the map service's
parser reads the same flag: true/false, 1/0, si/no, any case). An optional
`<balizas><baliza id="b1" x=".." y=".."/></balizas>` places range beacons
(map units, like the polygons' points).

A malformed file raises `MapError` naming the file, the line and the
element or attribute at fault; nothing is half loaded.
"""

from __future__ import annotations

import xml.parsers.expat
from dataclasses import dataclass, field
from pathlib import Path


class MapError(ValueError):
    """A map file that cannot be used, with file and line in the message."""


@dataclass(frozen=True)
class MapPolygon:
    """One obstacle polygon in metres; `exhibit_id` is set for an `objetivo`."""

    points_m: tuple[tuple[float, float], ...]
    exhibit_id: str = ""
    glass: bool = False


@dataclass(frozen=True)
class MapBeacon:
    """A range beacon at a known place, in metres."""

    beacon_id: str
    x_m: float
    y_m: float


@dataclass(frozen=True)
class MapModel:
    """A loaded map: extent, wall band and obstacle polygons, all in metres."""

    map_id: str
    width_m: float
    height_m: float
    wall_m: float
    polygons: tuple[MapPolygon, ...] = field(default=())
    beacons: tuple[MapBeacon, ...] = field(default=())

    @property
    def exhibits(self) -> tuple[MapPolygon, ...]:
        return tuple(p for p in self.polygons if p.exhibit_id)

    def free_box_m(self) -> tuple[float, float, float, float]:
        """The inside of the wall band: (x_min, y_min, x_max, y_max)."""
        return (self.wall_m, self.wall_m, self.width_m - self.wall_m, self.height_m - self.wall_m)


@dataclass
class _Element:
    tag: str
    attrs: dict[str, str]
    line: int
    children: list[_Element] = field(default_factory=list)


def _parse_tree(text: str | bytes, source: str) -> _Element:
    parser = xml.parsers.expat.ParserCreate()
    stack: list[_Element] = []
    root: list[_Element] = []

    def start(tag: str, attrs: dict[str, str]) -> None:
        element = _Element(tag, dict(attrs), parser.CurrentLineNumber)
        if stack:
            stack[-1].children.append(element)
        else:
            root.append(element)
        stack.append(element)

    def end(_tag: str) -> None:
        stack.pop()

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    try:
        parser.Parse(text, True)
    except xml.parsers.expat.ExpatError as exc:
        raise MapError(
            f"{source}:{exc.lineno}: malformed XML: {xml.parsers.expat.ErrorString(exc.code)}"
        ) from None
    return root[0]


def _number(element: _Element, name: str, source: str, *, positive: bool = False) -> float:
    raw = element.attrs.get(name)
    where = f"{source}:{element.line}: <{element.tag}>"
    if raw is None:
        raise MapError(f"{where}: missing attribute '{name}'")
    try:
        value = float(raw)
    except ValueError:
        raise MapError(f"{where}: attribute '{name}'={raw!r} is not a number") from None
    if value != value or value in (float("inf"), float("-inf")):
        raise MapError(f"{where}: attribute '{name}'={raw!r} is not finite")
    if positive and value <= 0:
        raise MapError(f"{where}: attribute '{name}'={raw!r} must be > 0")
    return value


def _flag(element: _Element, name: str, source: str) -> bool:
    """A boolean attribute, false when absent (the map service's parse_flag, in Rust)."""
    raw = element.attrs.get(name)
    if raw is None:
        return False
    value = raw.strip().lower()
    if value in ("true", "1", "si", "sí"):
        return True
    if value in ("false", "0", "no"):
        return False
    raise MapError(
        f"{source}:{element.line}: <{element.tag}>: attribute '{name}'={raw!r} "
        "is not a boolean (true/false, 1/0, si/no)"
    )


def _beacons(
    section: _Element, metres_per_unit: float, source: str, beacons: list[MapBeacon]
) -> None:
    """The `<baliza>` of a `<balizas>` section, appended to `beacons`."""
    for item in section.children:
        if item.tag != "baliza":
            raise MapError(
                f"{source}:{item.line}: unexpected <{item.tag}> in <balizas> (expected <baliza>)"
            )
        beacon_id = item.attrs.get("id", "").strip()
        if not beacon_id:
            raise MapError(f"{source}:{item.line}: <baliza> without an 'id'")
        if any(b.beacon_id == beacon_id for b in beacons):
            raise MapError(f"{source}:{item.line}: <baliza> id {beacon_id!r} given twice")
        x = _number(item, "x", source) * metres_per_unit
        y = _number(item, "y", source) * metres_per_unit
        beacons.append(MapBeacon(beacon_id, x, y))


def _polygon(element: _Element, metres_per_unit: float, source: str) -> MapPolygon:
    points: list[tuple[float, float]] = []
    for child in element.children:
        if child.tag != "punto":
            raise MapError(f"{source}:{child.line}: unexpected <{child.tag}> in <{element.tag}>")
        x = _number(child, "x", source) * metres_per_unit
        y = _number(child, "y", source) * metres_per_unit
        points.append((x, y))
    if len(points) >= 2 and points[0] == points[-1]:
        points.pop()
    if len(points) < 3:
        raise MapError(
            f"{source}:{element.line}: <{element.tag}> has {len(points)} distinct points, "
            "a polygon needs at least 3"
        )
    exhibit_id = ""
    if element.tag == "objetivo":
        exhibit_id = element.attrs.get("id", "").strip()
        if not exhibit_id:
            raise MapError(f"{source}:{element.line}: <objetivo> without an 'id'")
    return MapPolygon(tuple(points), exhibit_id, _flag(element, "vidrio", source))


def parse_map(text: str | bytes, source: str = "<map>") -> MapModel:
    """Parse map XML (text, or bytes honouring the XML encoding declaration).

    `source` names the map in error messages.
    """
    root = _parse_tree(text, source)
    if root.tag != "mapa":
        raise MapError(f"{source}:{root.line}: root element is <{root.tag}>, expected <mapa>")
    pxcm = _number(root, "pxcm", source, positive=True)
    metres_per_unit = 1.0 / pxcm / 100.0
    width_m = _number(root, "ancho", source, positive=True) * metres_per_unit
    height_m = _number(root, "alto", source, positive=True) * metres_per_unit
    wall_m = _number(root, "pared", source) / 100.0 if "pared" in root.attrs else 0.0
    if wall_m < 0 or 2 * wall_m >= min(width_m, height_m):
        raise MapError(f"{source}:{root.line}: <mapa> 'pared' leaves no room inside the walls")
    polygons: list[MapPolygon] = []
    beacons: list[MapBeacon] = []
    for section in root.children:
        if section.tag == "balizas":
            _beacons(section, metres_per_unit, source, beacons)
            continue
        if section.tag not in ("objetivos", "obstaculos"):
            raise MapError(f"{source}:{section.line}: unexpected <{section.tag}> in <mapa>")
        item_tag = "objetivo" if section.tag == "objetivos" else "obstaculo"
        for item in section.children:
            if item.tag != item_tag:
                raise MapError(
                    f"{source}:{item.line}: unexpected <{item.tag}> in <{section.tag}> "
                    f"(expected <{item_tag}>)"
                )
            polygons.append(_polygon(item, metres_per_unit, source))
    return MapModel(
        map_id=root.attrs.get("id", ""),
        width_m=width_m,
        height_m=height_m,
        wall_m=wall_m,
        polygons=tuple(polygons),
        beacons=tuple(beacons),
    )


def load_map(path: str | Path) -> MapModel:
    """Read and parse a map file; every failure is a `MapError` naming the file."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise MapError(f"{path}: cannot read map file: {exc.strerror}") from None
    return parse_map(data, str(path))
