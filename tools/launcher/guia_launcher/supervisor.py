"""Start a host's services, watch them, restart the crashed ones, stop them all.

One thread per child blocks in `wait()` (no polling); a crash is restarted
after a back-off that starts at `first_backoff_s` and doubles up to
`max_backoff_s`, reset once a run lasted `healthy_s`. A service that keeps
crashing (`FLAPPING_RESTARTS` runs in a row shorter than `healthy_s`) is
said so once, and its crashes are not echoed one by one until it has run
healthy again. Children run in their
own process group and get SIGTERM if the launcher itself dies (Linux
PR_SET_PDEATHSIG), so nothing is left behind. That signal follows the
*thread* that forked, so one long-lived spawner thread forks every child.
"""

from __future__ import annotations

import ctypes
import json
import os
import queue
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

from .manifest import REPO, Manifest, ServiceSpec

# This many short runs in a row: the service keeps crashing (said once).
FLAPPING_RESTARTS = 3


def _die_with_parent() -> None:
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
        except OSError:
            pass


@dataclass
class Child:
    spec: ServiceSpec
    argv: list[str]
    proc: subprocess.Popen[bytes] | None = None
    restarts: int = 0
    state: str = "stopped"  # starting, running, crashed, stopped
    last_exit: int | None = None
    started_at: float = 0.0
    backoff_s: float = 0.0
    short_runs: int = 0  # crashes in a row, each before healthy_s
    thread: threading.Thread | None = None
    log: IO[bytes] | None = field(default=None, repr=False)


