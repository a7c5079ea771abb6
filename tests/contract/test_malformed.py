"""A malformed message on any key a service reads is logged with its key and dropped.

The keys come from proto/KEYS.md (its subscribers column), so a service that
starts reading a new key is covered as soon as the table says so. Each key
gets bytes that do not decode and a message of another type; the service
must log both with the key, stay alive, and keep its liveliness token.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from guia.common.v1.common_pb2 import Clock, Pose2D
from guia_testing.mesh import wait_until

REPO = Path(__file__).resolve().parents[2]
PLANTA3 = "maps/planta3/map.xml"

# service name in KEYS.md -> (command, params)
SERVICES: dict[str, tuple[str, list[str]]] = {
    "map": ("guia-map", [f"--map={PLANTA3}", "--tour=maps/planta3/tour.xml"]),
    "global_planner": ("guia-global-planner", []),
    "local_planner": ("guia-local-planner", []),
    "brain": ("guia-brain", []),
    "timer": ("guia-timer", []),
    "sound": ("guia-sound", ["--sounds=maps/planta3/sounds.xml", "--output=null"]),
    "simulator": ("guia-sim", [f"--map={PLANTA3}", "--start-x-m=0.4", "--start-y-m=1.0"]),
    "viewer": ("guia-viewer", []),
}


def subscribed_keys() -> dict[str, list[tuple[str, str]]]:
    """service -> [(key, message type)] from the publications table of KEYS.md."""
    text = (REPO / "proto" / "KEYS.md").read_text()
    section = text.split("## Publications", 1)[1].split("## Queryables", 1)[0]
    out: dict[str, list[tuple[str, str]]] = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 5 or not cells[0].startswith("`"):
            continue
        key = cells[0].strip("`")
        message = cells[1].split()[0]
        subscribers = [s.strip() for s in re.split(r",", cells[4])]
        for s in subscribers:
            name = s.split()[0]
            out.setdefault(name, []).append((key, message))
    return out


def test_keys_table_parses():
    keys = subscribed_keys()
    assert ("base/setpoints", "base.v1.SetpointBatch") in keys["simulator"]
    assert ("brain/command", "brain.v1.Command") in keys["brain"]


@pytest.mark.parametrize("name", sorted(SERVICES))
def test_malformed_messages_are_logged_and_dropped(name, service, probe):
    command, params = SERVICES[name]
    keys = [k for k in subscribed_keys().get(name, []) if k[0] != "clock"]
    assert keys, f"KEYS.md lists no key that {name} reads"
    svc = service(command, *params)
    for key, message in keys:
        probe.publish_raw(key, b"\xff\xff\xff\xff\x0f")
        wrong = Pose2D(x_m=1.0) if message.endswith("Clock") else Clock(sim_time_s=1.0)
        probe.publish(key, wrong)
    for key, _ in keys:
        full = f"guia/{probe.node.robot_id}/{key}"
        assert wait_until(lambda full=full: svc.log_text().count(full) >= 2, 10), (
            f"{name} did not log both malformed messages on {full}:\n{svc.log_text()[-3000:]}"
        )
    assert svc.running, f"{name} died:\n{svc.log_text()[-3000:]}"
    probe.wait_alive(name, 10)  # its token is still up
