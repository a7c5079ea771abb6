"""Starting and stopping a scenario's services through the launcher's library
(`tools/launcher/guia_launcher`): the run's manifest is written to the log
directory with a unique robot id, a Zenoh config pointing at the run's own
router, and restarts off (a crash during a scenario is a failure, not
something to hide), except in a chaos run, where the launcher restarts what
was killed as it would on the robot."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

from guia_launcher.manifest import ManifestError, load
from guia_launcher.supervisor import Launcher

from .manifest import ScenarioError, dumps

# With restarts on, a service that crashed this often is a failure of the run.
RESTARTS_BEFORE_FAILING = 3


def zenoh_config(endpoint: str) -> str:
    """JSON5 for every service of the run: a peer on loopback, connected to `endpoint`."""
    return json.dumps(
        {
            "mode": "peer",
            "connect": {"endpoints": [endpoint]},
            "listen": {"endpoints": ["tcp/127.0.0.1:0"]},
            "scouting": {"multicast": {"enabled": False}},
            "transport": {"link": {"tx": {"lease": 1000}}},
        },
        indent=2,
    )


def run_manifest(
    manifest: dict[str, Any], *, robot_id: str, endpoint: str, log_dir: Path, restart: bool = False
) -> dict[str, Any]:
    """The manifest as this run starts it (a new dict)."""
    m = copy.deepcopy(manifest)
    m["robot_id"] = robot_id
    zpath = log_dir / "zenoh.json5"
    zpath.write_text(zenoh_config(endpoint))
    for host in m.get("hosts", {}).values():
        host["zenoh"] = str(zpath)
        host.pop("router", None)
    for svc in m.get("services", {}).values():
        svc["restart"] = restart
    brain = m.get("services", {}).get("brain")
    if brain is not None:
        # The run's saved tour goes with its logs (a run's robot id is its own anyway).
        brain.setdefault("params", {})["progress_file"] = str(log_dir / "brain-progress.json")
    return m


class Stack:
    """The run's services, started and watched by the launcher."""

    def __init__(
        self,
        manifest: dict[str, Any],
        *,
        robot_id: str,
        endpoint: str,
        log_dir: Path,
        restart: bool = False,
    ):
        self.log_dir = log_dir
        self.restart = restart
        self.manifest = run_manifest(
            manifest, robot_id=robot_id, endpoint=endpoint, log_dir=log_dir, restart=restart
        )
        path = log_dir / "manifest.toml"
        path.write_text(dumps(self.manifest))
        try:
            self.launcher = Launcher(load(path), log_dir=log_dir, echo=None)
        except ManifestError as err:
            raise ScenarioError(str(err)) from err

    def start(self) -> None:
        self.launcher.start()

    def crashed(self) -> list[str]:
        """Services that exited, each with its exit code and the end of its log
        (with restarts on, only one that crashed again and again: the launcher
        restarts the rest)."""
        out = []
        for st in self.launcher.status():
            restarts = st["restarts"]
            again = isinstance(restarts, int) and restarts >= RESTARTS_BEFORE_FAILING
            if st["state"] != "crashed" or self.restart and not again:
                continue
            log = self.log_dir / f"{st['service']}.log"
            tail = log.read_text(errors="replace")[-1500:] if log.is_file() else ""
            out.append(f"{st['service']} exited with {st['last_exit']}:\n{tail or '(no output)'}")
        return out

    def stop(self) -> None:
        self.launcher.stop()
