"""Deployment manifests (`deploy/*.toml`): parse, validate, turn entries into argv.

A manifest names the robot, the clock, its hosts (each with a Zenoh config and
optionally the router endpoint the launcher itself serves) and its services
(each with a host, an implementation by name and its parameters). The
implementations are `deploy/implementations.toml`, extended by the manifest's
own `[implementations]` table, so a new service needs no change elsewhere.
`extends = "sim.toml"` starts from another manifest (relative to this one)
and merges this one's tables over it (a service given another `impl` takes
only the new parameters); `enabled = false` drops a service.
"""

from __future__ import annotations

import os
import shutil
import sys
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .wifi import WifiClient, WifiError, WifiServer
from .wifi import parse as parse_wifi

REPO = Path(__file__).resolve().parents[3]
IMPLEMENTATIONS = REPO / "deploy" / "implementations.toml"


class ManifestError(ValueError):
    """A manifest that cannot be run; the message names the file and the entry."""


@dataclass
class Host:
    name: str
    zenoh: Path | None
    router: str | None
    rate_limits: dict[str, float] = field(default_factory=dict)
    # `[hosts.X.wifi]`: the robot's TLS gateway, or a laptop's certificate and login (wifi.py).
    wifi: WifiServer | WifiClient | None = None


@dataclass
class ServiceSpec:
    name: str
    host: str
    impl: str
    command: list[str]
    params: dict[str, Any]
    restart: bool = True
    # Run by a person, not the launcher (the console): the launcher prints how.
    manual: bool = False

    def argv(self, mesh_flags: list[str]) -> list[str]:
        return [*self.command, *mesh_flags, *param_flags(self.params)]


@dataclass
class Manifest:
    path: Path
    robot_id: str
    clock: str
    hosts: dict[str, Host]
    services: dict[str, ServiceSpec]

    def for_host(self, host: str | None) -> list[ServiceSpec]:
        """The services `host` runs (all of them for None or "all")."""
        if host in (None, "all"):
            return list(self.services.values())
        if host not in self.hosts:
            raise ManifestError(f"{self.path}: no host {host!r} (hosts: {', '.join(self.hosts)})")
        return [s for s in self.services.values() if s.host == host]

    def mesh_flags(self, host: str) -> list[str]:
        h = self.hosts[host]
        flags = ["--robot-id", self.robot_id, "--clock", self.clock]
        if h.zenoh is not None:
            flags += ["--config", str(h.zenoh)]
        return flags


def param_flags(params: dict[str, Any]) -> list[str]:
    """`{"robot_radius_m": 0.2, "debug": False}` -> `["--robot-radius-m=0.2", "--debug=false"]`."""
    flags = []
    for name, value in params.items():
        if isinstance(value, bool):
            value = "true" if value else "false"
        elif isinstance(value, list):
            value = ",".join(str(v) for v in value)
        flags.append(f"--{name.replace('_', '-')}={value}")
    return flags


def rust_dir() -> Path:
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    return target / ("release" if os.environ.get("GUIA_PROFILE") == "release" else "debug")


def resolve_argv0(argv0: str, where: str) -> str:
    """`{rust}/guia-map` -> the built binary; a bare name -> the venv's script or PATH."""
    if "{rust}" in argv0:
        path = Path(argv0.replace("{rust}", str(rust_dir())))
        if not path.is_file():
            raise ManifestError(f"{where}: {path} is not built (run `just build`)")
        return str(path)
    if "/" in argv0:
        path = Path(argv0) if Path(argv0).is_absolute() else REPO / argv0
        if not path.is_file():
            raise ManifestError(f"{where}: no such program {path}")
        return str(path)
    venv_bin = Path(sys.executable).parent / argv0
    if venv_bin.is_file():
        return str(venv_bin)
    found = shutil.which(argv0)
    if found is None:
        raise ManifestError(
            f"{where}: command {argv0!r} not found in the venv or PATH (run `just setup`)"
        )
    return found


