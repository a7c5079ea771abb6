"""The launcher over a real manifest: restart after SIGKILL, clean stop, bad manifests."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest
from guia_launcher import ManifestError, load
from guia_mesh import MeshOptions
from guia_testing.mesh import free_port, peer_config_json5, wait_until
from guia_testing.probe import Probe

REPO = Path(__file__).resolve().parents[2]


def write_manifest(tmp: Path, *, services: str) -> tuple[Path, str, str]:
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    robot_id = f"t{uuid.uuid4().hex[:10]}"
    (tmp / "zenoh.json5").write_text(peer_config_json5(endpoint))
    manifest = tmp / "manifest.toml"
    manifest.write_text(
        f'robot_id = "{robot_id}"\nclock = "wall"\n'
        f'[hosts.robot]\nzenoh = "{tmp / "zenoh.json5"}"\nrouter = "{endpoint}"\n'
        '[implementations.echo]\ncommand = ["{rust}/guia-mesh-echo"]\n' + services
    )
    return manifest, endpoint, robot_id


SERVICES = """
[services.mesh_echo]
host = "robot"
impl = "echo"
[services.timer]
host = "robot"
impl = "timer"
"""


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie still answers kill(0); it is gone for every purpose here
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split()[2] != "Z"
    except FileNotFoundError:
        return False


@pytest.fixture
def launched(tmp_path):
    manifest, endpoint, robot_id = write_manifest(tmp_path, services=SERVICES)
    state = tmp_path / "state.json"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "guia_launcher.main",
            str(manifest),
            "--state-file",
            str(state),
            "--log-dir",
            str(tmp_path / "logs"),
        ],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    options = MeshOptions(
        mode="client", connect=[endpoint], no_multicast_scouting=True, robot_id=robot_id
    )
    deadline = time.monotonic() + 20
    while True:  # the launcher's router comes up in a moment
        try:
            probe = Probe(options)
            break
        except Exception:
            if time.monotonic() > deadline or proc.poll() is not None:
                raise
            time.sleep(0.1)
    yield proc, probe, state
    probe.close()
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()


def read_state(state: Path) -> dict[str, dict]:
    return {row["service"]: row for row in json.loads(state.read_text())}


def test_sigkilled_service_is_back_within_2_s_with_its_token(launched):
    proc, probe, state = launched
    probe.wait_alive("mesh_echo", 20)
    probe.wait_alive("timer", 30)
    pid = read_state(state)["mesh_echo"]["pid"]
    killed_at = time.monotonic()
    os.kill(pid, signal.SIGKILL)
    probe.wait_alive("mesh_echo", 5, present=False)
    probe.wait_alive("mesh_echo", 5)
    back_s = time.monotonic() - killed_at
    assert back_s < 2.0, f"token back after {back_s:.2f} s"
    row = read_state(state)["mesh_echo"]
    assert row["restarts"] == 1 and row["pid"] != pid and pid_alive(row["pid"])


def test_ctrl_c_leaves_no_process(launched):
    proc, probe, state = launched
    probe.wait_alive("mesh_echo", 20)
    probe.wait_alive("timer", 30)
    pids = [row["pid"] for row in read_state(state).values()]
    assert all(pid_alive(p) for p in pids)
    os.kill(proc.pid, signal.SIGINT)
    assert proc.wait(15) == 0
    out = proc.stdout.read().decode()
    assert "all stopped" in out
    assert wait_until(lambda: not any(pid_alive(p) for p in pids), 5), f"left behind: {pids}"


def test_launcher_killed_takes_its_children_along(launched):
    proc, probe, state = launched
    probe.wait_alive("mesh_echo", 20)
    pids = [row["pid"] for row in read_state(state).values() if row["pid"]]
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert wait_until(lambda: not any(pid_alive(p) for p in pids), 10), f"orphans: {pids}"


@pytest.mark.parametrize(
    "body, message",
    [
        ('[services.x]\nhost = "moon"\n', "host 'moon' is not one of robot"),
        ('[services.x]\nhost = "robot"\nimpl = "warp_drive"\n', "impl 'warp_drive' is unknown"),
        ("[services.x\n", "not valid TOML"),
    ],
)
def test_bad_manifests_are_refused_naming_the_entry(tmp_path, body, message):
    manifest, _, _ = write_manifest(tmp_path, services=body)
    with pytest.raises(ManifestError, match=message.replace("(", r"\(")):
        load(manifest)


def test_shipped_manifests_load():
    for name in ("sim.toml", "robot.toml"):
        path = REPO / "deploy" / name
        if not path.exists():
            pytest.fail(f"{path} is missing")
        m = load(path, resolve=False)
        assert m.services, name


def test_a_service_that_keeps_crashing_is_reported_once(tmp_path):
    """A service that exits at once, again and again: restarted with back-off, and
    said to keep crashing once, not one line per crash."""
    from guia_launcher.supervisor import FLAPPING_RESTARTS, Launcher

    manifest, _, _ = write_manifest(
        tmp_path,
        services=(
            '[implementations.crash]\ncommand = ["/bin/sh", "-c", "exit 3"]\n'
            '[services.crasher]\nhost = "robot"\nimpl = "crash"\n'
        ),
    )
    lines: list[str] = []
    launcher = Launcher(
        load(manifest), log_dir=tmp_path / "logs", echo=lines.append, max_backoff_s=0.2
    )
    launcher.start()
    try:
        assert wait_until(lambda: launcher.children[0].restarts >= 8, timeout_s=15)
    finally:
        launcher.stop()
    exits = [line for line in lines if "exited with 3" in line]
    flapping = [line for line in lines if "keeps crashing" in line]
    assert len(exits) == FLAPPING_RESTARTS - 1, lines
    assert len(flapping) == 1 and "last exit 3" in flapping[0]
