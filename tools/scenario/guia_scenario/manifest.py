"""A scenario's manifest: deploy/sim.toml with the run's overrides, and the
few facts the runner reads from the map and tour files (default start pose)."""

from __future__ import annotations

import math
import tomllib
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[3]
SIM_MANIFEST = REPO / "deploy" / "sim.toml"
# Its [services.base]: the PIC bridge as the robot runs it (`--base emulated-pic`).
ROBOT_MANIFEST = REPO / "deploy" / "robot.toml"


class ScenarioError(ValueError):
    """Bad scenario input: the message names the file, line or option."""


@dataclass
class Overrides:
    map: str | None = None
    tour: str | None = None
    sounds: str | None = None
    seed: int | None = None
    visitors: int | None = None
    random_obstacles: float | None = None
    speedup: float | None = None
    battery: float | None = None
    start: tuple[float, float, float] | None = None
    record: str | None = None
    # "service.param=value" settings, applied last.
    settings: list[str] = field(default_factory=list)


def load_manifest(path: Path = SIM_MANIFEST) -> dict[str, Any]:
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as err:
        raise ScenarioError(f"{path}: cannot read the manifest: {err.strerror}") from err
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"{path}: not valid TOML: {err}") from err


def _parse_value(text: str) -> Any:
    """A `--set` value as TOML would read it (number, bool, string)."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def _params(manifest: dict[str, Any], service: str) -> dict[str, Any]:
    services = manifest.get("services", {})
    if service not in services:
        raise ScenarioError(f"manifest has no [services.{service}]")
    return services[service].setdefault("params", {})


def apply_overrides(manifest: dict[str, Any], o: Overrides) -> dict[str, Any]:
    """The manifest with the run's overrides (a new dict; the input is untouched)."""
    m: dict[str, Any] = tomllib.loads(dumps(manifest))  # deep copy through TOML
    services = m.get("services", {})
    base = "base"
    if o.map:
        _params(m, "map")["map"] = o.map
        _params(m, base)["map"] = o.map
    if o.tour:
        _params(m, "map")["tour"] = o.tour
    if o.sounds:
        _params(m, "sound")["sounds"] = o.sounds
    if o.seed is not None:
        _params(m, base)["seed"] = o.seed
    if o.visitors is not None:
        _params(m, base)["visitors"] = o.visitors
    if o.random_obstacles is not None:
        _params(m, base)["random_obstacle_probability"] = o.random_obstacles
    if o.speedup is not None:
        _params(m, base)["speedup"] = o.speedup
    if o.battery is not None:
        _params(m, base)["battery_initial_fraction"] = o.battery
    if o.start is not None:
        p = _params(m, base)
        p["start_x_m"], p["start_y_m"], p["start_yaw_rad"] = o.start
    if "viewer" in services:
        if o.record:
            _params(m, "viewer")["record"] = o.record
        else:
            del services["viewer"]  # headless: nobody watches
    for setting in o.settings:
        target, sep, value = setting.partition("=")
        service, dot, param = target.partition(".")
        if not sep or not dot or not service or not param:
            raise ScenarioError(f"--set expects SERVICE.PARAM=VALUE, got {setting!r}")
        _params(m, service)[param] = _parse_value(value)
    return m


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def dumps(doc: dict[str, Any]) -> str:
    """TOML text of a manifest-like document (scalars, lists, nested tables)."""
    out: list[str] = []

    def table(prefix: str, d: dict[str, Any]) -> None:
        scalars = {k: v for k, v in d.items() if not isinstance(v, dict)}
        tables = {k: v for k, v in d.items() if isinstance(v, dict)}
        if prefix and (scalars or not tables):
            out.append(f"\n[{prefix}]")
        for k, v in scalars.items():
            out.append(f"{k} = {_toml_value(v)}")
        for k, v in tables.items():
            table(f"{prefix}.{k}" if prefix else k, v)

    table("", doc)
    return "\n".join(out).lstrip("\n") + "\n"


def _resolve(path: str) -> Path:
    p = Path(path)
    return p if p.is_absolute() else REPO / p


def _xml_root(path: str, what: str) -> ET.Element:
    p = _resolve(path)
    try:
        return ET.parse(p).getroot()
    except OSError as err:
        raise ScenarioError(f"{p}: cannot read the {what}: {err.strerror}") from err
    except ET.ParseError as err:
        line, col = err.position
        raise ScenarioError(f"{p}:{line}:{col}: malformed {what}: {err}") from err


def map_scale_m(map_path: str) -> float:
    """Metres per map unit (the seed's `pxcm` is map units per centimetre)."""
    root = _xml_root(map_path, "map")
    try:
        pxcm = float(root.get("pxcm", "1"))
    except ValueError as err:
        raise ScenarioError(f"{map_path}: <mapa pxcm=...> is not a number") from err
    if not pxcm > 0:
        raise ScenarioError(f"{map_path}: <mapa pxcm=...> must be > 0")
    return 0.01 / pxcm


def first_goal_pose(map_path: str, tour_path: str) -> tuple[float, float, float]:
    """The default start: the tour's first goal, yaw 0, in metres."""
    scale = map_scale_m(map_path)
    root = _xml_root(tour_path, "tour")
    first = root.find("objetivo")
    if first is None:
        raise ScenarioError(f"{tour_path}: the tour has no <objetivo>")
    try:
        x, y = float(first.get("x", "")), float(first.get("y", ""))
    except ValueError as err:
        raise ScenarioError(
            f"{tour_path}: first <objetivo id={first.get('id')!r}>: x and y must be numbers"
        ) from err
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ScenarioError(f"{tour_path}: first <objetivo>: x and y must be finite")
    return (x * scale, y * scale, 0.0)


def tour_goal_count(tour_path: str) -> int:
    return len(_xml_root(tour_path, "tour").findall("objetivo"))
