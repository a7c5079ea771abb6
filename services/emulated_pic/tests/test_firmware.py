"""The emulated PIC's firmware without a port: its watchdog holds a setpoint
queue through a short silence of the host, and its scans come in parts the
host puts back together."""

from __future__ import annotations

import argparse
import math

import pytest
from guia_emulated_pic.firmware import FirmwareParams, PicFirmware
from guia_sim.config import add_sim_args, build_world
from guia_sim.robot import Pose
from guia_wire import protocol as p
from guia_wire.framing import Frame, FrameDecoder

ROOM = """<mapa id="sala" ruta="" ancho="1000" alto="1000" pxcm="1" pared="0">
  <objetivos/>
  <obstaculos>
    <obstaculo> <punto x="650" y="450"/> <punto x="700" y="450"/> <punto x="700" y="550"/>
      <punto x="650" y="550"/> </obstaculo>
  </obstaculos>
</mapa>
"""


def firmware(tmp_path, *flags: str, **params) -> PicFirmware:
    path = tmp_path / "sala.xml"
    path.write_text(ROOM)
    parser = argparse.ArgumentParser()
    add_sim_args(parser)
    args = parser.parse_args(["--map", str(path), "--start-x-m", "2", "--start-y-m", "2", *flags])
    return PicFirmware(build_world(args), FirmwareParams(**params))


class Host:
    """Sequenced frames to the firmware, its telemetry decoded."""

    def __init__(self, fw: PicFirmware) -> None:
        self.fw = fw
        self.seq = 0
        self.decoder = FrameDecoder()
        self.progress: p.Progress | None = None
        self.ack_seqs: list[int] = []  # header seq of the ACKs in the telemetry

    def send(self, payload: p.Payload, now: float) -> None:
        frame = Frame(seq=self.seq, type=p.TYPE_OF[type(payload)], payload=payload.pack())
        self.seq = (self.seq + 1) & 0xFF
        self.fw.receive(frame.encode(), now)

    def heartbeat(self, now: float) -> None:
        self.fw.receive(Frame(seq=0, type=p.HEARTBEAT).encode(), now)

    def run(self, t0: float, t1: float, *, heartbeat: bool, dt: float = 0.01) -> list:
        frames = []
        steps = round((t1 - t0) / dt)
        for i in range(steps):
            now = t0 + (i + 1) * dt
            if heartbeat and i % 10 == 0:
                self.heartbeat(now)
            for frame in self.decoder.feed(b"".join(self.fw.tick(now))):
                msg = p.decode_payload(frame.type, frame.payload)
                if isinstance(msg, p.Progress):
                    self.progress = msg
                if isinstance(msg, p.Ack):
                    self.ack_seqs.append(frame.seq)
                frames.append(msg)
        return frames


def start(fw: PicFirmware) -> Host:
    host = Host(fw)
    fw.tick(0.0)
    host.send(p.Sync(1), 0.0)
    path = tuple(p.Setpoint(2.0 + 0.5 * i, 2.0, 0.5) for i in range(1, 9))  # 4 m east
    host.send(p.Setpoints(7, 0, True, path[:4]), 0.0)
    host.send(p.Setpoints(7, 4, False, path[4:]), 0.0)
    return host


def test_a_short_silence_of_the_host_pauses_the_queue_and_it_goes_on(tmp_path):
    fw = firmware(tmp_path)
    host = start(fw)
    frames = host.run(0.0, 2.0, heartbeat=True)
    # With every odometry the ACK state again (the host's ACKs of the three commands
    # went out at once, at receive).
    repeats = [f for f in frames if isinstance(f, p.Ack)]
    assert len(repeats) >= 30 and repeats[-1] == fw.receiver.ack()
    assert set(host.ack_seqs) == {p.ACK_REPEAT}  # marked: no round-trip sample
    x_moving = fw.world.true_pose.x_m
    assert x_moving > 2.3 and fw.world.robot.moving
    host.run(2.0, 3.5, heartbeat=False)  # 1.5 s without a frame from the host
    assert fw.watchdog_stops == 1 and not fw.world.robot.queue
    x_held = fw.world.true_pose.x_m
    host.run(3.5, 3.7, heartbeat=False)
    assert fw.world.true_pose.x_m == pytest.approx(x_held, abs=1e-6)  # stopped
    # Paused, not done: the progress says what is left, not idle.
    assert host.progress is not None and host.progress.batch_id == 7
    assert not host.progress.idle and host.progress.remaining > 0
    held_index = host.progress.next_index
    host.run(3.7, 20.0, heartbeat=True)
    assert fw.resumed == 1
    assert fw.world.true_pose.x_m == pytest.approx(6.0, abs=0.06)  # the end of the batch
    assert host.progress.idle and host.progress.batch_id == 7 and host.progress.next_index == 8
    assert held_index < 8


def test_a_long_silence_drops_the_queue(tmp_path):
    fw = firmware(tmp_path, host_hold_s=1.0)
    host = start(fw)
    host.run(0.0, 1.0, heartbeat=True)
    host.run(1.0, 3.0, heartbeat=False)  # longer than host_hold_s
    host.run(3.0, 5.0, heartbeat=True)
    assert fw.resumed == 0 and not fw.world.robot.moving
    assert host.progress is not None and host.progress.idle
    assert fw.world.true_pose.x_m < 4.0