class Launcher:
    """Runs the services one host of a manifest runs."""

    def __init__(
        self,
        manifest: Manifest,
        *,
        host: str | None = None,
        log_dir: Path | None = None,
        state_file: Path | None = None,
        extra_flags: Callable[[ServiceSpec], list[str]] | None = None,
        first_backoff_s: float = 0.1,
        max_backoff_s: float = 5.0,
        healthy_s: float = 10.0,
        echo: Callable[[str], None] | None = print,
    ) -> None:
        self.manifest = manifest
        self.host = host
        self.log_dir = log_dir or REPO / "out" / "logs"
        self.state_file = state_file
        self.first_backoff_s = first_backoff_s
        self.max_backoff_s = max_backoff_s
        self.healthy_s = healthy_s
        self.echo = echo or (lambda _line: None)
        self._lock = threading.Lock()
        self._stopping = threading.Event()
        self._spawns: queue.Queue[tuple[Child, threading.Event] | None] = queue.Queue()
        self._spawner = threading.Thread(target=self._spawn_loop, name="spawner", daemon=True)
        self.children: list[Child] = []
        self.manual = [s for s in manifest.for_host(host) if s.manual]
        for spec in manifest.for_host(host):
            if spec.manual:
                continue
            flags = manifest.mesh_flags(spec.host)
            if extra_flags is not None:
                flags += extra_flags(spec)
            self.children.append(Child(spec, spec.argv(flags)))

    # -- running -------------------------------------------------------------
    def start(self) -> None:
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self._spawner.start()
        for child in self.children:
            self._spawn(child)
        self._write_state()

    def _spawn(self, child: Child) -> None:
        """Have the spawner thread fork `child`, and wait until it has."""
        done = threading.Event()
        self._spawns.put((child, done))
        done.wait()

    def _spawn_loop(self) -> None:
        while (item := self._spawns.get()) is not None:
            child, done = item
            try:
                self._fork(child)
            except OSError as exc:
                child.state = "crashed"
                self.echo(f"launcher: cannot start {child.spec.name}: {exc}")
            done.set()

    def _fork(self, child: Child) -> None:
        log_path = self.log_dir / f"{child.spec.name}.log"
        child.log = open(log_path, "ab")  # noqa: SIM115 - closed when the child ends
        child.proc = subprocess.Popen(
            child.argv,
            stdout=child.log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            cwd=REPO,
            start_new_session=True,
            preexec_fn=_die_with_parent,
        )
        child.state = "running"
        child.started_at = time.monotonic()
        self.echo(f"launcher: {child.spec.name} started (pid {child.proc.pid}, log {log_path})")
        child.thread = threading.Thread(target=self._watch, args=(child, child.proc), daemon=True)
        child.thread.start()

    def _watch(self, child: Child, proc: subprocess.Popen[bytes]) -> None:
        code = proc.wait()
        with self._lock:
            if child.log is not None:
                child.log.close()
            child.last_exit = code
            if self._stopping.is_set():
                child.state = "stopped"
                return
            ran_s = time.monotonic() - child.started_at
            child.state = "crashed"
            child.short_runs = child.short_runs + 1 if ran_s < self.healthy_s else 0
            if child.short_runs == FLAPPING_RESTARTS:
                self.echo(
                    f"launcher: {child.spec.name} keeps crashing ({child.short_runs} runs in a row"
                    f" under {self.healthy_s:.0f} s, last exit {code}); restarting it with back-off"
                    f" up to {self.max_backoff_s:.1f} s, quietly until it runs {self.healthy_s:.0f} s"
                )
            elif child.short_runs < FLAPPING_RESTARTS:
                self.echo(f"launcher: {child.spec.name} exited with {code} after {ran_s:.1f} s")
            if not child.spec.restart:
                self._write_state()
                return
            child.backoff_s = (
                self.first_backoff_s
                if ran_s >= self.healthy_s or child.backoff_s == 0
                else min(child.backoff_s * 2, self.max_backoff_s)
            )
            delay = child.backoff_s
            self._write_state()
        if self._stopping.wait(delay):
            return
        with self._lock:
            if self._stopping.is_set():
                return
            child.restarts += 1
            if child.short_runs < FLAPPING_RESTARTS:
                self.echo(
                    f"launcher: restarting {child.spec.name} (restart {child.restarts},"
                    f" back-off {delay:.1f} s)"
                )
            self._spawn(child)
            self._write_state()

    def crashed(self) -> list[str]:
        """Services not running now (a crash not yet restarted, or restart off)."""
        with self._lock:
            return [c.spec.name for c in self.children if c.state == "crashed"]

    def status(self) -> list[dict[str, object]]:
        with self._lock:
            return [
                {
                    "service": c.spec.name,
                    "host": c.spec.host,
                    "impl": c.spec.impl,
                    "state": c.state,
                    "pid": c.proc.pid if c.proc is not None and c.state == "running" else None,
                    "restarts": c.restarts,
                    "last_exit": c.last_exit,
                }
                for c in self.children
            ]

    def _write_state(self) -> None:
        if self.state_file is None:
            return
        tmp = self.state_file.with_suffix(".tmp")
        tmp.write_text(json.dumps(self.status_unlocked(), indent=1))
        tmp.replace(self.state_file)

    def status_unlocked(self) -> list[dict[str, object]]:
        return [
            {
                "service": c.spec.name,
                "state": c.state,
                "pid": c.proc.pid if c.proc is not None and c.state == "running" else None,
                "restarts": c.restarts,
            }
            for c in self.children
        ]

    # -- stopping ------------------------------------------------------------
    def stop(self, timeout_s: float = 5.0) -> None:
        """SIGTERM every process group, SIGKILL what is left after `timeout_s`."""
        self._stopping.set()
        self._spawns.put(None)
        with self._lock:
            procs = [c.proc for c in self.children if c.proc is not None]
        for proc in procs:
            _signal_group(proc, signal.SIGTERM)
        deadline = time.monotonic() + timeout_s
        for proc in procs:
            try:
                proc.wait(max(0.05, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                self.echo(f"launcher: pid {proc.pid} ignored SIGTERM; killing it")
            _signal_group(proc, signal.SIGKILL)  # whatever the service itself left in its group
            proc.wait()
        for c in self.children:
            c.state = "stopped"
        self._write_state()


def _signal_group(proc: subprocess.Popen[bytes], sig: int) -> None:
    try:
        os.killpg(proc.pid, sig)
    except ProcessLookupError:
        pass
