"""Starting and stopping a manifest's services for one scenario run.

The lead's launcher (`tools/launcher/guia_launcher`) owns starting manifests;
until its library API is in place the runner uses this small starter, which
follows the same rules (deploy/implementations.toml, `[services.X.params]` as
`--name=value` flags, the manifest's clock) on an isolated mesh.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .manifest import REPO, ScenarioError

IMPLEMENTATIONS = REPO / "deploy" / "implementations.toml"


def rust_dir() -> Path:
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    return target / ("release" if os.environ.get("GUIA_PROFILE") == "release" else "debug")


def resolve(argv0: str) -> str:
    if "{rust}" in argv0:
        path = Path(argv0.replace("{rust}", str(rust_dir())))
        if not path.is_file():
            raise ScenarioError(f"{path} is not built: run `just build`")
        return str(path)
    if "/" in argv0:
        return str(REPO / argv0)
    venv_bin = Path(sys.executable).parent / argv0
    if venv_bin.is_file():
        return str(venv_bin)
    found = shutil.which(argv0)
    if found is None:
        raise ScenarioError(f"command {argv0!r} not found (venv bin or PATH): run `just setup`")
    return found


def param_flags(params: dict[str, Any]) -> list[str]:
    flags = []
    for name, value in params.items():
        if isinstance(value, bool):
            value = "true" if value else "false"
        flags.append(f"--{name.replace('_', '-')}={value}")
    return flags


@dataclass
class Process:
    name: str
    argv: list[str]
    proc: subprocess.Popen[bytes]
    log_path: Path


class LocalStack:
    """The manifest's services as child processes, logs in `log_dir`."""

    def __init__(self, manifest: dict[str, Any], *, mesh_flags: list[str], log_dir: Path):
        self.manifest = manifest
        self.mesh_flags = mesh_flags
        self.log_dir = log_dir
        self.processes: list[Process] = []
        impls = tomllib.loads(IMPLEMENTATIONS.read_text(encoding="utf-8"))
        self.commands: list[tuple[str, list[str]]] = []
        clock = ["--clock", "sim"] if manifest.get("clock") == "sim" else []
        for name, svc in manifest.get("services", {}).items():
            impl = svc.get("impl", name)
            if impl not in impls:
                raise ScenarioError(f"[services.{name}] impl {impl!r} is not in {IMPLEMENTATIONS}")
            argv = list(impls[impl]["command"])
            argv[0] = resolve(argv[0])
            self.commands.append(
                (name, [*argv, *mesh_flags, *clock, *param_flags(svc.get("params", {}))])
            )

    def start(self) -> None:
        self.log_dir.mkdir(parents=True, exist_ok=True)
        for name, argv in self.commands:
            log_path = self.log_dir / f"{name}.log"
            log = open(log_path, "wb")  # noqa: SIM115 - closed with the process
            proc = subprocess.Popen(
                argv, stdout=log, stderr=subprocess.STDOUT, cwd=REPO, start_new_session=True
            )
            log.close()
            self.processes.append(Process(name, argv, proc, log_path))

    def crashed(self) -> list[str]:
        """Services that exited, with the end of their log."""
        out = []
        for p in self.processes:
            if p.proc.poll() is not None:
                tail = p.log_path.read_text(errors="replace")[-1500:]
                out.append(f"{p.name} exited with {p.proc.returncode}:\n{tail}")
        return out

    def stop(self, timeout_s: float = 5.0) -> None:
        for p in self.processes:
            if p.proc.poll() is None:
                os.killpg(p.proc.pid, signal.SIGTERM)
        deadline = time.monotonic() + timeout_s
        for p in self.processes:
            try:
                p.proc.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                os.killpg(p.proc.pid, signal.SIGKILL)
                p.proc.wait(timeout_s)
