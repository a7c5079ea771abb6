"""Nav2's map files (map_server: a YAML file and its image) and the seed's map
XML, read and written with clear errors; every file written whole or not at all.

Export: `map.yaml` + `map.pgm` (binary PGM, `mode: trinary`: occupied 0, free
254), `origin` [0, 0, 0] (the seed's map corner). Import: the YAML fields Nav2
documents (`image`, `resolution`, `origin`, `negate`, `occupied_thresh`,
`free_thresh`, `mode` trinary or scale), a PGM image (P5 or P2, 8 or 16 bits); a cell is free
when its occupancy is below `free_thresh`, anything else (occupied, unknown) is
an obstacle to the seed's format.
"""

from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path

import numpy as np
import yaml
from guia_map_editor.fileformats import write_map
from guia_map_editor.model import MapDoc, Obstacle
from guia_map_editor.storage import atomic_write
from guia_sim.mapfile import MapError, load_map

from .occupancy import polygons, rasterize

OCCUPIED_THRESH = 0.65
FREE_THRESH = 0.25
FREE_PIXEL, OCCUPIED_PIXEL = 254, 0


class Nav2Error(Exception):
    """A file that cannot be read or written; the message names it and what is wrong."""


def _write_atomic(path: Path, data: bytes) -> Path:
    """Writes `data` to a temporary file beside `path`; returns it (renamed by the caller)."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    with os.fdopen(fd, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    return Path(tmp)


def _commit(pairs: list[tuple[Path, bytes]]) -> None:
    """Writes every file or none: all to temporary files first, then renamed (the
    export's pair; one file goes through the editor's `atomic_write`)."""
    written: list[tuple[Path, Path]] = []
    try:
        for path, data in pairs:
            written.append((_write_atomic(path, data), path))
    except OSError as exc:
        for tmp, _ in written:
            tmp.unlink(missing_ok=True)
        raise Nav2Error(f"{path}: cannot write: {exc.strerror}") from None
    for tmp, path in written:
        os.replace(tmp, path)


def export_nav2(map_path: Path, out_dir: Path, resolution: float = 0.05) -> tuple[Path, Path]:
    """Writes OUT_DIR/map.yaml and OUT_DIR/map.pgm for a seed-format map."""
    if not (math.isfinite(resolution) and resolution > 0):
        raise Nav2Error(f"resolution {resolution} must be a number > 0")
    try:
        model = load_map(map_path)
    except MapError as exc:
        raise Nav2Error(str(exc)) from None
    grid = rasterize(
        model.width_m,
        model.height_m,
        model.wall_m,
        [list(p.points_m) for p in model.polygons],
        resolution,
    )
    ny, nx = grid.shape
    pixels = np.where(grid, OCCUPIED_PIXEL, FREE_PIXEL).astype(np.uint8)[::-1]
    pgm = f"P5\n# guia: {map_path.name}\n{nx} {ny}\n255\n".encode() + pixels.tobytes()
    doc = {
        "image": "map.pgm",
        "mode": "trinary",
        "resolution": resolution,
        "origin": [0.0, 0.0, 0.0],
        "negate": 0,
        "occupied_thresh": OCCUPIED_THRESH,
        "free_thresh": FREE_THRESH,
    }
    text = f"# Exported by guia from {map_path.name} (map {model.map_id!r}).\n" + yaml.safe_dump(
        doc, sort_keys=False
    )
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise Nav2Error(f"{out_dir}: cannot create: {exc.strerror}") from None
    yaml_path, pgm_path = out_dir / "map.yaml", out_dir / "map.pgm"
    _commit([(pgm_path, pgm), (yaml_path, text.encode())])
    return yaml_path, pgm_path


def read_pgm(path: Path) -> np.ndarray:
    """A PGM image (P5 binary or P2 text, maxval up to 65535) as floats in [0, 1],
    row 0 the top row."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise Nav2Error(f"{path}: cannot read: {exc.strerror}") from None
    magic = data[:2]
    if magic not in (b"P5", b"P2"):
        raise Nav2Error(
            f"{path}: not a PGM image (it starts with {data[:8]!r}, a PGM with b'P5' or b'P2')"
        )
    fields: list[int] = []
    at = 2
    while len(fields) < 3:
        while at < len(data) and data[at : at + 1].isspace():
            at += 1
        if at < len(data) and data[at : at + 1] == b"#":
            at = data.find(b"\n", at)
            at = len(data) if at < 0 else at
            continue
        start = at
        while at < len(data) and data[at : at + 1].isdigit():
            at += 1
        if start == at:
            raise Nav2Error(f"{path}: a PGM header needs width, height and maxval")
        fields.append(int(data[start:at]))
    width, height, maxval = fields
    if width <= 0 or height <= 0 or not 0 < maxval < 65536:
        raise Nav2Error(f"{path}: PGM size {width} x {height}, maxval {maxval} is not valid")
    count = width * height
    if magic == b"P5":
        body = data[at + 1 :]
        dtype = np.dtype(">u2") if maxval > 255 else np.dtype("u1")
        if len(body) < count * dtype.itemsize:
            raise Nav2Error(
                f"{path}: the PGM is cut short ({len(body)} bytes of pixels, "
                f"{count * dtype.itemsize} expected for {width} x {height})"
            )
        values = np.frombuffer(body[: count * dtype.itemsize], dtype=dtype).astype(float)
    else:
        try:
            values = np.array([int(v) for v in data[at:].split()[:count]], dtype=float)
        except ValueError:
            raise Nav2Error(f"{path}: a P2 PGM's pixels must be numbers") from None
        if values.size < count:
            raise Nav2Error(f"{path}: the PGM is cut short ({values.size} of {count} pixels)")
    if values.max(initial=0) > maxval:
        raise Nav2Error(f"{path}: a pixel is above the PGM's maxval {maxval}")
    return (values / maxval).reshape(height, width)


