"""Contract tests of guia-sim: the real binary on an isolated mesh, black box."""

from __future__ import annotations

import math
import subprocess
import sys
import time
from pathlib import Path

import pytest
from guia.base.v1 import base_pb2
from guia.common.v1 import common_pb2
from guia.map.v1 import map_pb2
from guia.nav.v1 import nav_pb2
from guia.sim.v1 import sim_pb2
from guia.sound.v1 import sound_pb2
from guia_mesh import EVENT
from guia_testing.fixtures import fixture

MAX_SPEED = 0.4
MAX_ACCEL = 0.5
ROBOT_RADIUS = 0.19


@pytest.fixture
def map_path() -> Path:
    """8 m x 4 m, 10 cm walls, one case, a wall panel at x = 6.0..6.2 m, y = 1.0..3.0 m."""
    return fixture("maps/contract.xml")


def sim_flags(map_path: Path, *extra: str) -> list[str]:
    return [
        f"--map={map_path}",
        "--start-x-m=1.0",
        "--start-y-m=2.0",
        "--start-yaw-rad=0.0",
        f"--max-speed-m-s={MAX_SPEED}",
        f"--max-accel-m-s2={MAX_ACCEL}",
        f"--robot-radius-m={ROBOT_RADIUS}",
        "--charger-x-m=1.0",
        "--charger-y-m=1.0",
        *extra,
    ]


def control(probe, action, **fields) -> sim_pb2.SimControlReply:
    return probe.query_until(
        "sim/control", sim_pb2.SimControl(action=action, **fields), sim_pb2.SimControlReply
    )


def batch(points, *, batch_id=1, replace=True, speed=0.0) -> base_pb2.SetpointBatch:
    msg = base_pb2.SetpointBatch(batch_id=batch_id, replace=replace, frame="odom")
    for x, y in points:
        msg.setpoints.add(point=common_pb2.Point2(x_m=x, y_m=y), max_speed_m_s=speed)
    return msg


def test_setpoints_converge_within_limits(service, probe, map_path):
    service("guia-sim", *sim_flags(map_path, "--speedup=10"))
    truth = probe.collect("sim/true_pose", common_pb2.Pose2D)
    progress = probe.collect("base/progress", base_pb2.SetpointProgress)
    probe.publish("base/setpoints", batch([(2.0, 2.0), (3.0, 1.5), (4.0, 1.5)], batch_id=7))
    progress.wait(lambda p: p.batch_id == 7 and not p.idle, timeout_s=5)
    final = truth.wait(lambda p: math.hypot(p.x_m - 4.0, p.y_m - 1.5) < 0.06, timeout_s=20)
    done = progress.wait(lambda p: p.batch_id == 7 and p.idle and p.remaining == 0, timeout_s=5)
    assert done.next_index == 3
    # Coming to rest is told at once, not at the next slow republish: the first pose
    # at rest follows the last one in motion by at most the pose period.
    rest = truth.wait(lambda p: p.stamp_s >= done.stamp_s, timeout_s=5)
    at_rest = [p.stamp_s for p in truth.messages if (p.x_m, p.y_m) == (rest.x_m, rest.y_m)]
    in_motion = [p.stamp_s for p in truth.messages if (p.x_m, p.y_m) != (rest.x_m, rest.y_m)]
    # (One period of slack: a stream sample may be dropped under load.)
    assert min(at_rest) - max(in_motion) <= 2 * 0.1 + 0.011
    assert done.stamp_s - min(at_rest) <= 0.1 + 0.011
    assert math.hypot(final.x_m - 4.0, final.y_m - 1.5) < 0.06
    poses = sorted(truth.messages, key=lambda p: p.stamp_s)
    speeds = []
    for a, b in zip(poses, poses[1:], strict=False):
        dt = b.stamp_s - a.stamp_s
        if dt > 0.05:
            speeds.append((b.stamp_s, math.hypot(b.x_m - a.x_m, b.y_m - a.y_m) / dt))
    assert speeds, "no pose pairs to judge the speed"
    assert max(s for _, s in speeds) <= MAX_SPEED * 1.02
    assert max(s for _, s in speeds) > MAX_SPEED * 0.5, "it never got going"
    for (t0, v0), (t1, v1) in zip(speeds, speeds[1:], strict=False):
        assert abs(v1 - v0) / (t1 - t0) <= MAX_ACCEL * 1.6, f"acceleration too high at {t1:.2f} s"


def test_replace_and_preempt_clear_the_queue(service, probe, map_path):
    service("guia-sim", *sim_flags(map_path, "--speedup=10"))
    progress = probe.collect("base/progress", base_pb2.SetpointProgress)
    probe.publish("base/setpoints", batch([(5.0, 2.0)], batch_id=1))
    probe.publish("base/setpoints", batch([(1.5, 3.0), (2.0, 3.0)], batch_id=2, replace=False))
    progress.wait(lambda p: p.batch_id == 1 and p.remaining == 3, timeout_s=5)
    probe.publish("base/setpoints", batch([(2.0, 2.5)], batch_id=3, replace=True))
    progress.wait(lambda p: p.batch_id == 3 and p.remaining == 1, timeout_s=5)
    probe.publish("brain/preempt", nav_pb2.Preempt(detail="user took control"))
    progress.wait(lambda p: p.remaining == 0 and p.idle, timeout_s=5)


