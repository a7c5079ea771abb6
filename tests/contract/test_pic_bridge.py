"""guia-pic-bridge as a black box: the simulator's keys over a real pty to the emulated PIC."""

from __future__ import annotations

import argparse
import re
import time

import pytest
from guia.base.v1.base_pb2 import (
    SENSOR_KIND_INFRARED,
    SENSOR_KIND_ULTRASONIC,
    TELEOP_MOVE_FORWARD,
    Battery,
    RangeScan,
    SensedObstacles,
    Setpoint,
    SetpointBatch,
    SetpointProgress,
    TeleopCommand,
    VelocityCommand,
)
from guia.common.v1.common_pb2 import Incident, Pose2D
from guia_sim.config import add_sim_args, build_world
from guia_testing.fixtures import copy_fixture
from guia_testing.rig import EmulatedPic, PtyPair


@pytest.fixture
def line(tmp_path):
    pair = PtyPair(tmp_path)
    pics = []

    def start_pic(*extra: str) -> EmulatedPic:
        pic = EmulatedPic(pair.device, tmp_path, *extra)
        copy_fixture("maps/sala_walled.xml", pic.map)  # one 1 m x 2 m obstacle at x 7..8 m
        pics.append(pic)
        return pic

    yield pair, start_pic
    for pic in pics:
        pic.stop()
    pair.close()


def bridge(service, pair, *extra: str):
    return service("guia-pic-bridge", f"--port={pair.host}", *extra, alive_name="pic_bridge")


def test_setpoints_drive_the_base_and_telemetry_comes_back(service, probe, line):
    pair, start_pic = line
    # A PIC watchdog of 1 s: on a loaded 2-core CI box a process can stall for 0.5 s.
    pic = start_pic("--corrupt", "0.02", "--drop", "0.01", "--host-timeout-s", "1.0")
    time.sleep(0.3)  # the PIC reads the map before the bridge syncs
    poses = probe.collect("base/odom", Pose2D)
    progress = probe.collect("base/progress", SetpointProgress)
    battery = probe.collect("base/battery", Battery)
    obstacles = probe.collect("sensors/obstacles", SensedObstacles)
    bridge(service, pair)
    start = poses.wait(timeout_s=5)
    assert (start.x_m, start.y_m) == pytest.approx((5.0, 5.0), abs=0.01)
    batch = SetpointBatch(batch_id=3, replace=True, frame="odom")
    for i in range(1, 26):  # 25 setpoints: more than one frame
        batch.setpoints.append(Setpoint(max_speed_m_s=0.5))
        batch.setpoints[-1].point.x_m, batch.setpoints[-1].point.y_m = 5.0 - 0.04 * i, 5.0
    probe.publish("base/setpoints", batch)
    late = progress.wait(lambda m: m.batch_id == 3 and m.next_index >= 21, timeout_s=10)
    # Looked for after that one: early on, a slow line can leave the base idle
    # between two frames of the batch (remaining 0 at next_index 1).
    done = progress.wait(
        lambda m: m.batch_id == 3 and m.remaining == 0 and m.idle,
        timeout_s=10,
        after=progress.messages.index(late),
    )
    assert done.next_index in (24, 25)
    pose = poses.messages[-1]
    assert pose.x_m == pytest.approx(4.0, abs=0.1) and pose.y_m == pytest.approx(5.0, abs=0.05)
    assert battery.wait(timeout_s=3).fraction > 0.9
    seen = obstacles.wait(lambda m: len(m.obstacles) > 0, timeout_s=3)
    assert seen.frame == "odom" and all(6.5 < o.center.x_m < 8.5 for o in seen.obstacles)
    assert pic.stop()["decoder"]["corrupt"] > 0


def test_watchdog_stops_within_0_6_s_of_the_last_command(service, probe, line):
    pair, start_pic = line
    start_pic("--max-accel-m-s2", "50")
    time.sleep(0.3)
    poses = probe.collect("base/odom", Pose2D)
    incidents = probe.collect("incidents", Incident)
    bridge(service, pair, "--watchdog-s=0.5")
    poses.wait(timeout_s=5)
    for _ in range(5):
        probe.publish("base/velocity", VelocityCommand(linear_m_s=0.2))
        last = time.monotonic()
        time.sleep(0.1)
    stop = incidents.wait(lambda i: i.kind == "watchdog_stop", timeout_s=2)
    fired = incidents.stamps[incidents.messages.index(stop)] - last
    assert 0.45 < fired < 0.6
    time.sleep(0.9)
    settled = [m.x_m for m, t in zip(poses.messages, poses.stamps, strict=True) if t > last + 0.8]
    assert len(settled) >= 2 and max(settled) - min(settled) < 1e-3
    assert poses.messages[-1].x_m > 5.05  # it did move before