def _field(doc: dict, key: str, path: Path, kind: type, default=None):
    if key not in doc:
        if default is None:
            raise Nav2Error(f"{path}: missing `{key}` (Nav2's map_server needs it)")
        return default
    value = doc[key]
    if kind is float and isinstance(value, int | float) and not isinstance(value, bool):
        return float(value)
    if kind is int and isinstance(value, int) and not isinstance(value, bool):
        return value
    if kind is str and isinstance(value, str):
        return value
    if kind is list and isinstance(value, list):
        return value
    raise Nav2Error(f"{path}: `{key}` is {value!r}, not a {kind.__name__}")


def read_nav2(yaml_path: Path) -> tuple[np.ndarray, float, tuple[float, float]]:
    """Nav2 map YAML + image -> free cells (True, row 0 at the bottom), resolution, origin."""
    try:
        doc = yaml.safe_load(yaml_path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise Nav2Error(f"{yaml_path}: cannot read: {exc.strerror}") from None
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise Nav2Error(f"{yaml_path}: not YAML: {exc}") from None
    if not isinstance(doc, dict):
        raise Nav2Error(f"{yaml_path}: not a Nav2 map YAML (a mapping of fields expected)")
    image = _field(doc, "image", yaml_path, str)
    resolution = _field(doc, "resolution", yaml_path, float)
    if not (math.isfinite(resolution) and resolution > 0):
        raise Nav2Error(f"{yaml_path}: `resolution` {resolution} must be > 0")
    origin = _field(doc, "origin", yaml_path, list)
    if len(origin) != 3 or not all(
        isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in origin
    ):
        raise Nav2Error(f"{yaml_path}: `origin` must be [x, y, yaw], three numbers")
    if origin[2] != 0:
        raise Nav2Error(
            f"{yaml_path}: `origin` yaw {origin[2]} is not 0; a rotated map is not supported"
        )
    negate = _field(doc, "negate", yaml_path, int, 0)
    occupied = _field(doc, "occupied_thresh", yaml_path, float, OCCUPIED_THRESH)
    free = _field(doc, "free_thresh", yaml_path, float, FREE_THRESH)
    if not 0 <= free <= occupied <= 1:
        raise Nav2Error(
            f"{yaml_path}: thresholds free {free}, occupied {occupied} must be 0 <= free <= occupied <= 1"
        )
    mode = _field(doc, "mode", yaml_path, str, "trinary")
    if mode not in ("trinary", "scale"):
        raise Nav2Error(f"{yaml_path}: `mode` {mode!r} is not read here (trinary or scale)")
    pixels = read_pgm((yaml_path.parent / image).resolve())
    occupancy = pixels if negate else 1.0 - pixels
    is_free = occupancy < free
    return is_free[::-1].copy(), resolution, (float(origin[0]), float(origin[1]))


def import_nav2(yaml_path: Path, out_path: Path) -> MapDoc:
    """Writes OUT.xml: the seed-format map of a Nav2 occupancy map."""
    is_free, resolution, origin = read_nav2(yaml_path)
    outline = polygons(~is_free, resolution)
    ny, nx = is_free.shape
    units = 100.0  # pxcm="1": map units are centimetres
    doc = MapDoc(
        id=yaml_path.stem,
        ancho=round(nx * resolution * units, 3),
        alto=round(ny * resolution * units, 3),
        pxcm=1.0,
        pared=round(outline.wall_m * 100.0, 3),
        obstacles=[
            Obstacle(points=[(round(x * units, 3), round(y * units, 3)) for x, y in poly])
            for poly in outline.polygons
        ],
        comments=[
            f" Imported by guia from {yaml_path.name} ({nx} x {ny} cells of {resolution} m);"
            f" Nav2's origin ({origin[0]}, {origin[1]}) is this map's (0, 0). "
        ],
    )
    try:
        atomic_write(out_path, write_map(doc))
    except OSError as exc:
        raise Nav2Error(f"{out_path}: cannot write: {exc.strerror}") from None
    return doc