def test_teleop_moves_then_stops_after_timeout(service, probe, map_path):
    service(
        "guia-sim",
        *sim_flags(map_path, "--speedup=5", "--teleop-timeout-s=0.5", "--teleop-speed-m-s=0.3"),
    )
    truth = probe.collect("sim/true_pose", common_pb2.Pose2D)
    start = truth.wait(timeout_s=5)
    probe.publish(
        "base/teleop",
        base_pb2.TeleopCommand(
            move=base_pb2.TELEOP_MOVE_FORWARD, speed_fraction=1.0, source="test"
        ),
    )
    moved = truth.wait(lambda p: p.x_m > start.x_m + 0.02, timeout_s=5)
    assert abs(moved.y_m - start.y_m) < 0.01, "forward went sideways"
    # With no new command the move ends: 0.5 s at <= 0.3 m/s plus braking, < 0.25 m.
    stats = probe.collect("sim/stats", sim_pb2.SimStats)
    still = truth.wait(lambda p: p.stamp_s > moved.stamp_s + 2.0, timeout_s=5)
    assert 0.02 < still.x_m - start.x_m < 0.25
    later = truth.wait(lambda p: p.stamp_s > still.stamp_s + 1.0, timeout_s=5)
    assert later.x_m == pytest.approx(still.x_m, abs=1e-9)
    probe.publish("base/teleop", base_pb2.TeleopCommand(move=base_pb2.TELEOP_MOVE_SPIN_LEFT))
    spun = truth.wait(lambda p: p.yaw_rad > 0.1, timeout_s=5)
    assert math.hypot(spun.x_m - later.x_m, spun.y_m - later.y_m) < 0.01, "spin moved the centre"
    assert stats.wait(timeout_s=5).collisions == 0


def test_obstacle_in_front_gives_range_at_the_right_distance(service, probe, map_path):
    # Facing the panel at x = 6.0 from x = 4.0: the front sensor (on the 0.19 m rim)
    # is 1.81 m from it, inside the 2 m ultrasonic range.
    service("guia-sim", *sim_flags(map_path, "--start-x-m=4.0", "--perfect"))
    scan = probe.expect("sensors/range", base_pb2.RangeScan, timeout_s=5)
    front = next(
        r
        for r in scan.readings
        if r.kind == base_pb2.SENSOR_KIND_ULTRASONIC and abs(r.bearing_rad) < 1e-9
    )
    assert front.hit
    assert front.range_m == pytest.approx(6.0 - 4.0 - ROBOT_RADIUS, abs=0.05)
    back = next(
        r
        for r in scan.readings
        if r.kind == base_pb2.SENSOR_KIND_ULTRASONIC and abs(r.bearing_rad - math.pi) < 1e-9
    )
    assert not back.hit and back.range_m == pytest.approx(back.max_range_m)
    sensed = probe.expect("sensors/obstacles", base_pb2.SensedObstacles, timeout_s=5)
    ahead = [o for o in sensed.obstacles if abs(o.center.y_m - 2.0) < 0.3]
    # The disc's near edge is the panel's face.
    assert ahead and ahead[0].center.x_m - ahead[0].radius_m == pytest.approx(6.0, abs=0.06)
    for o in sensed.obstacles:
        gap = math.hypot(o.center.x_m - 4.0, o.center.y_m - 2.0) - ROBOT_RADIUS - o.radius_m
        assert gap <= sensed.sensor_range_m + 0.06, "an obstacle beyond sensor range"


def test_collision_is_an_incident(service, probe, map_path):
    # The collision monitor off: this is the world's own contact (the monitor would stop short).
    service(
        "guia-sim",
        *sim_flags(map_path, "--start-x-m=5.0", "--speedup=5", "--safety-monitor=false"),
    )
    incidents = probe.collect("incidents", common_pb2.Incident)
    bumpers = probe.collect("base/bumpers", base_pb2.Bumpers)
    truth = probe.collect("sim/true_pose", common_pb2.Pose2D)
    for _ in range(30):
        probe.publish("base/velocity", base_pb2.VelocityCommand(linear_m_s=0.3))
        if incidents.messages:
            break
        truth.wait(lambda p: True, timeout_s=2, after=len(truth.messages))
    hit = incidents.wait(lambda i: i.kind == "collision", timeout_s=10)
    assert hit.source == "simulator" and hit.severity == common_pb2.SEVERITY_ERROR
    assert hit.where.x_m == pytest.approx(6.0 - ROBOT_RADIUS, abs=0.02)
    pressed = bumpers.wait(lambda b: any(b.pressed), timeout_s=5)
    assert pressed.pressed[0], "the front bumper is the first one"
    stats = probe.expect("sim/stats", sim_pb2.SimStats, lambda s: s.collisions >= 1, timeout_s=5)
    assert stats.collisions == 1
    last = truth.wait(lambda p: p.stamp_s >= hit.stamp_s, timeout_s=5)
    assert last.x_m <= 6.0 - ROBOT_RADIUS + 1e-6, "the body went into the panel"


