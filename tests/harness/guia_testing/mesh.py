"""An isolated Zenoh for one test: a router on a free loopback port, multicast off."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import time
import uuid
from pathlib import Path

from guia_launcher.main import open_router
from guia_mesh import MeshOptions

from .paths import REPO, resolve_command


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def peer_config_json5(router: str) -> str:
    """A Zenoh config file's text: a peer on loopback connected to `router`, no multicast."""
    return (
        f'{{ mode: "peer", connect: {{ endpoints: ["{router}"] }},'
        ' listen: { endpoints: ["tcp/127.0.0.1:0"] },'
        " scouting: { multicast: { enabled: false } },"
        " transport: { link: { tx: { lease: 1000 } } } }"
    )


class Mesh:
    """One router and a robot id nobody else uses: tests never cross-talk."""

    def __init__(self, robot_id: str | None = None) -> None:
        self.port = free_port()
        self.endpoint = f"tcp/127.0.0.1:{self.port}"
        self.robot_id = robot_id or f"t{uuid.uuid4().hex[:10]}"
        self.router = open_router(self.endpoint, lease_ms=1000)

    def options(self, *, clock: str = "wall", log_level: str = "info") -> MeshOptions:
        return MeshOptions(
            mode="peer",
            connect=[self.endpoint],
            listen=["tcp/127.0.0.1:0"],
            no_multicast_scouting=True,
            cfg=["transport/link/tx/lease:1000"],
            robot_id=self.robot_id,
            clock=clock,
            log_level=log_level,
        )

    def args(self, *, clock: str = "wall") -> list[str]:
        """The flags that put a service on this mesh."""
        return self.options(clock=clock).to_flags()

    def close(self) -> None:
        self.router.close()


class Service:
    """A real service binary running on a Mesh; its log goes to a file."""

    def __init__(
        self, command: str, args: list[str], log_path: Path, env: dict[str, str] | None = None
    ) -> None:
        self.command = command
        self.log_path = log_path
        self._log = open(log_path, "wb")
        self.proc = subprocess.Popen(
            [resolve_command(command), *args],
            stdout=self._log,
            stderr=subprocess.STDOUT,
            cwd=REPO,
            env={**os.environ, **(env or {})},
            start_new_session=True,
        )

    @property
    def running(self) -> bool:
        return self.proc.poll() is None

    def log_text(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors="replace")

    def signal(self, sig: int) -> None:
        if self.running:
            os.killpg(self.proc.pid, sig)

    def stop(self, timeout_s: float = 5.0) -> int | None:
        """SIGTERM, then SIGKILL after `timeout_s`; returns the exit code."""
        if self.running:
            self.signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.signal(signal.SIGKILL)
                self.proc.wait(timeout_s)
        self._log.close()
        return self.proc.returncode


def service_name(command: str) -> str:
    """The liveliness name a binary declares: guia-global-planner -> global_planner."""
    name = Path(command).name.removeprefix("guia-").replace("-", "_")
    return {"sim": "simulator"}.get(name, name)


def wait_until(predicate, timeout_s: float, interval_s: float = 0.02) -> bool:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(interval_s)
    return bool(predicate())
