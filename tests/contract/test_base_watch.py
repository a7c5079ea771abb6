"""Both bases watch what commands them: a setpoint queue's lease runs out when
its holder stops renewing it, and a commander whose liveliness token goes away
stops the base and holds it until it is back. The simulator, and the PIC
bridge over a real pty to the emulated PIC; real Zenoh sessions throughout.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable

import pytest
from guia.base.v1 import base_pb2
from guia.common.v1 import common_pb2
from guia_testing.brain_world import token
from guia_testing.fixtures import copy_fixture, fixture
from guia_testing.rig import EmulatedPic, PtyPair

SPEED = 0.4
LEASE_S = 0.25
STOP_DECEL = 1.5  # both bases' default braking on a stop
# Stopping distance from SPEED at STOP_DECEL, and room for one late control step.
BRAKING_M = SPEED * SPEED / (2 * STOP_DECEL) + 0.03


def straight(x0: float, x1: float, y: float, *, batch_id: int, lease_s: float = 0.0):
    msg = base_pb2.SetpointBatch(batch_id=batch_id, replace=True, frame="odom", lease_s=lease_s)
    steps = int(abs(x1 - x0) / 0.4)
    for i in range(1, steps + 1):
        x = x0 + (x1 - x0) * i / steps
        msg.setpoints.add(point=common_pb2.Point2(x_m=x, y_m=y), max_speed_m_s=SPEED)
    return msg


class Motion:
    """Poses with their wall receipt times: where the robot was when, how fast it went."""

    def __init__(self, collector) -> None:
        self.c = collector

    def at(self, wall: float) -> common_pb2.Pose2D:
        before = [m for m, t in zip(self.c.messages, self.c.stamps, strict=True) if t <= wall]
        return before[-1]

    def speed_after(self, wall: float) -> list[tuple[float, float]]:
        """(wall - `wall`, speed) between successive poses received after `wall`."""
        pairs = [(m, t) for m, t in zip(self.c.messages, self.c.stamps, strict=True) if t > wall]
        out = []
        for (a, _), (b, tb) in zip(pairs, pairs[1:], strict=False):
            dt = b.stamp_s - a.stamp_s
            if dt > 0.04:
                out.append((tb - wall, math.hypot(b.x_m - a.x_m, b.y_m - a.y_m) / dt))
        return out

    def travel_after(self, wall: float) -> float:
        start = self.at(wall)
        last = self.c.messages[-1]
        return math.hypot(last.x_m - start.x_m, last.y_m - start.y_m)


def wait_moving(motion: Motion, timeout_s: float = 5.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        recent = motion.speed_after(time.monotonic() - 0.4)
        if recent and recent[-1][1] > 0.9 * SPEED:
            return
        time.sleep(0.05)
    raise AssertionError("the robot never got to speed")


def renew_until(probe, stop: threading.Event, period_s: float = 0.08) -> threading.Thread:
    def beat() -> None:
        while not stop.wait(period_s):
            probe.publish("base/lease", base_pb2.Lease(holder="local_planner", lease_s=LEASE_S))

    thread = threading.Thread(target=beat, daemon=True)
    thread.start()
    return thread


# -- the two bases ------------------------------------------------------------------


@pytest.fixture
def sim_base(service, probe):
    """The simulator at real time: start (1, 2) facing +x, 8 m of room ahead."""

    def start(*extra: str) -> tuple[float, float, str]:
        service(
            "guia-sim",
            f"--map={fixture('maps/contract.xml')}",
            "--start-x-m=1.0",
            "--start-y-m=2.0",
            "--perfect",
            f"--max-speed-m-s={SPEED}",
            "--charger-x-m=1.0",
            "--charger-y-m=1.0",
            *extra,
        )
        return 1.0, 2.0, "sim/true_pose"

    return start


@pytest.fixture
def pic_base(service, probe, tmp_path):
    """The PIC bridge over a pty to the emulated PIC: start (5, 5), room toward -x."""
    pair = PtyPair(tmp_path)
    pics: list[EmulatedPic] = []

    def start(*extra: str) -> tuple[float, float, str]:
        pic = EmulatedPic(pair.device, tmp_path, "--max-speed-m-s", str(SPEED))
        copy_fixture("maps/sala_walled.xml", pic.map)
        pics.append(pic)
        time.sleep(0.3)  # the PIC reads the map before the bridge syncs
        service("guia-pic-bridge", f"--port={pair.host}", *extra, alive_name="pic_bridge")
        return 5.0, 5.0, "base/odom"

    yield start
    for pic in pics:
        pic.stop()
    pair.close()


BASES = ["sim_base", "pic_base"]


def drive(request, probe, base: str, *, extra=()):
    start: Callable[..., tuple[float, float, str]] = request.getfixturevalue(base)
    x0, y0, pose_key = start(*extra)
    motion = Motion(probe.collect(pose_key, common_pb2.Pose2D))
    incidents = probe.collect("incidents", common_pb2.Incident)
    motion.c.wait(timeout_s=10)
    toward = x0 + 4.0 if base == "sim_base" else x0 - 4.0
    return motion, incidents, (x0, y0, toward)


# -- the lease ----------------------------------------------------------------------


@pytest.mark.parametrize("base", BASES)
def test_a_queue_whose_lease_is_not_renewed_stops(request, probe, base):
    motion, incidents, (x0, y0, toward) = drive(request, probe, base)
    stop = threading.Event()
    beats = renew_until(probe, stop)
    probe.publish("base/setpoints", straight(x0, toward, y0, batch_id=5, lease_s=LEASE_S))
    wait_moving(motion)
    time.sleep(0.5)  # renewed, it drives on well past one lease
    stop.set()
    beats.join()
    silent = time.monotonic()
    expired = incidents.wait(lambda i: i.kind == "lease_expired", timeout_s=3)
    fired = incidents.stamps[incidents.messages.index(expired)] - silent
    assert fired < LEASE_S + 0.1, f"the lease ran out {fired:.3f} s after the last renewal"
    time.sleep(1.0)
    travel = motion.travel_after(silent)
    assert travel <= SPEED * (LEASE_S + 0.1) + BRAKING_M, f"drove {travel:.3f} m unrenewed"
    assert abs(motion.c.messages[-1].x_m - x0) < 3.0, "it went to the end of its queue"
    assert all(v < 0.02 for t, v in motion.speed_after(silent) if t > LEASE_S + 0.45)


@pytest.mark.parametrize("base", BASES)
def test_a_renewed_lease_holds_the_queue_to_its_end(request, probe, base):
    motion, incidents, (x0, y0, toward) = drive(request, probe, base)
    progress = probe.collect("base/progress", base_pb2.SetpointProgress)
    stop = threading.Event()
    beats = renew_until(probe, stop)
    try:
        probe.publish(
            "base/setpoints", straight(x0, x0 + (toward - x0) / 2, y0, batch_id=6, lease_s=LEASE_S)
        )
        progress.wait(lambda m: m.batch_id == 6 and m.idle and m.remaining == 0, timeout_s=15)
        end = x0 + (toward - x0) / 2
        assert abs(motion.c.messages[-1].x_m - end) < 0.1, "it did not get to the end"
    finally:
        stop.set()
        beats.join()
    assert not [i for i in incidents.messages if i.kind == "lease_expired"]
    # The queue ended: a lease that is no longer renewed stops nothing.
    time.sleep(0.6)
    assert not [i for i in incidents.messages if i.kind == "lease_expired"]


# -- the commanders -----------------------------------------------------------------


@pytest.mark.parametrize("base", BASES)
def test_a_commander_gone_stops_the_base_and_holds_it_until_back(request, probe, base):
    motion, incidents, (x0, y0, toward) = drive(request, probe, base)
    planner = token(probe, "local_planner")
    time.sleep(0.3)  # the base has seen it
    probe.publish("base/setpoints", straight(x0, toward, y0, batch_id=7))
    wait_moving(motion)
    planner.undeclare()
    gone = time.monotonic()
    incidents.wait(lambda i: i.kind == "commander_gone", timeout_s=2)
    time.sleep(1.0)
    slow = [t for t, v in motion.speed_after(gone) if v >= 0.02]
    assert not slow or max(slow) < 0.5, f"still moving {max(slow):.2f} s after it went"
    travel = motion.travel_after(gone)
    assert travel <= BRAKING_M + SPEED * 0.1, f"drove {travel:.3f} m after its commander went"
    # Held: a batch now is refused, with one incident, and the robot stays.
    held_at = motion.c.messages[-1]
    probe.publish("base/setpoints", straight(held_at.x_m, toward, y0, batch_id=8))
    probe.publish("base/setpoints", straight(held_at.x_m, toward, y0, batch_id=9))
    incidents.wait(lambda i: i.kind == "base_held", timeout_s=2)
    time.sleep(0.6)
    last = motion.c.messages[-1]
    assert math.hypot(last.x_m - held_at.x_m, last.y_m - held_at.y_m) < 0.01
    assert len([i for i in incidents.messages if i.kind == "base_held"]) == 1
    # Back: it takes commands again.
    back = token(probe, "local_planner")
    try:
        time.sleep(0.3)
        probe.publish("base/setpoints", straight(last.x_m, toward, y0, batch_id=10))
        motion.c.wait(lambda p: abs(p.x_m - last.x_m) > 0.3, timeout_s=5)
    finally:
        back.undeclare()


def plain_sim(service, *extra: str) -> None:
    service(
        "guia-sim",
        f"--map={fixture('maps/contract.xml')}",
        "--start-x-m=1.0",
        "--start-y-m=2.0",
        "--speedup=5",
        *extra,
    )


def drives_a_metre(probe) -> None:
    truth = probe.collect("sim/true_pose", common_pb2.Pose2D)
    probe.publish("base/setpoints", straight(1.0, 2.0, 2.0, batch_id=1))
    truth.wait(lambda p: p.x_m > 1.9, timeout_s=10)


def test_a_commander_never_seen_holds_nothing(service, probe):
    """A base driven by hand (a test, a bench) with no planner on the mesh."""
    plain_sim(service)
    drives_a_metre(probe)


def test_no_commanders_flag_watches_nothing(service, probe):
    plain_sim(service, "--commanders=")
    planner = token(probe, "local_planner")
    time.sleep(0.3)
    planner.undeclare()
    time.sleep(0.3)
    drives_a_metre(probe)


def test_a_lease_that_is_not_a_duration_is_refused(service, probe):
    plain_sim(service)
    incidents = probe.collect("incidents", common_pb2.Incident)
    probe.publish("base/setpoints", straight(1.0, 2.0, 2.0, batch_id=1, lease_s=-1.0))
    refused = incidents.wait(lambda i: i.kind == "rejected_command", timeout_s=3)
    assert "lease_s" in refused.detail
