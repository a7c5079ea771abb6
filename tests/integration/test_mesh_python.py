"""The Python mesh library against itself on an isolated loopback Zenoh."""

from __future__ import annotations

import ctypes
import os
import platform
import signal
import subprocess
import sys
import threading

import pytest
from guia.common.v1.common_pb2 import Clock, Pose2D
from guia.map.v1.map_pb2 import TourReply, TourRequest
from guia_mesh import EVENT, MeshError, Node
from guia_testing.mesh import wait_until


def test_publish_subscribe_roundtrip(mesh, probe):
    with Node("a", mesh.options()) as a:
        got = probe.collect("base/odom", Pose2D)
        pub = a.publisher("base/odom", Pose2D, EVENT)
        probe._wait_matching(pub._pub, 5)
        pub.put(Pose2D(x_m=1.5, y_m=-2.0, yaw_rad=0.25, stamp_s=3.0, frame="map"))
        msg = got.wait(timeout_s=5)
        assert (msg.x_m, msg.y_m, msg.yaw_rad, msg.frame) == (1.5, -2.0, 0.25, "map")
        assert got.keys[0] == f"guia/{mesh.robot_id}/base/odom"


def test_wrong_type_and_garbage_are_dropped_and_counted(mesh, probe):
    with Node("a", mesh.options()) as a:
        seen: list[Pose2D] = []
        a.subscribe("base/odom", Pose2D, seen.append)
        a.ready()
        probe.publish("base/odom", Clock(sim_time_s=1.0))  # a message of the wrong type
        probe.publish_raw("base/odom", b"\xff\xff\xff\xff")  # bytes that do not decode
        probe.publish("base/odom", Pose2D(x_m=7.0))
        assert wait_until(lambda: len(seen) >= 1, 5.0)
        assert [m.x_m for m in seen] == [7.0]
        assert a.malformed == 2


def test_query_and_errors(mesh, probe):
    with Node("map", mesh.options()) as m:

        def handle(req: TourRequest) -> TourReply:
            if req.path == "boom":
                raise RuntimeError("no such tour")
            reply = TourReply()
            reply.tour.id = "t1" if not req.path else req.path
            return reply

        m.queryable("map/tour", TourRequest, TourReply, handle)
        assert probe.query_until("map/tour", TourRequest(), TourReply).tour.id == "t1"
        try:
            probe.query("map/tour", TourRequest(path="boom"), TourReply)
        except MeshError as exc:
            assert "no such tour" in str(exc)
        else:
            raise AssertionError("an error reply must raise MeshError")
    try:
        probe.query("map/nothing", TourRequest(), TourReply, timeout_s=0.3)
    except MeshError as exc:
        assert "no reply" in str(exc)
    else:
        raise AssertionError("a query nobody serves must raise MeshError")


def test_liveliness_token_follows_the_node(mesh, probe):
    a = Node("brain", mesh.options())
    a.ready()
    probe.wait_alive("brain", 5)
    a.close()
    probe.wait_alive("brain", 5, present=False)


def test_sim_clock_follows_clock_messages(mesh, probe):
    with Node("b", mesh.options(clock="sim")) as b:
        b.ready()
        probe.publish("clock", Clock(sim_time_s=100.0, rate=0.0, paused=True, seq=1))
        assert b.clock.wait_started(5)
        assert abs(b.clock.now() - 100.0) < 1e-9  # paused: time stands still
        woke = threading.Event()
        b.clock.call_later(5.0, woke.set)
        assert not woke.wait(0.3)  # paused: the timer must not fire
        probe.publish("clock", Clock(sim_time_s=100.0, rate=50.0, seq=2))  # 50x: 5 s in 0.1 s
        assert woke.wait(3.0)
        assert b.clock.now() >= 105.0


def _tgkill(pid: int, tid: int, sig: int) -> None:
    """A signal to one thread of a process (Linux's tgkill: what the kernel may do itself
    with a process-directed SIGTERM when the main thread is blocked)."""
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.syscall(234 if platform.machine() == "x86_64" else 131, pid, tid, sig) != 0:
        raise OSError(ctypes.get_errno(), f"tgkill {pid}/{tid}")


def test_sigterm_on_a_zenoh_thread_still_stops_a_python_service(service):
    if sys.platform != "linux" or platform.machine() not in ("x86_64", "aarch64"):
        pytest.skip("tgkill is called by number, known here for Linux on x86_64 and aarch64")
    svc = service("guia-timer")
    pid = svc.proc.pid
    others = [int(t) for t in os.listdir(f"/proc/{pid}/task") if int(t) != pid]
    assert others, "no thread but the main one"
    _tgkill(pid, others[0], signal.SIGTERM)
    try:
        svc.proc.wait(3.0)
    except subprocess.TimeoutExpired:
        raise AssertionError("SIGTERM on a non-main thread: the service went on") from None
    assert svc.proc.returncode == 0
    assert "stopping" in svc.log_text()
