"""Reading and writing the seed's map and tour XML: errors name the line, round trips keep maps."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from guia_map_editor.fileformats import (
    parse_map,
    parse_sound_ids,
    parse_tour,
    write_map,
    write_tour,
)
from guia_map_editor.model import MapDoc, Obstacle, map_from_json, map_to_json
from guia_map_editor.xmltree import XmlFileError

DATA = Path(__file__).parent / "data"
REPO = Path(__file__).resolve().parents[3]


def test_fig37_loads_with_its_cases_and_obstacles():
    doc, warnings = parse_map((DATA / "fig37.xml").read_bytes(), "fig37.xml")
    assert warnings == []
    assert (doc.id, doc.ancho, doc.alto, doc.pxcm, doc.pared) == ("mapaEjemplo", 8000, 5000, 10, 20)
    assert [c.id for c in doc.cases] == ["Vitrina1", "puerta"]
    assert doc.cases[0].points == [(5150, 1070), (6200, 1110), (6140, 1420), (5440, 1410)]
    assert len(doc.obstacles) == 4
    assert doc.obstacles[3].points[1] == (7060, 4250)
    assert doc.doctype == "mapa.dtd"


def test_fig37_as_printed_names_the_unclosed_element_and_both_lines():
    with pytest.raises(XmlFileError) as err:
        parse_map((DATA / "fig37_broken.xml").read_bytes(), "fig37_broken.xml")
    assert err.value.line == 44
    assert err.value.element == "obstaculos"
    assert "opened on line 19" in str(err.value)
    assert str(err.value).startswith("fig37_broken.xml:44:")


@pytest.mark.parametrize(
    ("text", "line", "needle"),
    [
        ('<mapa id="m" ancho="10" alto="10" pxcm="1">\n<obstaculos>\n', 3, "not closed"),
        ('<mapa id="m" ancho="diez" alto="10" pxcm="1"/>', 1, 'ancho="diez" is not a number'),
        ('<mapa id="m" ancho="10" pxcm="1"/>', 1, "missing attribute alto"),
        ('<mapa id="m" ancho="nan" alto="10" pxcm="1"/>', 1, "not a finite number"),
        ('<map id="m"/>', 1, "root element must be <mapa>"),
        (
            '<mapa id="m" ancho="10" alto="10" pxcm="1">\n<obstaculos>\n<obstaculo>\n'
            '<punto x="1"/>\n</obstaculo></obstaculos></mapa>',
            4,
            "missing attribute y",
        ),
        ('<mapa id="m" ancho="10" alto="10" pxcm="1"><objetivos><objetivo>', 1, "not closed"),
        ("", 1, "malformed XML"),
        ('<mapa id="m" ancho="10" alto="10" pxcm="1"></mapa><mapa/>', 1, "junk after"),
    ],
)
def test_bad_maps_are_refused_with_line_and_reason(text, line, needle):
    with pytest.raises(XmlFileError) as err:
        parse_map(text.encode(), "bad.xml")
    assert err.value.line == line
    assert needle in str(err.value)


def test_objetivo_without_id_names_its_line():
    text = b'<mapa id="m" ancho="10" alto="10" pxcm="1">\n<objetivos>\n<objetivo>\n</objetivo>'
    text += b"</objetivos></mapa>"
    with pytest.raises(XmlFileError) as err:
        parse_map(text, "m.xml")
    assert (err.value.line, err.value.element) == (3, "objetivo")
    assert "missing attribute id" in str(err.value)


def test_unknown_parts_and_stray_comments_are_warnings_naming_the_line():
    text = (
        b'<mapa id="m" ancho="10" alto="10" pxcm="1" pared="0" color="red">\n'
        b"<!-- between sections -->\n"
        b"<puertas/>\n"
        b"<obstaculos><obstaculo><punto x='1' y='1' z='0'/><punto x='2' y='1'/>"
        b"<!-- inside --><punto x='2' y='2'/></obstaculo>\n<!-- at the end --></obstaculos>\n"
        b"</mapa>\n<!-- after -->"
    )
    doc, warnings = parse_map(text, "w.xml")
    assert len(doc.obstacles) == 1 and doc.obstacles[0].comments == []
    joined = "\n".join(warnings)
    assert 'w.xml:1: <mapa>: unknown attribute color="red"' in joined
    assert "w.xml:3: <puertas>: unknown element" in joined
    assert 'w.xml:4: <punto>: unknown attribute z="0"' in joined
    assert "w.xml:2: a comment between the sections of <mapa> is not kept" in joined
    assert "w.xml:4: a comment inside <obstaculo> is not kept" in joined
    assert "w.xml:5: a comment at the end of <obstaculos> is not kept" in joined
    assert "w.xml:7: a comment after </mapa> is not kept" in joined


def test_header_and_item_comments_travel_with_the_map():
    text = (
        b'<?xml version="1.0"?>\n<!-- Museo: 30 m x 20 m\n     second line -->\n'
        b'<mapa id="m" ancho="100" alto="100" pxcm="1" pared="0"><objetivos>\n'
        b"<!-- el abaco --><objetivo id='abaco'><punto x='1' y='1'/><punto x='5' y='1'/>"
        b"<punto x='5' y='5'/></objetivo></objetivos><obstaculos>"
        b"<!-- muro -->\n<!-- norte -->\n<obstaculo><punto x='10' y='10'/><punto x='50' y='10'/>"
        b"<punto x='50' y='50'/></obstaculo></obstaculos></mapa>"
    )
    doc, warnings = parse_map(text, "c.xml")
    assert warnings == []
    assert doc.comments == [" Museo: 30 m x 20 m\n     second line "]
    assert doc.cases[0].comments == [" el abaco "]
    assert doc.obstacles[0].comments == [" muro ", " norte "]
    # Reordered (as the editor may do), the comments stay with their items.
    doc.obstacles.insert(0, Obstacle(points=[(60, 60), (70, 60), (70, 70)]))
    written = write_map(doc).decode()
    assert written.index("<!-- muro -->") > written.index('<punto x="70" y="70"/>')
    assert written.splitlines()[1] == "<!-- Museo: 30 m x 20 m"
    again, _ = parse_map(written.encode(), "c2.xml")
    assert map_to_json(again) == map_to_json(doc)


def test_comments_from_the_page_cannot_break_the_xml():
    doc = MapDoc(comments=["a -- b", "ends with -"])
    text = write_map(doc)
    back, _ = parse_map(text, "x.xml")
    assert back.comments == ["a - - b", "ends with - "]


def test_missing_pared_defaults_to_zero_with_a_warning():
    doc, warnings = parse_map(b'<mapa id="m" ancho="10" alto="10" pxcm="1"/>', "p.xml")
    assert doc.pared == 0
    assert any("pared" in w for w in warnings)


def test_degenerate_polygons_still_load_so_they_can_be_fixed():
    text = (
        b'<mapa id="m" ancho="100" alto="100" pxcm="1" pared="0"><obstaculos>'
        b"<obstaculo><punto x='1' y='1'/><punto x='5' y='5'/></obstaculo>"
        b"</obstaculos></mapa>"
    )
    doc, _ = parse_map(text, "d.xml")
    assert doc.obstacles[0].points == [(1, 1), (5, 5)]


def _equivalent(a: MapDoc, b: MapDoc) -> None:
    assert map_to_json(a) == map_to_json(b)


# The seed's Fig 37 exactly as printed (no </obstaculos>): kept broken on purpose.
SHIPPED_BROKEN = REPO / "maps" / "mapaEjemplo" / "map_fig37_original.xml"


def _shipped_maps() -> list[Path]:
    return sorted(
        p
        for p in (REPO / "maps").glob("*/*.xml")
        if p.name.startswith("map") and p != SHIPPED_BROKEN
    )


def test_shipped_fig37_original_is_refused_naming_line_44():
    # A tracked file: missing is a failure (read_bytes raises), never a skip.
    with pytest.raises(XmlFileError) as err:
        parse_map(SHIPPED_BROKEN.read_bytes(), "maps/mapaEjemplo/map_fig37_original.xml")
    assert err.value.line == 44 and "<obstaculos> opened on line 19" in str(err.value)


@pytest.mark.parametrize(
    "path",
    [DATA / "fig37.xml", *_shipped_maps()],
    ids=lambda p: f"{p.parent.name}/{p.name}",
)
def test_round_trip_keeps_every_polygon_and_goal(path):
    original, _ = parse_map(path.read_bytes(), str(path))
    written = write_map(original)
    again, warnings = parse_map(written, "written.xml")
    _equivalent(original, again)
    assert warnings == []
    # The written file is the same text when written twice (stable, diff-friendly).
    assert write_map(again) == written
    # An independent reader sees the same polygons.
    root = ET.fromstring(written)
    cases = [
        (o.get("id"), [(float(p.get("x")), float(p.get("y"))) for p in o])
        for o in root.iter("objetivo")
    ]
    assert cases == [(c.id, c.points) for c in original.cases]
    assert len(list(root.iter("obstaculo"))) == len(original.obstacles)


def test_shipped_tours_round_trip():
    tours = sorted((REPO / "maps").glob("*/tour*.xml")) + [DATA / "fig37_tour.xml"]
    for path in tours:
        tour, _ = parse_tour(path.read_bytes(), str(path))
        again, warnings = parse_tour(write_tour(tour), "t.xml")
        assert again == tour, path
        assert warnings == []


def test_written_map_matches_the_seed_layout():
    doc = map_from_json(
        {
            "id": "sala & <1>",
            "ancho": 6000,
            "alto": 2000.5,
            "pxcm": 10,
            "pared": 0,
            "cases": [{"id": 'V"1', "points": [[1, 2], [3.25, 2], [3, 4]]}],
            "obstacles": [{"points": [[800, 500], [5200, 500], [5200, 1500]]}],
        }
    )
    text = write_map(doc).decode()
    assert text.splitlines()[:5] == [
        '<?xml version="1.0" encoding="UTF-8"?>',
        '<mapa id="sala &amp; &lt;1&gt;" ruta="" ancho="6000" alto="2000.5" pxcm="10" pared="0">',
        "  <objetivos>",
        '    <objetivo id="V&quot;1">',
        '      <punto x="1" y="2"/>',
    ]
    assert '<punto x="3.25" y="2"/>' in text
    back, _ = parse_map(text.encode(), "x.xml")
    assert back.id == "sala & <1>" and back.cases[0].id == 'V"1'


def test_obstacle_ids_are_kept():
    doc = MapDoc(obstacles=[Obstacle(points=[(0, 0), (1, 0), (1, 1)], id="columna")])
    back, warnings = parse_map(write_map(doc), "o.xml")
    assert back.obstacles[0].id == "columna" and warnings == []


def test_tour_defaults_and_errors():
    tour, _ = parse_tour(b'<guia id="r"><objetivo id="a" x="1" y="2"/></guia>', "t.xml")
    goal = tour.goals[0]
    assert (goal.sonido, goal.tipo, goal.tiempo_accion, goal.tiempo_salida) == ("", "paso", 0, 0)
    with pytest.raises(XmlFileError) as err:
        parse_tour(b'<guia id="r">\n<objetivo id="a" x="1" y="dos"/></guia>', "t.xml")
    assert err.value.line == 2 and 'y="dos"' in str(err.value)


def test_sound_ids():
    text = b'<sonidos><sonido id="a" ruta="a.wav"/><sonido id="b" ruta="b.ogg"/></sonidos>'
    assert parse_sound_ids(text, "s.xml") == ["a", "b"]


def test_declared_latin1_encoding_is_read_and_written_back_as_utf8():
    text = '<?xml version="1.0" encoding="ISO-8859-1"?>\n'
    text += '<mapa id="Sal\xf3n" ancho="10" alto="10" pxcm="1"/>'
    doc, _ = parse_map(text.encode("latin-1"), "l.xml")
    assert doc.id == "Salón"
    assert 'id="Salón"'.encode() in write_map(doc)


GLASS_AND_BEACONS = b"""<?xml version="1.0" encoding="UTF-8"?>
<mapa id="sala" ruta="" ancho="1000" alto="800" pxcm="1" pared="10">
  <objetivos>
    <objetivo id="V1" vidrio="Si">
      <punto x="100" y="100"/> <punto x="200" y="100"/> <punto x="200" y="200"/>
    </objetivo>
    <objetivo id="V2" vidrio="FALSE">
      <punto x="300" y="100"/> <punto x="400" y="100"/> <punto x="400" y="200"/>
    </objetivo>
  </objetivos>
  <obstaculos>
    <obstaculo id="columna" vidrio="1">
      <punto x="500" y="500"/> <punto x="600" y="500"/> <punto x="600" y="600"/>
    </obstaculo>
  </obstaculos>
  <balizas>
    <!-- over the door -->
    <baliza id="b1" x="15" y="15"/>
    <baliza id="b2" x="985.5" y="400"/>
  </balizas>
