"""The wifi link between the robot and the laptops: Zenoh configs built from the manifest.

The robot's services keep their loopback router (plain TCP on 127.0.0.1). The
wifi side is a second router, the *gateway*, that the robot's launcher opens
from `[hosts.robot.wifi]`: it listens on TLS (client certificates required),
authenticates every session against a user/password dictionary, filters
messages with the access-control list of its Zenoh file and downsamples the
streams named in `[hosts.robot.rate_limits]` on their way out to the wifi.
A laptop host with `[hosts.laptop.wifi]` gets one Zenoh file written next to
its credentials (mode 0600) holding its certificate files and login, which
its services (and the console run by hand) are given as `--config`.

    [hosts.robot.wifi]                  [hosts.laptop.wifi]
    zenoh = "deploy/zenoh/robot-wifi.json5"   credentials = "deploy/secrets/operator.credentials"
    listen = "tls/0.0.0.0:7448"               root_ca = "deploy/secrets/ca.pem"
    users = "deploy/secrets/users.txt"        certificate = "deploy/secrets/operator.pem"
    root_ca / certificate / private_key       private_key = "deploy/secrets/operator.key"
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import zenoh

KEYS_MD = Path(__file__).resolve().parents[3] / "proto" / "KEYS.md"
_SERVER_FIELDS = ("zenoh", "listen", "users", "root_ca", "certificate", "private_key")
_CLIENT_FIELDS = ("credentials", "root_ca", "certificate", "private_key")


class WifiError(ValueError):
    """A wifi setting that cannot work; the message names the file, table and field."""


@dataclass
class WifiServer:
    """The robot's gateway: where it listens and the files that secure it."""

    zenoh: Path
    listen: str
    users: Path
    root_ca: Path
    certificate: Path
    private_key: Path


@dataclass
class WifiClient:
    """A laptop's side of the link: its certificate and its login."""

    credentials: Path
    root_ca: Path
    certificate: Path
    private_key: Path


def parse(table: Any, where: str, repo: Path) -> WifiServer | WifiClient:
    """`[hosts.X.wifi]` -> a server (it has `listen`) or a client; paths relative to the repo."""
    if not isinstance(table, dict):
        raise WifiError(f"{where}: must be a table")
    server = "listen" in table
    fields = _SERVER_FIELDS if server else _CLIENT_FIELDS
    unknown = sorted(set(table) - set(fields))
    if unknown:
        raise WifiError(f"{where}: unknown field {unknown[0]!r} (a {'robot' if server else 'laptop'} "
                        f"side takes {', '.join(fields)})")  # fmt: skip
    values: dict[str, Any] = {}
    for name in fields:
        value = table.get(name)
        if not isinstance(value, str) or not value:
            raise WifiError(f"{where}: `{name}` is missing (a string)")
        values[name] = (
            value
            if name == "listen"
            else (Path(value) if Path(value).is_absolute() else repo / value)
        )
    if server:
        if not values["listen"].startswith("tls/"):
            raise WifiError(f"{where}: listen = {values['listen']!r} must be a tls/ endpoint")
        return WifiServer(**values)
    return WifiClient(**values)


def check_files(wifi: WifiServer | WifiClient, where: str) -> None:
    """Every file named exists; else say which and how to make it."""
    for name, value in vars(wifi).items():
        if isinstance(value, Path) and not value.is_file():
            hint = "" if name == "zenoh" else " (run `just certs`, see deploy/README.md)"
            raise WifiError(f"{where}: `{name}` file {value} does not exist{hint}")


def stream_keys(keys_md: Path = KEYS_MD) -> set[str]:
    """The keys proto/KEYS.md gives the `stream` class (the only ones that may be thinned)."""
    keys = set()
    for line in keys_md.read_text(encoding="utf-8").splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) >= 3 and cells[2] == "stream" and (m := re.fullmatch(r"`([^`]+)`", cells[0])):
            keys.add(m.group(1))
    return keys