def stepped_pose_log(service, probe, map_path) -> dict[float, tuple[float, float, float]]:
    svc = service(
        "guia-sim",
        *sim_flags(
            map_path,
            "--paused=true",
            "--seed=42",
            "--visitors=4",
            "--odometry-noise-m-per-sqrt-m=0.01",
            "--range-noise-m=0.02",
        ),
    )
    poses = probe.collect("base/odom", common_pb2.Pose2D)
    control(probe, sim_pb2.SIM_ACTION_STEP, step_s=0.5)
    progress = probe.collect("base/progress", base_pb2.SetpointProgress)
    probe.publish("base/setpoints", batch([(2.5, 2.5), (4.5, 1.5), (5.0, 3.0)], batch_id=1))
    # A sample and a query travel apart: step only once the batch is queued.
    progress.wait(lambda p: p.batch_id == 1 and p.remaining == 3, timeout_s=5)
    for _ in range(40):
        reply = control(probe, sim_pb2.SIM_ACTION_STEP, step_s=0.5)
        assert not reply.HasField("error") or reply.error.code == 0, reply.error
        assert reply.clock.paused, "a step keeps a paused clock paused"
    final_time = reply.clock.sim_time_s
    # base/odom is a stream: under load the very last ones may be dropped.
    poses.wait(lambda p: p.stamp_s >= final_time - 0.5 - 1e-6, timeout_s=5)
    svc.stop()
    return {round(p.stamp_s, 6): (p.x_m, p.y_m, p.yaw_rad) for p in poses.messages}


def test_same_seed_same_pose_log(service, probe, map_path):
    first = stepped_pose_log(service, probe, map_path)
    second = stepped_pose_log(service, probe, map_path)
    # base/odom is a stream (it may drop under load): compare every stamp both runs have.
    common = sorted(set(first) & set(second))
    assert len(common) >= 0.9 * max(len(first), len(second)) and len(common) > 100
    assert common[-1] >= 20.0 - 1e-6
    x, y, _ = first[common[-1]]
    assert math.hypot(x - 1.0, y - 2.0) > 2.0, "the robot did not drive"
    assert [first[t] for t in common] == [second[t] for t in common]


def test_control_pause_resume_speedup(service, probe, map_path):
    service("guia-sim", *sim_flags(map_path, "--speedup=2"))
    clocks = probe.collect("clock", common_pb2.Clock)
    running = clocks.wait(lambda c: c.rate == 2.0 and not c.paused, timeout_s=5)
    paused = control(probe, sim_pb2.SIM_ACTION_PAUSE).clock
    assert paused.paused and paused.rate == 0.0 and paused.sim_time_s >= running.sim_time_s
    after = clocks.wait(lambda c: c.seq > paused.seq + 3, timeout_s=5)
    assert after.sim_time_s == paused.sim_time_s and after.paused
    stepped = control(probe, sim_pb2.SIM_ACTION_STEP, step_s=1.5).clock
    assert stepped.sim_time_s == pytest.approx(paused.sim_time_s + 1.5, abs=1e-6)
    fast = control(probe, sim_pb2.SIM_ACTION_SET_SPEEDUP, speedup=20.0).clock
    assert fast.rate == 0.0, "a speed change keeps a paused clock paused"
    resumed = control(probe, sim_pb2.SIM_ACTION_RESUME).clock
    assert resumed.rate == 20.0 and not resumed.paused
    bad = control(probe, sim_pb2.SIM_ACTION_SET_SPEEDUP, speedup=-1.0)
    assert bad.error.code == 803 and "speedup" in bad.error.reason
    bad = control(probe, sim_pb2.SIM_ACTION_UNSPECIFIED)
    assert bad.error.code == 801


def test_battery_charges_at_the_station_and_drains_away(service, probe, map_path):
    service(
        "guia-sim",
        *sim_flags(
            map_path,
            "--start-x-m=1.0",
            "--start-y-m=1.0",
            "--battery-initial-fraction=0.5",
            "--speedup=10",
            "--battery-charge-per-s=0.01",
        ),
    )
    battery = probe.collect("base/battery", base_pb2.Battery)
    first = battery.wait(lambda b: b.charging, timeout_s=5)
    later = battery.wait(lambda b: b.stamp_s > first.stamp_s + 2.0, timeout_s=10)
    assert later.fraction > first.fraction + 0.015
    probe.publish("base/setpoints", batch([(2.5, 1.0)]))
    away = battery.wait(lambda b: not b.charging and b.stamp_s > later.stamp_s, timeout_s=10)
    gone = battery.wait(lambda b: b.stamp_s > away.stamp_s + 1.0, timeout_s=10)
    assert gone.fraction < away.fraction
    stats = probe.expect("sim/stats", sim_pb2.SimStats, timeout_s=5)
    assert stats.charges == 1


def test_bad_commands_are_rejected_with_an_incident(service, probe, map_path):
    service("guia-sim", *sim_flags(map_path))
    incidents = probe.collect("incidents", common_pb2.Incident)
    probe.publish("base/teleop", base_pb2.TeleopCommand(move=base_pb2.TELEOP_MOVE_UNSPECIFIED))
    rejected = incidents.wait(lambda i: i.kind == "rejected_command", timeout_s=5)
    assert "TeleopCommand.move" in rejected.detail and rejected.error.code == 810
    probe.publish("base/setpoints", batch([(math.nan, 1.0)], batch_id=9))
    rejected = incidents.wait(lambda i: "x_m" in i.detail, timeout_s=5)
    probe.publish_raw(
        "base/velocity",
        b"\xff\xff garbage",
        encoding="application/protobuf;guia.base.v1.VelocityCommand",
    )
    truth = probe.expect("sim/true_pose", common_pb2.Pose2D, timeout_s=5)
    assert (truth.x_m, truth.y_m) == (1.0, 2.0)


