"""Every reader of the map format reads the same files the same way, in every
encoding such files come in (issue 19): ISO-8859-1 (what a 2006 Java editor on a
Spanish desktop writes), UTF-16 with and without a byte order mark, windows-1252,
UTF-8 with a byte order mark. The map service (the real binary, over the mesh),
the simulator's reader, the map editor's and the scenario runner's see the same
id, accents included, and the same obstacles; a file whose bytes are not of the
encoding it declares is refused by each, naming the file."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from guia.map.v1 import map_pb2 as pm
from guia_map_editor.fileformats import parse_map as editor_parse
from guia_scenario.manifest import ScenarioError, map_scale_m
from guia_sim.mapfile import MapError, load_map
from guia_testing.mesh import wait_until

SOURCE = Path("maps/mapaEjemplo/map.xml")
ID = "Planta_Año_ñandú"


def write(tmp: Path, name: str, encoding: str, codec: str, bom: bytes = b"") -> Path:
    text = SOURCE.read_text(encoding="utf-8")
    text = re.sub(r"<\?xml[^>]*\?>", f'<?xml version="1.0" encoding="{encoding}"?>', text)
    text = re.sub(r'<mapa id="[^"]*"', f'<mapa id="{ID}"', text, count=1)
    path = tmp / name
    path.write_bytes(bom + text.encode(codec))
    return path


@pytest.fixture
def files(tmp_path: Path) -> dict[str, Path]:
    return {
        "latin1": write(tmp_path, "latin1.xml", "ISO-8859-1", "latin-1"),
        "utf16-bom": write(tmp_path, "utf16.xml", "UTF-16", "utf-16"),
        "utf16be-no-bom": write(tmp_path, "utf16be.xml", "UTF-16", "utf-16-be"),
        "cp1252": write(tmp_path, "cp1252.xml", "windows-1252", "cp1252"),
        "utf8-bom": write(tmp_path, "utf8bom.xml", "UTF-8", "utf-8", b"\xef\xbb\xbf"),
    }


def test_every_reader_reads_every_encoding_alike(files, service, probe):
    want = load_map(SOURCE)
    for kind, path in files.items():
        sim = load_map(path)
        assert sim.map_id == ID, kind
        assert sim.polygons == want.polygons, kind
        doc, _ = editor_parse(path.read_bytes(), str(path))
        assert doc.id == ID and len(doc.cases) + len(doc.obstacles) == len(sim.polygons), kind
        assert map_scale_m(str(path)) == map_scale_m(str(SOURCE)), kind
        svc = service("guia-map", f"--map={path}")
        reply = probe.query_until("map/obstacles", pm.ObstaclesRequest(), pm.ObstaclesReply)
        assert reply.info.id == ID, kind
        assert len(reply.obstacles) == len(sim.polygons), kind
        svc.stop()


def test_bytes_not_of_the_declared_encoding_are_refused_by_every_reader(tmp_path, service):
    # Latin-1 bytes under a UTF-8 declaration: what an editor that ignores the
    # declaration leaves behind.
    path = write(tmp_path, "lying.xml", "UTF-8", "latin-1")
    with pytest.raises(MapError, match="lying.xml"):
        load_map(path)
    with pytest.raises(Exception, match="lying.xml"):
        editor_parse(path.read_bytes(), str(path))
    with pytest.raises(ScenarioError, match="lying.xml"):
        map_scale_m(str(path))
    svc = service("guia-map", f"--map={path}", wait_alive=False)
    assert wait_until(lambda: not svc.running, 20.0)
    log = svc.log_text()
    assert svc.proc.returncode != 0
    assert "lying.xml:" in log and "0xF1" in log and "ISO-8859-1" in log, log