def _table(doc: dict[str, Any], key: str, where: str) -> dict[str, Any]:
    value = doc.get(key, {})
    if not isinstance(value, dict):
        raise ManifestError(f"{where}: `{key}` must be a table")
    return value


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out


def read(path: Path, seen: tuple[Path, ...] = ()) -> dict[str, Any]:
    """The manifest's document with its `extends` chain merged in."""
    if path.resolve() in seen:
        raise ManifestError(f"{path}: `extends` loops back to itself")
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ManifestError(f"{path}: no such manifest") from None
    except tomllib.TOMLDecodeError as exc:
        raise ManifestError(f"{path}: not valid TOML: {exc}") from None
    parent = doc.pop("extends", None)
    if parent is None:
        return doc
    base = read(path.parent / parent, (*seen, path.resolve()))
    merged = _merge(base, doc)
    # A service given another implementation takes only the new one's parameters.
    for name, svc in doc.get("services", {}).items():
        old = base.get("services", {}).get(name, {})
        if "impl" in svc and svc["impl"] != old.get("impl", name):
            merged["services"][name]["params"] = dict(svc.get("params", {}))
    return merged


def load(path: str | Path, *, resolve: bool = True) -> Manifest:
    """Read and check a manifest; ManifestError names what is wrong and where."""
    path = Path(path)
    doc = read(path)
    impls = tomllib.loads(IMPLEMENTATIONS.read_text(encoding="utf-8"))
    impls.update(_table(doc, "implementations", str(path)))
    clock = doc.get("clock", "wall")
    if clock not in ("wall", "sim"):
        raise ManifestError(f'{path}: clock must be "wall" or "sim", not {clock!r}')
    hosts: dict[str, Host] = {}
    for name, h in _table(doc, "hosts", str(path)).items():
        zenoh = h.get("zenoh")
        zpath = None
        if zenoh:
            zpath = Path(zenoh) if Path(zenoh).is_absolute() else REPO / zenoh
            if not zpath.is_file():
                raise ManifestError(f"{path}: [hosts.{name}] zenoh config {zpath} does not exist")
        if not h.get("enabled", True):
            continue
        wifi = None
        if "wifi" in h:
            try:
                wifi = parse_wifi(h["wifi"], f"{path}: [hosts.{name}.wifi]", REPO)
            except WifiError as exc:
                raise ManifestError(str(exc)) from None
        hosts[name] = Host(name, zpath, h.get("router"), dict(h.get("rate_limits", {})), wifi)
    if not hosts:
        raise ManifestError(f"{path}: no [hosts.*] table")
    services: dict[str, ServiceSpec] = {}
    for name, s in _table(doc, "services", str(path)).items():
        where = f"{path}: [services.{name}]"
        if not s.get("enabled", True):
            continue
        host = s.get("host")
        if host not in hosts:
            raise ManifestError(f"{where}: host {host!r} is not one of {', '.join(hosts)}")
        impl = s.get("impl", name)
        if impl not in impls:
            raise ManifestError(
                f"{where}: impl {impl!r} is unknown (known: {', '.join(sorted(impls))})"
            )
        command = list(impls[impl].get("command", []))
        if not command:
            raise ManifestError(f"{where}: implementation {impl!r} has no command")
        if resolve:
            command[0] = resolve_argv0(command[0], where)
        params = s.get("params", {})
        if not isinstance(params, dict):
            raise ManifestError(f"{where}: params must be a table")
        services[name] = ServiceSpec(
            name,
            host,
            impl,
            command,
            dict(params),
            bool(s.get("restart", True)),
            bool(s.get("manual", False)),
        )
    robot_id = doc.get("robot_id", "guia")
    if not isinstance(robot_id, str) or not robot_id or "/" in robot_id:
        raise ManifestError(f"{path}: robot_id must be one key chunk, not {robot_id!r}")
    return Manifest(path, robot_id, clock, hosts, services)
