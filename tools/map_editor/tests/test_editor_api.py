"""The JSON API over real HTTP: load, validate, save (conflicts, invalid maps), and its guards."""

from __future__ import annotations

import json
import os
import shutil
import stat
import urllib.error
import urllib.request
from pathlib import Path

import pytest
from guia_map_editor.fileformats import parse_map
from guia_map_editor.planner import Reachability
from guia_map_editor.server import EditorServer
from guia_map_editor.storage import ConflictError, atomic_write, check_unchanged, digest

DATA = Path(__file__).parent / "data"


@pytest.fixture
def workdir(tmp_path):
    (tmp_path / "museo").mkdir()
    shutil.copy(DATA / "fig37.xml", tmp_path / "museo" / "map.xml")
    shutil.copy(DATA / "fig37_tour.xml", tmp_path / "museo" / "tour.xml")
    (tmp_path / "museo" / "sounds.xml").write_text(
        '<sonidos><sonido id="bienvenida" ruta="a.wav"/><sonido id="vitrina1" ruta="b.wav"/>'
        "</sonidos>"
    )
    return tmp_path


@pytest.fixture
def server(workdir):
    srv = EditorServer(
        port=0,
        base_dir=workdir,
        map_path="museo/map.xml",
        tour_path=None,
        reachability=Reachability(None, "nowhere"),
    )
    srv.start_in_thread()
    yield srv
    srv.shutdown()
    srv.server_close()


def call(server, path, body=None, *, token=None, host=None):
    data = json.dumps(body or {}).encode()
    request = urllib.request.Request(server.url.rstrip("/") + path, data=data, method="POST")
    request.add_header("Content-Type", "application/json")
    request.add_header("X-Guia-Token", server.token if token is None else token)
    if host:
        request.add_header("Host", host)
    try:
        with urllib.request.urlopen(request, timeout=10) as response:
            return response.status, json.loads(response.read())
    except urllib.error.HTTPError as err:
        return err.code, json.loads(err.read())


def test_page_carries_the_token_and_static_files_are_served(server):
    with urllib.request.urlopen(server.url, timeout=10) as response:
        html = response.read().decode()
        assert "default-src 'self'" in response.headers["Content-Security-Policy"]
    assert f'content="{server.token}"' in html
    for name in ("editor.js", "editor_draw.js", "editor_panels.js", "editor.css"):
        with urllib.request.urlopen(server.url + name, timeout=10) as response:
            assert response.status == 200 and len(response.read()) > 500


def test_api_refuses_a_missing_token_and_a_foreign_host(server):
    assert call(server, "/api/session", token="wrong")[0] == 403
    assert call(server, "/api/session", host="evil.example:80")[0] == 403
    status, session = call(server, "/api/session")
    assert status == 200 and session["map_path"] == "museo/map.xml"
    assert session["planner"] is None


def test_load_finds_the_tour_and_sound_list_beside_the_map(server):
    status, reply = call(server, "/api/load", {"map_path": "museo/map.xml"})
    assert status == 200
    assert reply["map"]["id"] == "mapaEjemplo" and len(reply["map"]["obstacles"]) == 4
    assert reply["tour_path"] == "museo/tour.xml" and len(reply["tour"]["goals"]) == 3
    assert reply["sound_ids"] == ["bienvenida", "vitrina1"]
    assert reply["map_digest"] == digest((server.base_dir / "museo/map.xml").read_bytes())


def test_load_errors_name_the_file_and_line(server, workdir):
    shutil.copy(DATA / "fig37_broken.xml", workdir / "broken.xml")
    status, reply = call(server, "/api/load", {"map_path": "broken.xml"})
    assert status == 422 and reply["line"] == 44
    assert "broken.xml:44" in reply["error"] and "<obstaculos>" in reply["error"]
    status, reply = call(server, "/api/load", {"map_path": "nope/map.xml"})
    assert status == 404 and reply["missing"] and "does not exist" in reply["error"]
    status, reply = call(server, "/api/load", {"map_path": "museo"})
    assert status == 400 and "is a directory" in reply["error"]
    status, reply = call(server, "/api/load", {})
    assert status == 400 and "map_path is required" in reply["error"]


def test_validate_reports_issues_and_names_bad_json_fields(server):
    status, reply = call(server, "/api/load", {"map_path": "museo/map.xml"})
    doc, tour = reply["map"], reply["tour"]
    status, reply = call(server, "/api/validate", {"map": doc, "tour": tour, "sound_ids": ["x"]})
    assert status == 200
    found = {(i["code"], i["kind"], i["index"]) for i in reply["issues"]}
    assert ("self_intersection", "case", 1) in found  # Fig 37's "puerta"
    assert ("unknown_sound", "goal", 0) in found
    doc["obstacles"][0]["points"][1] = [1, "dos"]
    status, reply = call(server, "/api/validate", {"map": doc})
    assert status == 400 and reply["error"].startswith("map.obstacles[0].points[1].y")


def _loaded(server):
    return call(server, "/api/load", {"map_path": "museo/map.xml"})[1]


