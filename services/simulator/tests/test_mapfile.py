from __future__ import annotations

import pytest
from guia_sim.mapfile import MapError, load_map, parse_map

from .conftest import ROOM_XML


def test_units_convert_to_metres():
    # pxcm=10: 8000 units = 800 cm = 8 m; pared in cm.
    xml = """<mapa id="mapaEjemplo" ruta="" ancho="8000" alto="5000" pxcm="10" pared="20">
      <objetivos><objetivo id="Vitrina1">
        <punto x="5150" y="1070"/><punto x="5500" y="1070"/><punto x="5500" y="1400"/>
      </objetivo></objetivos>
      <obstaculos><obstaculo>
        <punto x="540" y="20"/><punto x="900" y="20"/>
        <punto x="900" y="300"/><punto x="540" y="20"/>
      </obstaculo></obstaculos></mapa>"""
    model = parse_map(xml)
    assert (model.map_id, model.width_m, model.height_m, model.wall_m) == ("mapaEjemplo", 8, 5, 0.2)
    assert model.polygons[0].exhibit_id == "Vitrina1"
    assert model.polygons[0].points_m[0] == pytest.approx((5.15, 1.07))
    # A repeated closing vertex is dropped.
    assert len(model.polygons[1].points_m) == 3
    assert model.free_box_m() == pytest.approx((0.2, 0.2, 7.8, 4.8))
    assert [p.exhibit_id for p in model.exhibits] == ["Vitrina1"]


@pytest.mark.parametrize(
    ("xml", "expected"),
    [
        # The seed's Fig 37 mistake: </obstaculos> missing.
        (
            '<mapa ancho="10" alto="10" pxcm="1">\n<obstaculos>\n<obstaculo/>\n</mapa>',
            "m.xml:4: malformed XML",
        ),
        ('<mapa ancho="10" pxcm="1"/>', "m.xml:1: <mapa>: missing attribute 'alto'"),
        ('<mapa ancho="ten" alto="10" pxcm="1"/>', "'ancho'='ten' is not a number"),
        ('<mapa ancho="10" alto="10" pxcm="0"/>', "'pxcm'='0' must be > 0"),
        ('<mapa ancho="10" alto="10" pxcm="1" pared="6"/>', "leaves no room"),
        ('<map ancho="10" alto="10" pxcm="1"/>', "root element is <map>"),
        (
            '<mapa ancho="10" alto="10" pxcm="1">\n<obstaculos>\n<obstaculo>'
            '<punto x="1" y="1"/><punto x="2" y="1"/></obstaculo></obstaculos></mapa>',
            "m.xml:3: <obstaculo> has 2 distinct points",
        ),
        (
            '<mapa ancho="10" alto="10" pxcm="1"><objetivos><objetivo>'
            '<punto x="1" y="1"/><punto x="2" y="1"/><punto x="2" y="2"/>'
            "</objetivo></objetivos></mapa>",
            "<objetivo> without an 'id'",
        ),
        (
            '<mapa ancho="10" alto="10" pxcm="1"><obstaculos>\n'
            '<objetivo id="a"/></obstaculos></mapa>',
            "m.xml:2: unexpected <objetivo> in <obstaculos>",
        ),
        (
            '<mapa ancho="10" alto="10" pxcm="1"><obstaculos><obstaculo>\n<punto x="1"/>'
            "</obstaculo></obstaculos></mapa>",
            "m.xml:2: <punto>: missing attribute 'y'",
        ),
        ("", "m.xml:1: malformed XML"),
    ],
)
def test_malformed_maps_name_file_line_and_field(xml, expected):
    with pytest.raises(MapError) as err:
        parse_map(xml, "m.xml")
    assert expected in str(err.value)


def test_load_map_reads_files_and_names_missing_ones(tmp_path):
    path = tmp_path / "room.xml"
    path.write_bytes(ROOM_XML.encode())
    assert load_map(path).width_m == 10.0
    latin = tmp_path / "latin.xml"
    latin.write_bytes(
        '<?xml version="1.0" encoding="ISO-8859-1"?>\n'
        '<mapa id="Sala \xf1" ancho="10" alto="10" pxcm="1"/>'.encode("latin-1")
    )
    assert load_map(latin).map_id == "Sala ñ"
    with pytest.raises(MapError, match="nowhere.xml: cannot read map file"):
        load_map(tmp_path / "nowhere.xml")