def test_a_sync_after_the_silence_drops_the_held_queue(tmp_path):
    fw = firmware(tmp_path)
    host = start(fw)
    host.run(0.0, 1.0, heartbeat=True)
    host.run(1.0, 1.8, heartbeat=False)
    host.send(p.Sync(2), 1.8)  # the host started over: its old plan is void
    host.run(1.8, 4.0, heartbeat=True)
    assert not fw.world.robot.moving and host.progress is not None and host.progress.idle


def test_a_scan_goes_in_one_obstacle_frames_placed_on_the_odometry(tmp_path):
    fw = firmware(tmp_path)
    fw.world.teleport(Pose(5.5, 5.0, 0.3))
    fw.world.set_pose(Pose(5.5, 5.0, 0.3))
    written = b"".join(fw.tick(0.0))
    expected = [(o.x_m, o.y_m, o.radius_m) for o in fw.world.sensed_obstacles()]
    assert len(expected) >= 2  # the box ahead, seen by several sensors
    frames = [f for f in FrameDecoder().feed(written) if f.type == p.OBSTACLES]
    parts = [p.Obstacles.unpack(f.payload) for f in frames]
    assert all(len(part.obstacles) == 1 for part in parts)
    assert all(len(f.encode()) == 9 + 4 + 12 for f in frames)  # 25 bytes a frame
    assert {part.parts for part in parts} == {len(expected)} and len({x.scan for x in parts}) == 1
    # Back together, in the odometry frame, as the simulator sends them.
    scans = p.ScanAssembler()
    got = [scan for part in parts for scan in scans.feed(part, 0.0)]
    assert len(got) == 1
    assert [(o.x_m, o.y_m, o.radius_m) for o in got[0]] == [
        pytest.approx(e, abs=1e-3) for e in expected
    ]
    assert all(math.hypot(o.x_m - 5.5, o.y_m - 5.0) < 2.5 for o in got[0])


def test_scan_assembler_gives_out_what_came_of_a_scan_and_holds_lost_parts():
    a, b, c = p.Obstacle(1, 2, 0.1), p.Obstacle(3, 4, 0.2), p.Obstacle(5, 6, 0.3)
    scans = p.ScanAssembler(hold_s=0.5)
    assert scans.feed(p.Obstacles(1, 0, 3, (a,)), 0.0) == []
    # Part 1 lost; part 2 arrives, then the next tick's odometry ends the scan.
    assert scans.feed(p.Obstacles(1, 2, 3, (b,)), 0.0) == []
    assert scans.feed(p.Odometry(0, 0, 0, 0), 0.05) == [(a, b)]
    assert scans.feed(p.Obstacles(1, 1, 3, (a,)), 0.05) == []  # a late duplicate of that scan
    assert scans.feed(p.Progress(0, 0, 0, True), 0.05) == []
    # Next scan: only part 1 comes; parts 0 and 2 are held from the last one.
    assert scans.feed(p.Obstacles(2, 1, 3, (c,)), 0.1) == []
    assert scans.feed(p.Odometry(0, 0, 0, 0), 0.1) == [(a, c, b)]
    # Too old to hold: after 0.5 s only what came.
    assert scans.feed(p.Obstacles(3, 1, 3, (c,)), 0.7) == [] and scans.feed(
        p.Odometry(0, 0, 0, 0), 0.7
    ) == [(c,)]
    # Fewer parts (the scene changed): the indices past them are not held.
    assert scans.feed(p.Obstacles(4, 0, 1, ()), 0.8) == [()]
    assert scans.feed(p.Obstacles(5, 1, 2, (a,)), 0.9) == []
    assert scans.feed(p.Obstacles(6, 0, 1, (b,)), 0.9) == [(a,), (b,)]


def test_a_pose_inside_an_obstacle_is_refused_and_the_firmware_goes_on(tmp_path):
    # The body goes where the pose says (and, perfect, stays there turning in place).
    fw = firmware(tmp_path, "--set-pose-moves-truth", "--perfect")
    host = start(fw)
    host.send(p.SetPose(6.75, 5.0, 0.0), 0.05)  # inside the box
    host.send(p.SetPose(3.0, 3.0, 0.5), 0.06)
    host.run(0.06, 0.5, heartbeat=True)
    assert fw.refused_poses == 1
    pose = fw.world.true_pose
    assert (pose.x_m, pose.y_m) == pytest.approx((3.0, 3.0))


def test_the_raw_ring_goes_in_ranges_frames_with_the_odometry_pose(tmp_path):
    fw = firmware(tmp_path, ranges_per_frame=4)
    fw.world.teleport(Pose(5.5, 5.0, 0.3))  # the box ahead; the odometry still at (2, 2)
    written = b"".join(fw.tick(0.0))
    readings = fw.world.scan()
    assert any(r.hit for r in readings) and not all(r.hit for r in readings)
    frames = [f for f in FrameDecoder().feed(written) if f.type == p.RANGES]
    assert len(frames) == 4 and all(len(f.encode()) == 9 + 17 + 8 for f in frames)  # 34 bytes
    parts = [p.Ranges.unpack(f.payload) for f in frames]
    assert [(x.part, x.parts, x.first) for x in parts] == [(i, 4, 4 * i) for i in range(4)]
    ranges = p.RangeAssembler()
    [scan] = [s for part in parts for s in ranges.feed(part)]
    assert (scan.x_m, scan.y_m, scan.yaw_rad) == (2.0, 2.0, 0.0)  # where the PIC believes it is
    assert sorted(scan.ranges_m) == list(range(16))
    for r in readings:
        got = scan.ranges_m[r.index]
        assert (got is None) == (not r.hit)
        if r.hit:
            assert got == pytest.approx(r.range_m, abs=0.0005)  # to the millimetre