def _save_body(loaded, **overrides):
    body = {
        "map_path": loaded["map_path"],
        "map": loaded["map"],
        "map_digest": loaded["map_digest"],
        "tour_path": loaded["tour_path"],
        "tour": loaded["tour"],
        "tour_digest": loaded["tour_digest"],
    }
    body.update(overrides)
    return body


def test_saving_an_invalid_map_asks_first(server, workdir):
    loaded = _loaded(server)
    before = (workdir / "museo/map.xml").read_bytes()
    status, reply = call(server, "/api/save", _save_body(loaded))
    assert status == 422 and reply["need"] == "confirm_invalid"
    assert "crosses itself" in reply["issues"][0]["message"]
    assert (workdir / "museo/map.xml").read_bytes() == before
    status, reply = call(server, "/api/save", _save_body(loaded, confirm_invalid=True))
    assert status == 200 and reply["saved"] == ["museo/map.xml", "museo/tour.xml"]


def test_save_round_trip_and_conflict_detection(server, workdir):
    loaded = _loaded(server)
    # Fix the seed's crossed "puerta" so the map is valid.
    loaded["map"]["cases"][1]["points"] = [[450, 1440], [380, 2080], [90, 2100], [90, 1460]]
    status, reply = call(server, "/api/save", _save_body(loaded))
    assert status == 200, reply
    saved = workdir / "museo/map.xml"
    doc, warnings = parse_map(saved.read_bytes(), "map.xml")
    assert warnings == [] and doc.cases[1].points[0] == (450, 1440)
    assert reply["map_digest"] == digest(saved.read_bytes())
    # Someone else edits the file: saving with the old digest is refused, file untouched.
    saved.write_bytes(saved.read_bytes().replace(b'id="Vitrina1"', b'id="VitrinaX"'))
    theirs = saved.read_bytes()
    status, again = call(server, "/api/save", _save_body(loaded, map_digest=reply["map_digest"]))
    assert status == 409 and "changed on disk" in again["message"]
    assert saved.read_bytes() == theirs
    status, _ = call(
        server,
        "/api/save",
        _save_body(loaded, map_digest=reply["map_digest"], confirm_overwrite=True),
    )
    assert status == 200 and b"VitrinaX" not in saved.read_bytes()
    # A new file path over an existing file also asks.
    (workdir / "museo/other.xml").write_bytes(b"<mapa/>")
    status, reply = call(
        server,
        "/api/save",
        _save_body(loaded, map_path="museo/other.xml", map_digest=None, tour=None),
    )
    assert status == 409 and "already exists" in reply["message"]


def test_the_tour_and_map_cannot_be_the_same_file(server):
    loaded = _loaded(server)
    status, reply = call(server, "/api/save", _save_body(loaded, tour_path="museo/map.xml"))
    assert status == 400 and "same path" in reply["error"]


def test_reach_without_a_planner_says_so(server):
    loaded = _loaded(server)
    loaded["map"]["cases"].pop(1)  # drop the crossed case: the map is valid
    status, reply = call(server, "/api/reach", {"map": loaded["map"], "tour": loaded["tour"]})
    assert status == 200 and reply["available"] is False
    assert "guia-plan was not found" in reply["message"] and "cargo build" in reply["message"]


def test_atomic_write_keeps_mode_and_leaves_no_temp_files(tmp_path):
    target = tmp_path / "map.xml"
    target.write_bytes(b"old")
    os.chmod(target, 0o600)
    new_digest = atomic_write(target, b"new contents")
    assert target.read_bytes() == b"new contents" and new_digest == digest(b"new contents")
    assert stat.S_IMODE(target.stat().st_mode) == 0o600
    assert sorted(p.name for p in tmp_path.iterdir()) == ["map.xml"]
    # A failing write (a directory in the way) leaves the old state and no temp file.
    blocked = tmp_path / "dir.xml"
    blocked.mkdir()
    with pytest.raises(OSError):
        atomic_write(blocked, b"x")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dir.xml", "map.xml"]


def test_check_unchanged(tmp_path):
    path = tmp_path / "m.xml"
    check_unchanged(path, None)  # no file, none loaded: fine
    path.write_bytes(b"a")
    with pytest.raises(ConflictError, match="already exists"):
        check_unchanged(path, None)
    check_unchanged(path, digest(b"a"))
    with pytest.raises(ConflictError, match="changed on disk"):
        check_unchanged(path, digest(b"b"))
    path.unlink()
    with pytest.raises(ConflictError, match="deleted"):
        check_unchanged(path, digest(b"a"))


def test_a_broken_tour_beside_the_map_is_reported_and_the_map_still_loads(server, workdir):
    (workdir / "museo/tour.xml").write_text('<guia id="r">\n<objetivo id="a" x="1"/>\n</guia>')
    status, reply = call(server, "/api/load", {"map_path": "museo/map.xml"})
    assert status == 200 and reply["map"]["id"] == "mapaEjemplo"
    assert reply["tour"] is None
    assert "museo/tour.xml:2: <objetivo>: missing attribute y" in reply["tour_error"]