def test_teleop_keeps_moving_while_fresh(service, probe, line):
    pair, start_pic = line
    start_pic()
    time.sleep(0.3)
    poses = probe.collect("base/odom", Pose2D)
    incidents = probe.collect("incidents", Incident)
    bridge(service, pair)
    poses.wait(timeout_s=5)
    for _ in range(12):  # 1.2 s of fresh commands: no watchdog stop
        probe.publish("base/teleop", TeleopCommand(move=TELEOP_MOVE_FORWARD, speed_fraction=1.0))
        time.sleep(0.1)
    assert not [i for i in incidents.messages if i.kind == "watchdog_stop"]
    assert poses.messages[-1].x_m > 5.15


def test_unplug_and_replug_reports_and_recovers(service, probe, line):
    pair, start_pic = line
    pic = start_pic()
    time.sleep(0.3)
    incidents = probe.collect("incidents", Incident)
    poses = probe.collect("base/odom", Pose2D)
    bridge(service, pair)
    poses.wait(timeout_s=5)
    pic.stop()
    pair.unplug()
    lost = incidents.wait(lambda i: i.kind == "serial_unplugged", timeout_s=3)
    assert lost.error.code == 702
    pair.replug()
    start_pic()
    incidents.wait(lambda i: i.kind == "serial_reconnected", timeout_s=5)
    poses.clear()
    deadline = time.monotonic() + 5
    while not [m for m in poses.messages if m.x_m > 5.02]:  # fails until the line is synced
        assert time.monotonic() < deadline, "the base never moved after the replug"
        probe.publish("base/velocity", VelocityCommand(linear_m_s=0.2))
        time.sleep(0.2)
    moved = poses.wait(lambda m: m.x_m > 5.02, timeout_s=1)
    assert moved.frame == "odom"


def test_bad_commands_are_refused_with_an_incident(service, probe, line):
    pair, start_pic = line
    start_pic()
    time.sleep(0.3)
    incidents = probe.collect("incidents", Incident)
    bridge(service, pair)
    # Resent until the first refusal comes back: the bridge's incidents reach this
    # probe only once the mesh has routed its publisher here (a moment after start).
    deadline = time.monotonic() + 5
    while not [i for i in incidents.messages if "TeleopMove" in i.detail]:
        assert time.monotonic() < deadline, "no incident for a teleop without a move"
        probe.publish("base/teleop", TeleopCommand(move=0))
        time.sleep(0.2)
    probe.publish("base/velocity", VelocityCommand(linear_m_s=float("nan")))
    incidents.wait(lambda i: "not finite" in i.detail, timeout_s=3)
    got = [i for i in incidents.messages if i.kind == "malformed_message"]
    assert {("TeleopMove" in i.detail, "not finite" in i.detail) for i in got} == {
        (True, False),
        (False, True),
    }
    assert all(i.error.code == 704 for i in got)


def test_emulated_pic_gives_ground_truth_and_the_clock(service, probe, line, mesh):
    """`--truth`: what a scenario runner scores on, while the base keys come through the pty."""
    from guia.common.v1.common_pb2 import Clock
    from guia.sim.v1.sim_pb2 import SimStats

    pair, start_pic = line
    clocks = probe.collect("clock", Clock)
    truth = probe.collect("sim/true_pose", Pose2D)
    stats = probe.collect("sim/stats", SimStats)
    start_pic("--truth", *mesh.args(clock="wall"))
    clocks.wait_count(3, timeout_s=10)
    poses = probe.collect("base/odom", Pose2D)
    service("guia-pic-bridge", f"--port={pair.host}", alive_name="pic_bridge", clock="sim")
    odometry = poses.wait(timeout_s=5)
    last_clock = clocks.messages[-1]
    # Real time (the PIC is hardware): rate 1, or the pace kept when its loop fell
    # behind for a moment on a loaded machine (0.78 seen at start under -n 2).
    assert 0.5 <= last_clock.rate <= 1.0 and not last_clock.paused
    assert abs(odometry.stamp_s - last_clock.sim_time_s) < 1.0  # the bridge follows that clock
    true = truth.wait(timeout_s=3)
    assert (true.x_m, true.y_m) == pytest.approx((odometry.x_m, odometry.y_m), abs=0.01)
    assert stats.wait(timeout_s=3).collisions == 0


