"""Fixtures: `mesh` (isolated Zenoh), `probe` (the test's node), `service` (real binaries)."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from .mesh import Mesh, Service, service_name
from .probe import Probe


@pytest.fixture
def mesh() -> Iterator[Mesh]:
    m = Mesh()
    yield m
    m.close()


@pytest.fixture
def probe(mesh: Mesh) -> Iterator[Probe]:
    p = Probe(mesh.options())
    yield p
    p.close()


@pytest.fixture
def service(
    mesh: Mesh, probe: Probe, tmp_path: Path, request: pytest.FixtureRequest
) -> Iterator[Callable[..., Service]]:
    """Start a real service: `service("guia-map", "--map=maps/x.xml", clock="sim")`.

    Waits until its liveliness token is up (pass `wait_alive=False` not to),
    stops it at teardown, and prints its log when the test failed.
    """
    started: list[Service] = []

    def start(
        command: str,
        *params: str,
        clock: str = "wall",
        wait_alive: bool = True,
        alive_name: str | None = None,
        timeout_s: float = 30.0,
        env: dict[str, str] | None = None,
    ) -> Service:
        name = alive_name or service_name(command)
        log = tmp_path / f"{name}-{len(started)}.log"
        if command == "guia-brain" and not any(p.startswith("--progress-file") for p in params):
            # Its saved tour in the test's own directory, not the checkout's out/state.
            params = (*params, f"--progress-file={tmp_path / f'brain-{len(started)}.json'}")
        svc = Service(command, [*mesh.args(clock=clock), *params], log, env)
        started.append(svc)
        if wait_alive:
            deadline = time.monotonic() + timeout_s
            while name not in probe.alive():
                if not svc.running:  # no point waiting for a token that will not come
                    raise AssertionError(
                        f"{command} exited with {svc.proc.returncode} before alive/{name} was up"
                        f"\n--- {command} log ---\n{svc.log_text()}"
                    )
                if time.monotonic() > deadline:
                    raise AssertionError(
                        f"alive/{name} not up within {timeout_s} s\n--- {command} log ---\n{svc.log_text()}"
                    )
                time.sleep(0.05)
        return svc

    yield start
    failed = getattr(request.node, "rep_call", None) is not None and request.node.rep_call.failed
    for svc in reversed(started):
        svc.stop()
        if failed:
            print(f"--- {svc.command} log ({svc.log_path}) ---\n{svc.log_text()[-4000:]}")


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo) -> Iterator[None]:  # type: ignore[type-arg]
    outcome = yield
    rep = outcome.get_result()
    setattr(item, f"rep_{rep.when}", rep)
