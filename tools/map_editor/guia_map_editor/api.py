"""The editor's JSON API as plain functions: request dict in, (HTTP status, reply dict) out.

The HTTP layer (``server.py``) only routes; everything here is testable without a socket.
Paths are resolved against the directory the editor was started in.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .checks import ERROR, check_all
from .fileformats import parse_map, parse_sound_ids, parse_tour, write_map, write_tour
from .model import DocumentError, map_from_json, map_to_json, tour_from_json, tour_to_json
from .planner import PlanSettings, Reachability
from .storage import ConflictError, atomic_write, check_unchanged, digest
from .xmltree import XmlFileError

Reply = tuple[int, dict[str, Any]]

SOUND_LIST_NAMES = ("sounds.xml", "sonidos.xml")


class RequestError(ValueError):
    """A request the API cannot serve; the message says which field is wrong."""


class MissingFile(RequestError):
    """The file asked for does not exist (a new map: it is created on save)."""


def _path_field(
    request: dict[str, Any], name: str, base: Path, *, required: bool = True
) -> Path | None:
    value = request.get(name)
    if value is None or value == "":
        if required:
            raise RequestError(f"{name} is required")
        return None
    if not isinstance(value, str):
        raise RequestError(f"{name} must be a string path")
    path = Path(value).expanduser()
    path = path if path.is_absolute() else base / path
    if path.is_dir():
        raise RequestError(f"{name}: {value} is a directory, not a file")
    return path


def _display(path: Path, base: Path) -> str:
    try:
        return str(path.relative_to(base))
    except ValueError:
        return str(path)


def _read(path: Path, what: str) -> bytes:
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise MissingFile(f"{what} {path} does not exist") from None
    except OSError as err:
        raise RequestError(f"{what} {path} cannot be read: {err.strerror}") from None


def sound_ids_near(map_path: Path) -> tuple[list[str] | None, str | None]:
    """Sound ids of a sound list beside the map, if there is one (for hints and checks)."""
    for name in SOUND_LIST_NAMES:
        candidate = map_path.parent / name
        if candidate.is_file():
            try:
                return parse_sound_ids(candidate.read_bytes(), str(candidate)), str(candidate)
            except (XmlFileError, OSError):
                return None, str(candidate)
    return None, None


def load_tour(request: dict[str, Any], base: Path) -> Reply:
    path = _path_field(request, "tour_path", base)
    assert path is not None
    data = _read(path, "tour file")
    try:
        tour, warnings = parse_tour(data, _display(path, base))
    except XmlFileError as err:
        return 422, {"error": str(err), "line": err.line}
    return 200, {
        "tour": tour_to_json(tour),
        "tour_path": _display(path, base),
        "tour_digest": digest(data),
        "warnings": warnings,
    }


def load(request: dict[str, Any], base: Path) -> Reply:
    """Load a map, and its tour (given, or ``tour.xml`` beside the map) when there is one."""
    map_path = _path_field(request, "map_path", base)
    assert map_path is not None
    data = _read(map_path, "map file")
    try:
        doc, warnings = parse_map(data, _display(map_path, base))
    except XmlFileError as err:
        return 422, {"error": str(err), "line": err.line}
    reply: dict[str, Any] = {
        "map": map_to_json(doc),
        "map_path": _display(map_path, base),
        "map_digest": digest(data),
        "warnings": warnings,
        "tour": None,
        "tour_path": None,
        "tour_digest": None,
        "tour_error": None,
    }
    tour_path = _path_field(request, "tour_path", base, required=False)
    if tour_path is None and (map_path.parent / "tour.xml").is_file():
        tour_path = map_path.parent / "tour.xml"
    if tour_path is not None:
        status, tour_reply = load_tour({"tour_path": str(tour_path)}, base)
        if status == 200:
            reply.update(
                tour=tour_reply["tour"],
                tour_path=tour_reply["tour_path"],
                tour_digest=tour_reply["tour_digest"],
            )
            reply["warnings"] += tour_reply["warnings"]
        else:
            reply["tour_error"] = tour_reply["error"]
    sound_ids, sound_path = sound_ids_near(map_path)
    reply["sound_ids"] = sound_ids
    reply["sound_path"] = sound_path and _display(Path(sound_path), base)
    return 200, reply


def _documents(request: dict[str, Any]) -> tuple[Any, Any, list[str] | None]:
    try:
        doc = map_from_json(request.get("map"))
        raw_tour = request.get("tour")
        tour = None if raw_tour is None else tour_from_json(raw_tour)
    except DocumentError as err:
        raise RequestError(str(err)) from None
    sound_ids = request.get("sound_ids")
    if sound_ids is not None and not (
        isinstance(sound_ids, list) and all(isinstance(s, str) for s in sound_ids)
    ):
        raise RequestError("sound_ids must be a list of strings")
    return doc, tour, sound_ids


def validate(request: dict[str, Any]) -> Reply:
    doc, tour, sound_ids = _documents(request)
    return 200, {"issues": [i.to_json() for i in check_all(doc, tour, sound_ids=sound_ids)]}


def reach(request: dict[str, Any], reachability: Reachability) -> Reply:
    doc, tour, _ = _documents(request)
    try:
        settings = PlanSettings(
            radius_m=float(request.get("radius_m", 0.20)),
            safety_m=float(request.get("safety_m", 0.60)),
            max_replan=int(request.get("max_replan", 3)),
            min_safety_m=None
            if request.get("min_safety_m") is None
            else float(request["min_safety_m"]),
        )
    except (TypeError, ValueError):
        raise RequestError(
            "radius_m, safety_m, max_replan and min_safety_m must be numbers"
        ) from None
    if settings.radius_m <= 0 or settings.safety_m < 0 or settings.max_replan < 0:
        raise RequestError("radius_m must be > 0, safety_m and max_replan >= 0")
    if settings.min_safety_m is not None and not 0 <= settings.min_safety_m <= settings.safety_m:
        raise RequestError("min_safety_m must be between 0 and safety_m")
    map_errors = [i for i in check_all(doc, None) if i.level == ERROR]
    if map_errors:
        return 200, {
            "available": reachability.planner is not None,
            "legs": [],
            "issues": [],
            "message": "reachability not checked: fix the map's errors first "
            f"({len(map_errors)}); the planner refuses a broken map",
        }
    return 200, reachability.check(doc, tour, settings)


def save(request: dict[str, Any], base: Path) -> Reply:
    """Save the map (and the tour, if any); asks first for an invalid map or a changed file.

    ``confirm_invalid`` and ``confirm_overwrite`` carry the person's answers; without
    them the reply is 422 (``need: confirm_invalid``) or 409 (``need: confirm_overwrite``).
    """
    doc, tour, sound_ids = _documents(request)
    map_path = _path_field(request, "map_path", base)
    assert map_path is not None
    tour_path = _path_field(request, "tour_path", base, required=tour is not None)
    if tour_path is not None and tour_path.resolve() == map_path.resolve():
        raise RequestError("the tour file and the map file are the same path")
    errors = [i for i in check_all(doc, tour, sound_ids=sound_ids) if i.level == ERROR]
    if errors and not request.get("confirm_invalid"):
        return 422, {
            "need": "confirm_invalid",
            "message": f"the map has {len(errors)} error{'s' if len(errors) != 1 else ''}",
            "issues": [i.to_json() for i in errors],
        }
    targets = [(map_path, request.get("map_digest"), write_map(doc))]
    if tour is not None and tour_path is not None:
        targets.append((tour_path, request.get("tour_digest"), write_tour(tour)))
    if not request.get("confirm_overwrite"):
        conflicts = []
        for path, base_digest, _ in targets:
            try:
                check_unchanged(path, base_digest)
            except ConflictError as err:
                conflicts.append(str(err))
        if conflicts:
            return 409, {"need": "confirm_overwrite", "message": "; ".join(conflicts)}
    digests = []
    for path, _, data in targets:
        try:
            digests.append(atomic_write(path, data))
        except OSError as err:
            return 500, {"error": f"cannot write {path}: {err.strerror or err}"}
    return 200, {
        "map_path": _display(map_path, base),
        "map_digest": digests[0],
        "tour_path": tour_path and _display(tour_path, base),
        "tour_digest": digests[1] if len(digests) > 1 else None,
        "saved": [_display(p, base) for p, _, _ in targets],
    }