def downsampling(rate_limits: dict[str, Any], robot_id: str, where: str) -> list[dict[str, Any]]:
    """Zenoh `downsampling` for the puts that leave on TLS links: one rule per stream key, in Hz.

    Events (commands, acks, incidents, state) are refused here: they are never thinned.
    """
    streams = stream_keys()
    rules = []
    for key, hz in sorted(rate_limits.items()):
        if key not in streams:
            kind = (
                "an event (never dropped)"
                if f"`{key}`" in KEYS_MD.read_text(encoding="utf-8")
                else "not in proto/KEYS.md"
            )
            raise WifiError(
                f"{where}: rate_limits {key!r} is {kind}; only stream keys may be limited"
            )
        if isinstance(hz, bool) or not isinstance(hz, int | float) or hz <= 0:
            raise WifiError(
                f"{where}: rate_limits {key!r} = {hz!r} must be a positive number of Hz"
            )
        rules.append({"key_expr": f"guia/{robot_id}/{key}", "freq": float(hz)})
    if not rules:
        return []
    return [
        {
            "id": "wifi_egress",
            "link_protocols": ["tls"],
            "flows": ["egress"],
            "messages": ["put"],
            "rules": rules,
        }
    ]


def _load(path: Path, where: str) -> zenoh.Config:
    try:
        return zenoh.Config.from_file(str(path))
    except Exception as exc:  # zenoh raises its own ZError for a bad file
        raise WifiError(f"{where}: Zenoh config {path} does not load: {exc}") from None


def _insert(conf: zenoh.Config, values: dict[str, Any], where: str) -> None:
    for key, value in values.items():
        try:
            conf.insert_json5(key, json.dumps(value))
        except Exception as exc:
            raise WifiError(f"{where}: cannot set {key} in the Zenoh config: {exc}") from None


def gateway_config(
    wifi: WifiServer, *, local_router: str, rate_limits: dict[str, Any], robot_id: str, where: str
) -> zenoh.Config:
    """The gateway's Zenoh config: the policy file plus the manifest's endpoints, files and rates."""
    check_files(wifi, where)
    conf = _load(wifi.zenoh, where)
    _insert(conf, {
        "mode": "router",
        "listen/endpoints": [wifi.listen],
        "connect/endpoints": [local_router.replace("0.0.0.0", "127.0.0.1")],
        "transport/link/tls/root_ca_certificate": str(wifi.root_ca),
        "transport/link/tls/listen_certificate": str(wifi.certificate),
        "transport/link/tls/listen_private_key": str(wifi.private_key),
        "transport/link/tls/enable_mtls": True,
        "transport/auth/usrpwd/dictionary_file": str(wifi.users),
    }, where)  # fmt: skip
    ds = downsampling(rate_limits, robot_id, where)
    if ds:
        _insert(conf, {"downsampling": ds}, where)
    return conf


def read_credentials(path: Path, where: str) -> tuple[str, str]:
    try:
        text = path.read_text(encoding="utf-8").strip()
    except OSError as exc:
        raise WifiError(f"{where}: cannot read credentials {path}: {exc.strerror}") from None
    user, sep, password = text.partition(":")
    if not sep or not user or not password or "\n" in text:
        raise WifiError(f"{where}: credentials {path} must be one line `user:password`")
    return user, password


def client_config(wifi: WifiClient, base: Path | None, where: str) -> zenoh.Config:
    """A laptop's Zenoh config: its host file plus its certificate files and login."""
    check_files(wifi, where)
    conf = _load(base, where) if base is not None else zenoh.Config()
    user, password = read_credentials(wifi.credentials, where)
    _insert(conf, {
        "transport/link/tls/root_ca_certificate": str(wifi.root_ca),
        "transport/link/tls/connect_certificate": str(wifi.certificate),
        "transport/link/tls/connect_private_key": str(wifi.private_key),
        "transport/link/tls/enable_mtls": True,
        "transport/auth/usrpwd/user": user,
        "transport/auth/usrpwd/password": password,
    }, where)  # fmt: skip
    return conf


def write_client_config(wifi: WifiClient, base: Path | None, host: str, where: str) -> Path:
    """Write the laptop's config next to its credentials (0600: it holds the password)."""
    conf = client_config(wifi, base, where)
    out = wifi.credentials.parent / f"zenoh-{host}.json5"
    fd = os.open(out, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(
            "// Written by guia-launch from the manifest and the credentials: do not edit, do not share.\n"
        )
        f.write(str(conf))
        f.write("\n")
    os.chmod(out, 0o600)
    return out