</mapa>
"""


def test_glass_and_beacons_load_and_round_trip_without_loss():
    doc, warnings = parse_map(GLASS_AND_BEACONS, "sala.xml")
    assert warnings == []
    assert [c.glass for c in doc.cases] == [True, False]
    assert doc.obstacles[0].glass and doc.obstacles[0].id == "columna"
    assert [(b.id, b.x, b.y) for b in doc.beacons] == [("b1", 15, 15), ("b2", 985.5, 400)]
    assert doc.beacons[0].comments == [" over the door "]
    written = write_map(doc)
    again, warnings = parse_map(written, "written.xml")
    assert warnings == []
    _equivalent(doc, again)
    assert write_map(again) == written
    # Through the page's JSON too (what the browser edits and sends back).
    _equivalent(doc, map_from_json(map_to_json(doc)))
    # Written as the map service reads it: vidrio only where true, <balizas> after the rest.
    root = ET.fromstring(written)
    assert [o.get("vidrio") for o in root.iter("objetivo")] == ["true", None]
    assert root.find("obstaculos/obstaculo").get("vidrio") == "true"
    assert [b.get("id") for b in root.find("balizas")] == ["b1", "b2"]
    assert [child.tag for child in root] == ["objetivos", "obstaculos", "balizas"]


def test_a_map_without_beacons_is_written_without_a_balizas_section():
    doc, _ = parse_map((DATA / "fig37.xml").read_bytes(), "fig37.xml")
    text = write_map(doc).decode()
    assert "balizas" not in text and "vidrio" not in text


@pytest.mark.parametrize(
    ("text", "line", "needle"),
    [
        (
            '<mapa id="m" ancho="10" alto="10" pxcm="1">\n<obstaculos>\n<obstaculo vidrio="yes">'
            "</obstaculo></obstaculos></mapa>",
            3,
            'vidrio="yes" is not true/false',
        ),
        (
            '<mapa id="m" ancho="10" alto="10" pxcm="1">\n<balizas>\n<baliza id="b1" x="uno" y="2"/>'
            "</balizas></mapa>",
            3,
            'x="uno" is not a number',
        ),
        (
            '<mapa id="m" ancho="10" alto="10" pxcm="1">\n<balizas>\n\n<baliza x="1" y="2"/>'
            "</balizas></mapa>",
            4,
            "missing attribute id",
        ),
    ],
)
def test_bad_glass_flags_and_beacons_name_the_line(text, line, needle):
    with pytest.raises(XmlFileError) as err:
        parse_map(text.encode(), "m.xml")
    assert err.value.line == line and needle in str(err.value), str(err.value)


def test_unknown_beacon_attributes_and_elements_are_warnings():
    text = (
        b'<mapa id="m" ancho="10" alto="10" pxcm="1" pared="0">\n<balizas>\n'
        b'<baliza id="b1" x="1" y="2" canal="5"/>\n<faro/>\n</balizas></mapa>'
    )
    doc, warnings = parse_map(text, "m.xml")
    assert [b.id for b in doc.beacons] == ["b1"]
    assert len(warnings) == 2, warnings
    assert "m.xml:4: <faro>" in warnings[0] and 'canal="5"' in warnings[1]


def test_page_json_with_a_bad_glass_flag_names_the_field():
    from guia_map_editor.model import DocumentError

    bad = map_to_json(parse_map(GLASS_AND_BEACONS, "sala.xml")[0])
    bad["cases"][0]["glass"] = "yes"
    with pytest.raises(DocumentError, match=r"map.cases\[0\].glass: expected true or false"):
        map_from_json(bad)
    bad["cases"][0]["glass"] = True
    bad["beacons"][1]["x"] = "far"
    with pytest.raises(DocumentError, match=r"map.beacons\[1\].x: expected a number"):
        map_from_json(bad)
