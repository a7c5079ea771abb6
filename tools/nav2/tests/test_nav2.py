"""Nav2 map files out and in (issue 19): the export read back by independent
readers (PyYAML for the fields Nav2 documents, Pillow for the PGM) matches the
map's free space; an import of the export, and of seeded halls of rotated cases
and of an occupancy map with a walled room inside it, keeps the free space within
one cell; bad files get an error naming the file and what is wrong, and nothing
is written."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from guia_nav2.files import Nav2Error, export_nav2, import_nav2
from guia_nav2.occupancy import rasterize
from guia_scenario.halls import generate
from guia_sim.mapfile import load_map
from PIL import Image

REPO = Path(__file__).resolve().parents[3]
MUSEO = REPO / "maps" / "museo" / "map.xml"


def inside(x: float, y: float, poly) -> bool:
    """Even-odd ray crossing, written out here (not the exporter's numpy)."""
    hit = False
    n = len(poly)
    for i in range(n):
        (ax, ay), (bx, by) = poly[i], poly[(i + 1) % n]
        if (ay > y) != (by > y) and x < (bx - ax) * (y - ay) / (by - ay) + ax:
            hit = not hit
    return hit


def grid_of(map_path: Path, resolution: float) -> np.ndarray:
    m = load_map(map_path)
    return rasterize(
        m.width_m, m.height_m, m.wall_m, [list(p.points_m) for p in m.polygons], resolution
    )


def within_one_cell(a: np.ndarray, b: np.ndarray) -> tuple[int, int]:
    """(cells that differ, of them those not next to a boundary of `a`)."""
    assert a.shape == b.shape
    differ = a != b
    padded = np.pad(a, 1, mode="edge")
    edge = np.zeros_like(a)
    h, w = a.shape
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            edge |= padded[1 + dr : 1 + dr + h, 1 + dc : 1 + dc + w] != a
    return int(differ.sum()), int((differ & ~edge).sum())


def test_the_export_reads_back_with_nav2s_fields_and_the_maps_free_space(tmp_path):
    res = 0.1
    yaml_path, pgm_path = export_nav2(MUSEO, tmp_path / "out", res)
    doc = yaml.safe_load(yaml_path.read_text())
    assert doc["image"] == "map.pgm" and doc["mode"] == "trinary"
    assert doc["resolution"] == res and doc["origin"] == [0.0, 0.0, 0.0]
    assert doc["negate"] == 0 and 0 < doc["free_thresh"] < doc["occupied_thresh"] < 1
    image = np.asarray(Image.open(yaml_path.parent / doc["image"]))
    assert image.shape == (200, 300) and image.dtype == np.uint8
    # Nav2's trinary reading: occupancy = (255 - v) / 255, row 0 the top of the map.
    occupancy = (255.0 - image[::-1]) / 255.0
    free = occupancy < doc["free_thresh"]
    assert ((occupancy > doc["occupied_thresh"]) | free).all(), "no unknown cells"
    m = load_map(MUSEO)
    wrong = 0
    for r in range(image.shape[0]):
        for c in range(image.shape[1]):
            x, y = (c + 0.5) * res, (r + 0.5) * res
            in_wall = min(x, y, m.width_m - x, m.height_m - y) < m.wall_m
            want = not in_wall and not any(inside(x, y, p.points_m) for p in m.polygons)
            wrong += want != free[r, c]
    assert wrong == 0
    assert free.mean() > 0.8


def test_a_round_trip_keeps_the_free_space_within_one_cell(tmp_path):
    res = 0.05
    yaml_path, _ = export_nav2(MUSEO, tmp_path / "nav2", res)
    doc = import_nav2(yaml_path, tmp_path / "back.xml")
    assert doc.pared == 20 and (doc.ancho, doc.alto) == (3000, 2000)
    back = load_map(tmp_path / "back.xml")
    assert len(back.polygons) >= 13
    differ, off_boundary = within_one_cell(grid_of(MUSEO, res), grid_of(tmp_path / "back.xml", res))
    assert off_boundary == 0, differ


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_halls_of_rotated_cases_round_trip_within_one_cell(tmp_path, seed):
    generate(seed, tmp_path / "hall")
    res = 0.05
    yaml_path, _ = export_nav2(tmp_path / "hall" / "map.xml", tmp_path / "nav2", res)
    import_nav2(yaml_path, tmp_path / "back.xml")
    original = grid_of(tmp_path / "hall" / "map.xml", res)
    differ, off_boundary = within_one_cell(original, grid_of(tmp_path / "back.xml", res))
    assert off_boundary == 0, (differ, original.size)
    # Simplified, not cell by cell: a rotated case is a handful of vertices.
    m = load_map(tmp_path / "back.xml")
    assert max(len(p.points_m) for p in m.polygons) < 25


def write_pgm(path: Path, free: np.ndarray) -> None:
    pixels = np.where(free, 254, 0).astype(np.uint8)[::-1]
    h, w = free.shape
    path.write_bytes(f"P5\n{w} {h}\n255\n".encode() + pixels.tobytes())


def test_an_occupancy_map_with_a_walled_room_inside_becomes_simple_polygons(tmp_path):
    # A SLAM-like map with no wall band: a room whose walls enclose free floor
    # (a ring: not one simple polygon) and a blob with a free pocket in it.
    free = np.ones((80, 120), dtype=bool)
    free[20:60, 30:33] = free[20:60, 70:73] = False
    free[20:23, 30:73] = free[57:60, 30:73] = False
    free[45:52, 90:110] = False
    free[5:15, 5:25] = False
    free[8:11, 10:15] = True  # a pocket of free cells inside the blob
    write_pgm(tmp_path / "slam.pgm", free)
    (tmp_path / "slam.yaml").write_text(
        "image: slam.pgm\nresolution: 0.05\norigin: [-3.0, -2.0, 0.0]\n"
        "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    doc = import_nav2(tmp_path / "slam.yaml", tmp_path / "slam.xml")
    assert doc.pared == 0 and "(-3.0, -2.0)" in doc.comments[0]
    m = load_map(tmp_path / "slam.xml")  # the simulator's reader accepts every polygon
    assert len(m.polygons) >= 4
    differ, off_boundary = within_one_cell(~free, grid_of(tmp_path / "slam.xml", 0.05))
    assert off_boundary == 0, differ


def test_bad_files_are_named_and_nothing_is_written(tmp_path):
    out = tmp_path / "out.xml"
    out.write_text("kept")
    (tmp_path / "notpgm.pgm").write_bytes(b"\x89PNG\r\n\x1a\n rest")
    (tmp_path / "a.yaml").write_text("image: notpgm.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    with pytest.raises(Nav2Error, match=r"notpgm\.pgm: not a PGM image"):
        import_nav2(tmp_path / "a.yaml", out)
    (tmp_path / "b.yaml").write_text("image: notpgm.pgm\norigin: [0, 0, 0]\n")
    with pytest.raises(Nav2Error, match=r"b\.yaml: missing `resolution`"):
        import_nav2(tmp_path / "b.yaml", out)
    (tmp_path / "c.yaml").write_text("image: x.pgm\nresolution: -1\norigin: [0, 0, 0]\n")
    with pytest.raises(Nav2Error, match=r"c\.yaml: `resolution` -1.0 must be > 0"):
        import_nav2(tmp_path / "c.yaml", out)
    write_pgm(tmp_path / "short.pgm", np.ones((10, 10), dtype=bool))
    data = (tmp_path / "short.pgm").read_bytes()
    (tmp_path / "short.pgm").write_bytes(data[:-7])
    (tmp_path / "d.yaml").write_text("image: short.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n")
    with pytest.raises(Nav2Error, match=r"short\.pgm: the PGM is cut short"):
        import_nav2(tmp_path / "d.yaml", out)
    assert out.read_text() == "kept"
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []
    with pytest.raises(Nav2Error, match=r"nosuch\.xml"):
        export_nav2(tmp_path / "nosuch.xml", tmp_path / "nav2")
    assert not (tmp_path / "nav2").exists()


def test_the_command_line_says_what_it_wrote_and_what_is_wrong(tmp_path):
    run = [sys.executable, "-m", "guia_nav2.main"]
    ok = subprocess.run(
        [*run, "export", str(MUSEO), str(tmp_path / "n")], capture_output=True, text=True
    )
    assert ok.returncode == 0 and "map.yaml" in ok.stdout, ok.stderr
    back = subprocess.run(
        [*run, "import", str(tmp_path / "n" / "map.yaml"), str(tmp_path / "m.xml")],
        capture_output=True,
        text=True,
    )
    assert back.returncode == 0 and "obstacles" in back.stdout, back.stderr
    bad = subprocess.run(
        [*run, "import", str(tmp_path / "n" / "map.pgm"), str(tmp_path / "x.xml")],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and "map.pgm: not YAML" in bad.stderr
    assert not (tmp_path / "x.xml").exists()