def the_pics_scan(pic: EmulatedPic, *flags: str):
    """The scan the emulated PIC's world casts, still at its start: the same map, start
    and seed give the same world (and its first ray cast, noise and misses included)."""
    parser = argparse.ArgumentParser()
    add_sim_args(parser)
    args = parser.parse_args(
        ["--map", str(pic.map), "--start-x-m", "5", "--start-y-m", "5", *flags]
    )
    return build_world(args).scan()


def same_scan(msg: RangeScan, readings) -> None:
    """Every reading as the PIC had it, to the millimetre, with the ring's geometry."""
    kinds = {"ultrasonic": SENSOR_KIND_ULTRASONIC, "infrared": SENSOR_KIND_INFRARED}
    for got in msg.readings:
        want = readings[got.sensor_index]
        assert got.hit == want.hit, got.sensor_index
        assert got.range_m == pytest.approx(want.range_m, abs=0.0005)
        assert got.kind == kinds[want.spec.kind]
        assert got.bearing_rad == pytest.approx(want.spec.bearing_rad, abs=1e-12)
        assert got.max_range_m == want.spec.max_range_m
        assert got.beam_width_rad == want.spec.beam_width_rad


def test_the_raw_ring_comes_through_on_sensors_range(service, probe, line):
    """RANGES frames: the bridge publishes the PIC's own readings (the realistic ring:
    noise, missed echoes), with the geometry of its configured ring, in frame odom."""
    pair, start_pic = line
    pic = start_pic()
    time.sleep(0.3)
    scans = probe.collect("sensors/range", RangeScan)
    bridge(service, pair)
    first = scans.wait(lambda m: len(m.readings) == 16, timeout_s=5)
    expected = the_pics_scan(pic)
    assert any(r.hit for r in expected) and not all(r.hit for r in expected)
    front = next(r for r in expected if r.spec.kind == "ultrasonic" and r.spec.bearing_rad == 0)
    assert front.hit and front.range_m == pytest.approx(7.0 - 5.0 - 0.19, abs=0.1)  # the box
    same_scan(first, expected)
    assert [r.sensor_index for r in first.readings] == list(range(16))
    assert (first.pose.x_m, first.pose.y_m, first.pose.yaw_rad) == (5.0, 5.0, 0.0)
    assert first.pose.frame == "odom" and first.stamp_s > 0
    later = scans.wait(lambda m: m.stamp_s > first.stamp_s + 0.3, timeout_s=3)
    same_scan(later, expected)  # still: the same readings, every 0.1 s
    period = (later.stamp_s - first.stamp_s) / max(1, scans.messages.index(later))
    assert 0.05 < period < 0.2


def test_a_damaged_line_drops_bad_ranges_frames_and_counts_them(service, probe, line):
    """5 % of the bytes corrupted and 2 % dropped both ways: scans come in part (the
    sensors that got through), never a reading the PIC did not send; the bridge counts
    the frames it refused."""
    pair, start_pic = line
    pic = start_pic("--corrupt", "0.05", "--drop", "0.02", "--host-timeout-s", "1.0", "--perfect")
    time.sleep(0.3)
    scans = probe.collect("sensors/range", RangeScan)
    svc = bridge(service, pair)
    scans.wait_count(10, timeout_s=15)
    expected = the_pics_scan(pic, "--perfect")
    for msg in scans.messages:
        same_scan(msg, expected)
    assert any(len(m.readings) < 16 for m in scans.messages), "no part was lost"
    svc.stop()
    corrupt = re.search(r"corrupt_frames=(\d+)", svc.log_text())
    assert corrupt is not None and int(corrupt.group(1)) > 0
    assert pic.stop()["tx_faults"]["corrupted"] > 0