def test_malformed_map_is_a_clear_error(tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text(
        '<mapa id="x" ancho="800" alto="400" pxcm="1" pared="10">\n'
        '  <obstaculos>\n    <obstaculo> <punto x="1" y="1"/> </obstaculo>\n'
        "</mapa>\n"
    )
    exe = Path(sys.executable).parent / "guia-sim"
    out = subprocess.run([str(exe), f"--map={bad}"], capture_output=True, text=True, timeout=30)
    assert out.returncode == 2
    assert f"{bad}:4" in out.stderr and "malformed XML" in out.stderr


def test_visitors_and_scenario_obstacles_are_in_the_world_and_sensed(
    service, probe, map_path, tmp_path
):
    scenario = tmp_path / "scenario.toml"
    scenario.write_text(
        "[[surprise]]\nx_m = 2.5\ny_m = 2.0\nradius_m = 0.3\n"
        "[[cart]]\npath = [[1.0, 0.6], [5.5, 0.6]]\nspeed_m_s = 0.5\nradius_m = 0.3\n"
    )
    service(
        "guia-sim",
        *sim_flags(map_path, f"--scenario={scenario}", "--visitors=3", "--speedup=5", "--seed=3"),
    )
    worlds = probe.collect("sim/world", sim_pb2.World)
    first = worlds.wait(lambda w: len(w.visitors) == 5, timeout_s=5)
    kinds = sorted(v.kind for v in first.visitors)
    assert kinds == ["cart", "surprise", "visitor", "visitor", "visitor"]
    cart0 = next(v for v in first.visitors if v.kind == "cart")
    later = worlds.wait(lambda w: w.stamp_s > first.stamp_s + 1.0, timeout_s=5)
    cart1 = next(v for v in later.visitors if v.kind == "cart")
    assert abs(cart1.position.x_m - cart0.position.x_m) > 0.2, "the cart did not move"
    # The surprise 2.5 m ahead: its near side is 1.0 m from the robot's centre line start.
    sensed = probe.expect(
        "sensors/obstacles",
        base_pb2.SensedObstacles,
        lambda s: any(
            abs(o.center.y_m - 2.0) < 0.2 and abs(o.center.x_m - o.radius_m - 2.2) < 0.1
            for o in s.obstacles
        ),
        timeout_s=5,
    )
    assert sensed.frame == "odom"


def test_set_pose_places_the_robot_and_stop_halts_it(service, probe, map_path):
    """`--set-pose-moves-truth`: the convention before the localizer (odometry was the
    map pose), kept for tools that place the robot."""
    service("guia-sim", *sim_flags(map_path, "--speedup=5", "--set-pose-moves-truth", "--perfect"))
    poses = probe.collect("base/odom", common_pb2.Pose2D)
    truth = probe.collect("sim/true_pose", common_pb2.Pose2D)
    probe.publish("base/set_pose", common_pb2.Pose2D(x_m=2.0, y_m=1.0, yaw_rad=math.pi / 2))
    placed = poses.wait(lambda p: abs(p.x_m - 2.0) < 1e-9 and abs(p.y_m - 1.0) < 1e-9, timeout_s=5)
    assert placed.yaw_rad == pytest.approx(math.pi / 2) and placed.frame == "odom"
    truth.wait(lambda p: abs(p.x_m - 2.0) < 1e-9, timeout_s=5)
    # Into the panel (x 6.0..6.2): refused with an incident, the robot stays.
    incidents = probe.collect("incidents", common_pb2.Incident)
    probe.publish("base/set_pose", common_pb2.Pose2D(x_m=6.1, y_m=2.0))
    refused = incidents.wait(lambda i: i.kind == "rejected_command", timeout_s=5)
    assert "inside an obstacle" in refused.detail
    probe.publish("base/setpoints", batch([(2.0, 3.5)]))
    moving = truth.wait(lambda p: p.y_m > 1.3, timeout_s=10)
    probe.publish("base/stop", base_pb2.StopCommand(reason="test"))
    progress = probe.collect("base/progress", base_pb2.SetpointProgress)
    progress.wait(lambda p: p.idle and p.remaining == 0, timeout_s=5)
    stopped = truth.wait(lambda p: p.stamp_s > moving.stamp_s + 2.0, timeout_s=5)
    # Braking from <= 0.4 m/s at 0.5 m/s^2 takes <= 0.16 m (plus the message's trip).
    assert stopped.y_m < moving.y_m + 0.5 < 3.5


def test_set_pose_resets_the_odometry_only(service, probe, map_path):
    service("guia-sim", *sim_flags(map_path, "--speedup=5"))
    poses = probe.collect("base/odom", common_pb2.Pose2D)
    truth = probe.collect("sim/true_pose", common_pb2.Pose2D)
    pose = common_pb2.Pose2D(x_m=0.0, y_m=0.0, yaw_rad=0.5, frame="odom")
    probe.publish("base/set_pose", pose)
    placed = poses.wait(lambda p: p.x_m == 0.0 and p.y_m == 0.0, timeout_s=5)
    assert placed.yaw_rad == pytest.approx(0.5) and placed.frame == "odom"
    body = truth.wait(lambda p: p.stamp_s >= placed.stamp_s, timeout_s=5)
    assert (body.x_m, body.y_m, body.frame) == (1.0, 2.0, "map")
    # A map-frame pose is the localizer's business: refused, naming the frame.
    incidents = probe.collect("incidents", common_pb2.Incident)
    probe.publish("base/set_pose", common_pb2.Pose2D(x_m=1.0, y_m=1.0, frame="map"))
    refused = incidents.wait(lambda i: i.kind == "rejected_command", timeout_s=5)
    assert "Pose2D.frame 'map'" in refused.detail and "'odom'" in refused.detail


def test_random_mode_can_put_an_obstacle_inside_the_robot(service, probe, map_path):
    service(
        "guia-sim",
        *sim_flags(
            map_path,
            "--speedup=5",
            "--random-obstacle-probability=1",
            "--random-obstacle-period-s=0.5",
            "--random-obstacle-inside-fraction=1",
        ),
    )
    stats = probe.collect("sim/stats", sim_pb2.SimStats)
    sensed = probe.expect(
        "sensors/obstacles",
        base_pb2.SensedObstacles,
        lambda s: any(
            math.hypot(o.center.x_m - 1.0, o.center.y_m - 2.0) < 0.01 for o in s.obstacles
        ),
        timeout_s=5,
    )
    assert sensed.robot_pose.x_m == pytest.approx(1.0)
    world = probe.expect("sim/world", sim_pb2.World, lambda w: len(w.visitors) > 0, timeout_s=5)
    assert {v.kind for v in world.visitors} == {"random"}
    assert stats.wait(lambda s: s.stamp_s > sensed.stamp_s, timeout_s=5).collisions == 0


def test_noisy_odometry_drifts_from_the_true_pose(service, probe, map_path):
    service(
        "guia-sim",
        *sim_flags(
            map_path,
            "--speedup=10",
            "--odometry-noise-m-per-sqrt-m=0.02",
            "--wheel-diameter-ratio-error=0.01",
        ),
    )
    poses = probe.collect("base/odom", common_pb2.Pose2D)
    truth = probe.collect("sim/true_pose", common_pb2.Pose2D)
    progress = probe.collect("base/progress", base_pb2.SetpointProgress)
    probe.publish("base/setpoints", batch([(3.0, 2.0), (5.0, 2.0), (5.0, 1.0)], batch_id=5))
    done = progress.wait(lambda p: p.batch_id == 5 and p.idle and p.remaining == 0, timeout_s=30)
    believed = poses.wait(lambda p: p.stamp_s >= done.stamp_s, timeout_s=5)
    real = truth.wait(lambda p: p.stamp_s >= believed.stamp_s, timeout_s=5)  # at rest by now
    # It drives on its odometry: the belief is at the goal, the body is off.
    stats = probe.expect("sim/stats", sim_pb2.SimStats, timeout_s=5)
    assert stats.collisions == 0
    assert math.hypot(believed.x_m - 5.0, believed.y_m - 1.0) < 0.06
    assert math.hypot(real.x_m - believed.x_m, real.y_m - believed.y_m) > 0.05


def test_an_accelerated_world_waits_for_the_local_planners_answers(service, probe, map_path):
    """At 20x a planner answering each sensor frame 0.1 s of wall time late would see
    the world 2 s of sim time ahead; paced, it is never more than `pace_lead_s` ahead
    of the last frame answered. A planner that stops answering does not stop the world."""
    service("guia-sim", *sim_flags(map_path, "--speedup=20", "--pace-lead-s=0.3"))
    frames = probe.collect("sensors/obstacles", base_pb2.SensedObstacles)
    frames.wait(timeout_s=10)
    # Slowly across the room (40 s of sim time): the world moves all along (a still
    # world sends no frames, and jumps its clock: nothing in it to react to).
    probe.publish("base/setpoints", batch([(5.5, 2.0)], speed=0.1))
    answered, leads = None, []
    for i in range(30):
        newest = max(f.stamp_s for f in frames.messages)
        # From the second answer on: until the first one arrives the world is not
        # paced yet, and at 20x a loaded machine's few ms of latency run it ahead.
        if i >= 2:
            leads.append(newest - answered)
        probe.publish("map/local_obstacles", map_pb2.LocalObstacles(stamp_s=newest))
        answered = newest
        time.sleep(0.1)  # the slow planner
    assert answered is not None and answered > 1.0, "the world stood still"
    # The lead, plus one sensor period (the frame in flight) and a step of slack.
    assert max(leads) <= 0.3 + 0.1 + 0.05, leads
    # Gone (no more answers): after 5 s of wall time the world runs at its speedup again.
    time.sleep(5.5)
    t0 = max(f.stamp_s for f in frames.messages)
    time.sleep(1.0)
    assert max(f.stamp_s for f in frames.messages) - t0 > 5.0


def test_a_frame_held_for_its_answer_goes_out_again(service, probe, map_path):
    """A stream sample may be dropped on a loaded machine, and a frame the planner
    never got is never answered: held, the simulator sends it again (every 0.25 s
    of wall time), so the world goes on at the planner's pace, not stuck until
    the planner is given up for gone (5 s)."""
    service("guia-sim", *sim_flags(map_path, "--speedup=20", "--pace-lead-s=0.3"))
    answer = probe.node.publisher("map/local_obstacles", map_pb2.LocalObstacles, EVENT)
    seen: dict[float, int] = {}
    answered: list[float] = []

    def planner(frame: base_pb2.SensedObstacles) -> None:
        # Answers a frame only when it comes the second time: the first was "lost".
        seen[frame.stamp_s] = seen.get(frame.stamp_s, 0) + 1
        if seen[frame.stamp_s] == 2 or not answered:
            answered.append(frame.stamp_s)
            answer.put(map_pb2.LocalObstacles(stamp_s=frame.stamp_s))

    probe.node.subscribe("sensors/obstacles", base_pb2.SensedObstacles, planner)
    probe.expect("sensors/obstacles", base_pb2.SensedObstacles, timeout_s=10)
    probe.publish("base/setpoints", batch([(5.5, 2.0)], speed=0.1))
    time.sleep(3.0)
    # Each frame answered a resend later (0.25 s): some 12 in 3 s, not 1 (the first).
    assert len(answered) >= 5, answered
    assert max(answered) - min(answered) > 1.0, answered


def test_visitors_step_aside_when_the_robot_asks_to_pass(service, probe, map_path):
    """The brain's yield sound starting (`sound/started`) is heard by the visitors
    within `visitor_hear_m` of the robot: they walk off, away from it. Another
    sound is not a request to pass."""
    sim = service(
        "guia-sim",
        *sim_flags(map_path, "--speedup=5", "--visitors=8", "--visitor-hear-m=2.5", "--seed=4"),
    )
    worlds = probe.collect("sim/world", sim_pb2.World)
    worlds.wait(lambda w: len(w.visitors) == 8, timeout_s=10)

    def gaps(w: sim_pb2.World) -> dict[int, float]:
        return {
            v.id: math.hypot(v.position.x_m - 1.0, v.position.y_m - 2.0) - v.radius_m - ROBOT_RADIUS
            for v in w.visitors
        }

    def started(sound_id: str) -> None:
        probe.publish(
            "sound/started",
            sound_pb2.SoundStarted(sound_id=sound_id, duration_s=1.0, stamp_s=0.0),
        )

    started("bienvenida")
    before = worlds.messages[-1]
    near = {i for i, g in gaps(before).items() if g <= 2.5}
    assert len(near) >= 2, gaps(before)
    started("paso_por_favor")
    later = worlds.wait(lambda w: w.stamp_s >= before.stamp_s + 4.0, timeout_s=10)
    grown = [gaps(later)[i] - gaps(before)[i] for i in near]
    assert sum(grown) / len(grown) > 0.5, (gaps(before), gaps(later))
    # Heard once: for the yield sound, not for the welcome before it.
    assert sim.log_text().count("the robot asks to pass") == 1, sim.log_text()


# -- the realistic robot (issue 17) and the perfect one -----------------------

# A square by odometry from (1, 2): counter-clockwise above y = 2, clockwise below.
SQUARES = {
    "ccw": [(2.5, 2.0), (2.5, 3.4), (1.0, 3.4), (1.0, 2.0)],
    "cw": [(2.5, 2.0), (2.5, 0.6), (1.0, 0.6), (1.0, 2.0)],
}


def drive_square(service, probe, map_path, corners, *flags: str):
    """Drive `corners` by odometry; the last odometry pose and the true one at rest."""
    svc = service("guia-sim", *sim_flags(map_path, "--speedup=10", *flags))
    odom = probe.collect("base/odom", common_pb2.Pose2D)
    truth = probe.collect("sim/true_pose", common_pb2.Pose2D)
    progress = probe.collect("base/progress", base_pb2.SetpointProgress)
    odom.wait(timeout_s=5)
    probe.publish("base/setpoints", batch(corners, batch_id=4))
    done = progress.wait(lambda p: p.batch_id == 4 and p.idle and p.remaining == 0, timeout_s=40)
    believed = odom.wait(lambda p: p.stamp_s >= done.stamp_s, timeout_s=5)
    real = truth.wait(lambda p: p.stamp_s >= believed.stamp_s, timeout_s=5)
    stats = probe.expect("sim/stats", sim_pb2.SimStats, timeout_s=5)
    assert stats.collisions == 0 and stats.distance_m > 5.0
    svc.stop()
    assert believed.frame == "odom" and real.frame == "map"
    assert math.hypot(believed.x_m - 1.0, believed.y_m - 2.0) < 0.06, "odometry closed it"
    return believed, real


def test_by_default_the_odometry_drifts_from_the_truth(service, probe, map_path):
    """6 m of square with every default (seeded): slip of 1 cm per sqrt(m) per wheel
    and the wheels' systematic errors put the body some centimetres off; the same
    seed, the same drift."""
    first = drive_square(service, probe, map_path, SQUARES["cw"], "--seed=5")
    off = math.hypot(first[1].x_m - first[0].x_m, first[1].y_m - first[0].y_m)
    # Systematic alone: ~10 cm for this square (below); slip adds ~10 cm (1 sigma).
    assert 0.02 < off < 0.6
    again = drive_square(service, probe, map_path, SQUARES["cw"], "--seed=5")
    assert (again[1].x_m, again[1].y_m) == pytest.approx((first[1].x_m, first[1].y_m), abs=1e-9)


def test_a_square_ends_rotated_the_way_the_wheels_are_wrong(service, probe, map_path):
    """No slip, the default wheels (right 0.4 % bigger, base 1 % longer): each straight
    metre by odometry turns the body 0.72 deg left, each right angle by odometry is
    0.9 deg short. Counter-clockwise the two partly cancel, clockwise they add."""
    rotation = {}
    for way, corners in SQUARES.items():
        believed, real = drive_square(
            service, probe, map_path, corners, "--odometry-noise-m-per-sqrt-m=0"
        )
        rotation[way] = math.remainder(real.yaw_rad - believed.yaw_rad, 2 * math.pi)
    # 5.8 m straight: +0.073 rad; three corners of 90 deg: -/+0.047 rad.
    assert 0.01 < rotation["ccw"] < 0.05
    assert 0.09 < rotation["cw"] < 0.15


def test_perfect_is_the_ideal_robot(service, probe, map_path):
    believed, real = drive_square(service, probe, map_path, SQUARES["cw"], "--perfect")
    assert math.hypot(real.x_m - believed.x_m, real.y_m - believed.y_m) < 1e-3
    assert abs(math.remainder(real.yaw_rad - believed.yaw_rad, 2 * math.pi)) < 1e-3


def teleport(probe, x: float, y: float, yaw: float = 0.0) -> sim_pb2.SimControlReply:
    pose = common_pb2.Pose2D(x_m=x, y_m=y, yaw_rad=yaw, frame="map")
    return control(probe, sim_pb2.SIM_ACTION_TELEPORT, pose=pose)


def test_missed_echoes_come_at_their_rate(service, probe, map_path):
    # At (5.5, 2.0) facing the panel (x = 6.0): the front and +-45 deg ultrasonic
    # sensors and the +-22.5 deg infrared ones should all hit. Each teleport (a new
    # pose, a new ray cast) gives one scan.
    service("guia-sim", *sim_flags(map_path, "--start-x-m=5.5", "--idle-period-s=100"))
    scans = probe.collect("sensors/range", base_pb2.RangeScan)
    for k in range(300):
        reply = teleport(probe, 5.5, 2.0 + 1e-4 * (k % 2))
        assert reply.error.code == 0, reply.error.reason
    scans.wait(lambda s: abs(s.pose.x_m - 5.5) < 1e-9 and len(scans.messages) > 250, timeout_s=5)
    should = missed = 0
    for scan in scans.messages:
        assert scan.pose.frame == "odom"
        for r in scan.readings:
            if min(abs(r.bearing_rad), abs(r.bearing_rad - 2 * math.pi)) < 0.8:
                should += 1
                missed += not r.hit
                if r.hit:
                    assert r.range_m < 0.6
    assert should >= 5 * 250
    assert missed / should == pytest.approx(0.05, abs=0.02)


GLASS_MAP = """<!-- 8 m x 4 m: a glass case at x 3..3.5 ahead of the start, a panel at x 6..6.2,
     and three beacons: in the open, behind the glass case, behind the panel. -->
<mapa id="glass" ancho="800" alto="400" pxcm="1" pared="10">
  <objetivos>
    <objetivo id="Vitrina" vidrio="TRUE">
      <punto x="300" y="150"/> <punto x="350" y="150"/>
      <punto x="350" y="250"/> <punto x="300" y="250"/>
    </objetivo>
  </objetivos>
  <obstaculos>
    <obstaculo>
      <punto x="600" y="100"/> <punto x="620" y="100"/>
      <punto x="620" y="300"/> <punto x="600" y="300"/>
    </obstaculo>
  </obstaculos>
  <balizas>
    <baliza id="open" x="100" y="380"/>
    <baliza id="behind_glass" x="450" y="200"/>
    <baliza id="behind_panel" x="750" y="200"/>
  </balizas>
</mapa>
"""


@pytest.fixture
def glass_map(tmp_path) -> Path:
    path = tmp_path / "glass.xml"
    path.write_text(GLASS_MAP)
    return path


def front(scan: base_pb2.RangeScan) -> base_pb2.RangeReading:
    return next(
        r
        for r in scan.readings
        if r.kind == base_pb2.SENSOR_KIND_ULTRASONIC and abs(r.bearing_rad) < 1e-9
    )


def test_glass_is_not_seen_by_the_ring_but_stops_the_robot(service, probe, glass_map):
    svc = service("guia-sim", *sim_flags(glass_map, "--perfect"))
    seen = front(probe.expect("sensors/range", base_pb2.RangeScan, timeout_s=5))
    assert seen.hit and seen.range_m == pytest.approx(3.0 - 1.0 - ROBOT_RADIUS, abs=1e-6)
    svc.stop()
    service("guia-sim", *sim_flags(glass_map, "--speedup=5", "--missed-echo-probability=0"))
    scans = probe.collect("sensors/range", base_pb2.RangeScan)
    incidents = probe.collect("incidents", common_pb2.Incident)
    truth = probe.collect("sim/true_pose", common_pb2.Pose2D)
    assert not front(scans.wait(timeout_s=5)).hit, "the ring saw the glass"
    deadline = time.monotonic() + 15.0
    while not incidents.messages and time.monotonic() < deadline:
        probe.publish("base/velocity", base_pb2.VelocityCommand(linear_m_s=0.3))
        time.sleep(0.1)
    hit = incidents.wait(lambda i: i.kind == "collision", timeout_s=10)
    assert hit.where.x_m == pytest.approx(3.0 - ROBOT_RADIUS, abs=0.03)
    # All the way to the glass, the front sensor never saw it.
    approach = [s for s in scans.messages if s.stamp_s <= hit.stamp_s]
    assert len(approach) > 10 and not any(front(s).hit for s in approach)
    last = truth.wait(lambda p: p.stamp_s >= hit.stamp_s, timeout_s=5)
    assert last.x_m <= 3.0 - ROBOT_RADIUS + 0.02, "the body went into the glass"


def test_beacons_in_line_of_sight_are_published(service, probe, glass_map, map_path):
    service("guia-sim", *sim_flags(glass_map, "--speedup=5"))
    beacons = probe.collect("sensors/beacons", base_pb2.BeaconRanges)
    probe.publish("base/setpoints", batch([(2.0, 2.0)]))
    beacons.wait_count(10, timeout_s=10)
    stamps = sorted(m.stamp_s for m in beacons.messages)
    moving = [b - a for a, b in zip(stamps, stamps[1:], strict=False) if b - a < 1.0]
    assert moving and min(moving) == pytest.approx(0.2, abs=0.011)  # every 0.2 s of sim time
    truth = probe.collect("sim/true_pose", common_pb2.Pose2D)
    for msg in beacons.messages[-5:]:
        assert msg.odom.frame == "odom" and msg.stamp_s > 0
        got = {r.id: r.range_m for r in msg.ranges}
        # The panel blocks its beacon, the glass case does not.
        assert set(got) == {"open", "behind_glass"}
    # At rest at (2, 2) (within the odometry's drift): 1.8 m to one, 2.5 m to the other.
    probe.publish("base/stop", base_pb2.StopCommand(reason="test"))
    rest = truth.wait(lambda p: p.stamp_s > beacons.messages[-1].stamp_s + 1.0, timeout_s=10)
    last = beacons.wait(lambda m: m.stamp_s >= rest.stamp_s - 0.2, timeout_s=10)
    got = {r.id: r.range_m for r in last.ranges}
    for beacon, (bx, by) in {"open": (1.0, 3.8), "behind_glass": (4.5, 2.0)}.items():
        distance = math.hypot(bx - rest.x_m, by - rest.y_m)
        assert got[beacon] == pytest.approx(distance, abs=5 * 0.15)


def test_no_beacons_nothing_on_their_key(service, probe, glass_map, map_path):
    for where, flags in ((glass_map, ["--no-beacons"]), (map_path, [])):
        svc = service("guia-sim", *sim_flags(where, "--speedup=5", *flags))
        beacons = probe.collect("sensors/beacons", base_pb2.BeaconRanges)
        probe.publish("base/setpoints", batch([(2.0, 2.0)]))
        probe.expect("sensors/range", base_pb2.RangeScan, timeout_s=5)
        time.sleep(1.0)
        assert beacons.messages == []
        svc.stop()


def test_teleport_moves_the_truth_and_not_the_odometry(service, probe, map_path):
    service("guia-sim", *sim_flags(map_path, "--speedup=5"))
    odom = probe.collect("base/odom", common_pb2.Pose2D)
    truth = probe.collect("sim/true_pose", common_pb2.Pose2D)
    before = odom.wait(timeout_s=5)
    reply = teleport(probe, 4.0, 1.0, math.pi / 2)
    assert reply.error.code == 0 and reply.clock.sim_time_s > 0
    moved = truth.wait(lambda p: p.x_m == 4.0 and p.y_m == 1.0, timeout_s=5)
    assert moved.yaw_rad == pytest.approx(math.pi / 2)
    now = odom.wait(lambda p: p.stamp_s >= moved.stamp_s, timeout_s=5)
    assert (now.x_m, now.y_m, now.yaw_rad) == (before.x_m, before.y_m, before.yaw_rad)
    # Into the panel, into a wall, off the map, in the odometry's frame: refused.
    for x, y, why in (
        (6.1, 2.0, "inside an obstacle"),
        (0.05, 2.0, "or a wall"),
        (9.0, 2.0, "outside the map"),
    ):
        bad = teleport(probe, x, y)
        assert bad.error.code == 804 and why in bad.error.reason, bad.error.reason
        assert bad.clock.sim_time_s > 0
    bad = control(
        probe, sim_pb2.SIM_ACTION_TELEPORT, pose=common_pb2.Pose2D(x_m=2.0, y_m=2.0, frame="odom")
    )
    assert bad.error.code == 804 and "'odom'" in bad.error.reason
    assert control(probe, sim_pb2.SIM_ACTION_TELEPORT).error.code == 804
    last = truth.wait(lambda p: p.stamp_s > moved.stamp_s + 1.0, timeout_s=5)
    assert (last.x_m, last.y_m) == (4.0, 1.0)
