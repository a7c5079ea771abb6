"""The collision monitor alone, in the base's own path (issue 18).

No planner runs: the test sends setpoint batches straight at the base, as a
local planner would, and a visitor steps in front of the robot while it
drives at 0.5 m/s. The base must stop short of contact on what its own ring
really sees (the realistic robot: range noise, missed echoes), then turn
away when given somewhere else to go, and go on. With the monitor off the
very same run collides: the threat is real.

The simulator runs paused and is stepped (`sim/control`), so the run is the
same every time; the PIC bridge version drives the emulated PIC's world
through the serial line on the wall clock.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import pytest
from guia.base.v1 import base_pb2, safety_pb2
from guia.common.v1 import common_pb2
from guia.sim.v1 import sim_pb2
from guia_testing.rig import TINY_MAP

ROBOT_R = 0.19
VISITOR_R = 0.25
START = (1.0, 5.0)
# The robot reaches 0.5 m/s after 1 s (0.5 m/s2) and is at x = 3.0 at 4.5 s; the
# visitor steps in then, its near edge 0.8 m ahead of the rim.
APPEAR_S = 4.5
VISITOR = (3.0 + ROBOT_R + 0.8 + VISITOR_R, 5.0)
SPEED = 0.5


def world_files(tmp: Path) -> tuple[Path, Path]:
    map_path = tmp / "room.xml"
    map_path.write_text(TINY_MAP)
    scenario = tmp / "visitor.toml"
    scenario.write_text(
        f"[[surprise]]\nx_m = {VISITOR[0]}\ny_m = {VISITOR[1]}\nradius_m = {VISITOR_R}\n"
        f"appear_s = {APPEAR_S}\n"
    )
    return map_path, scenario


def batch(points, *, batch_id: int) -> base_pb2.SetpointBatch:
    msg = base_pb2.SetpointBatch(batch_id=batch_id, replace=True, frame="odom")
    for x, y in points:
        msg.setpoints.add(point=common_pb2.Point2(x_m=x, y_m=y), max_speed_m_s=SPEED)
    return msg


def step(probe, seconds: float) -> sim_pb2.SimControlReply:
    reply = probe.query_until(
        "sim/control",
        sim_pb2.SimControl(action=sim_pb2.SIM_ACTION_STEP, step_s=seconds),
        sim_pb2.SimControlReply,
    )
    assert not reply.HasField("error") or reply.error.code == 0, reply.error
    return reply


def gap(pose) -> float:
    """Between the robot's disc and the visitor's."""
    return math.hypot(pose.x_m - VISITOR[0], pose.y_m - VISITOR[1]) - ROBOT_R - VISITOR_R


def start_sim(service, tmp: Path, *extra: str):
    map_path, scenario = world_files(tmp)
    return service(
        "guia-sim",
        f"--map={map_path}",
        f"--scenario={scenario}",
        f"--start-x-m={START[0]}",
        f"--start-y-m={START[1]}",
        "--max-speed-m-s=0.5",
        "--max-accel-m-s2=0.5",
        f"--robot-radius-m={ROBOT_R}",
        "--paused=true",
        "--pace-lead-s=0",
        "--commanders=",
        "--seed=3",
        *extra,
    )


def drive_at_the_visitor(probe, truth) -> dict:
    """Drive straight at where the visitor will step in; the figures of the run."""
    progress = probe.collect("base/progress", base_pb2.SetpointProgress)
    probe.publish("base/setpoints", batch([(9.0, 5.0)], batch_id=1))
    progress.wait(lambda p: p.batch_id == 1 and p.remaining == 1, timeout_s=10)
    for _ in range(int(APPEAR_S / 0.5)):
        step(probe, 0.5)
    at_appear = truth.wait(lambda p: p.stamp_s >= APPEAR_S - 0.11, timeout_s=5)
    before = [p for p in truth.messages if APPEAR_S - 0.6 <= p.stamp_s <= APPEAR_S]
    speed = (before[-1].x_m - before[0].x_m) / (before[-1].stamp_s - before[0].stamp_s)
    for _ in range(10):
        step(probe, 0.5)
    stats = probe.expect("sim/stats", sim_pb2.SimStats, lambda s: True, timeout_s=5)
    time.sleep(0.3)  # the last poses of the steps
    after = [p for p in truth.messages if p.stamp_s >= APPEAR_S]
    return {
        "speed": speed,
        "at_appear": at_appear,
        "min_gap": min(gap(p) for p in after),
        "last": max(truth.messages, key=lambda p: p.stamp_s),
        "stats": probe.expect("sim/stats", sim_pb2.SimStats, lambda s: True, timeout_s=5),
        "first_stats": stats,
    }


def test_the_monitor_stops_short_of_a_visitor_and_the_robot_turns_away(service, probe, tmp_path):
    start_sim(service, tmp_path)
    truth = probe.collect("sim/true_pose", common_pb2.Pose2D)
    odom = probe.collect("base/odom", common_pb2.Pose2D)
    states = probe.collect("safety/monitor", safety_pb2.SafetyMonitorState)
    incidents = probe.collect("incidents", common_pb2.Incident)
    run = drive_at_the_visitor(probe, truth)
    print(
        f"monitor on: {run['speed']:.3f} m/s when the visitor stepped in "
        f"{gap(run['at_appear']):.3f} m ahead; stopped after "
        f"{run['last'].x_m - run['at_appear'].x_m:.3f} m, min clearance {run['min_gap']:.3f} m"
    )
    assert run["speed"] == pytest.approx(SPEED, abs=0.03), "not driving at 0.5 m/s"
    assert run["stats"].collisions == 0
    assert 0.0 < run["min_gap"] < 0.3, "stopped short of contact (and not miles off)"
    # At rest, held (the approach ends in a stop short of the stop zone, or the stop
    # zone holds it); said on safety/monitor and as an incident.
    recent = [p for p in truth.messages if p.stamp_s >= run["last"].stamp_s - 1.0]
    # At rest: a noisy echo at the approach's floor may let it twitch a few mm (< 2 cm/s).
    assert max(p.x_m for p in recent) - min(p.x_m for p in recent) < 0.02, "not at rest"
    held = states.wait(lambda s: s.holding and s.allowed_linear_m_s == 0.0, timeout_s=5)
    assert held.zone in ("stop", "approach") and held.reading_index >= 0
    assert {z.name for z in held.zones} == {"stop", "slow", "approach"}
    stop = incidents.wait(lambda i: i.kind == "safety_stop", timeout_s=5)
    assert stop.source == "simulator" and "zone '" in stop.detail

    # Told to go elsewhere (to its left), it turns in place and goes on.
    # (Setpoints are in the odometry frame, which has drifted from the truth by now.)
    progress = probe.collect("base/progress", base_pb2.SetpointProgress)
    here = odom.wait(lambda p: p.stamp_s >= run["last"].stamp_s, timeout_s=5)
    goal = (here.x_m - 2.0 * math.sin(here.yaw_rad), here.y_m + 2.0 * math.cos(here.yaw_rad))
    probe.publish("base/setpoints", batch([goal], batch_id=2))
    progress.wait(lambda p: p.batch_id == 2 and p.remaining == 1, timeout_s=10)
    for _ in range(16):
        step(probe, 0.5)
    progress.wait(lambda p: p.batch_id == 2 and p.idle and p.next_index == 1, timeout_s=5)
    time.sleep(0.3)
    final = max(odom.messages, key=lambda p: p.stamp_s)
    assert math.hypot(final.x_m - goal[0], final.y_m - goal[1]) < 0.06, "it did not go on"
    moved = max(truth.messages, key=lambda p: p.stamp_s)
    assert math.hypot(moved.x_m - run["last"].x_m, moved.y_m - run["last"].y_m) > 1.8
    stats = probe.expect("sim/stats", sim_pb2.SimStats, lambda s: True, timeout_s=5)
    assert stats.collisions == 0


def test_without_the_monitor_the_same_run_collides(service, probe, tmp_path):
    start_sim(service, tmp_path, "--safety-monitor=false")
    truth = probe.collect("sim/true_pose", common_pb2.Pose2D)
    run = drive_at_the_visitor(probe, truth)
    print(
        f"monitor off: {run['speed']:.3f} m/s when the visitor stepped in; "
        f"collisions {run['stats'].collisions}, min clearance {max(0.0, run['min_gap']):.3f} m"
    )
    assert run["speed"] == pytest.approx(SPEED, abs=0.03)
    assert run["stats"].collisions >= 1


def test_a_zone_that_is_not_a_simple_polygon_is_refused_at_start(tmp_path):
    import subprocess
    import sys

    map_path, _ = world_files(tmp_path)
    for module in ("guia_sim.main", "guia_pic_bridge.main"):
        extra = [f"--map={map_path}"] if module == "guia_sim.main" else ["--port=/nonexistent"]
        done = subprocess.run(
            [sys.executable, "-m", module, *extra, "--safety-slow-zone=0,0,1,1,1,0,0,1"],
            capture_output=True,
            text=True,
            timeout=30,
        )
        assert done.returncode != 0, module
        assert "zone 'slow': edges 1 and 3 cross: not a simple polygon" in done.stderr, (
            module,
            done.stderr,
        )


# -- the same through the PIC bridge and the emulated PIC, on the wall clock ---------------

PIC_APPEAR_S = 9.0  # emulated PIC's world time; the robot is sent off 4.5 s before


def bridge_run(service, probe, mesh, tmp_path, *bridge_flags: str) -> dict:
    from guia_testing.rig import EmulatedPic, PtyPair

    pair = PtyPair(tmp_path)
    map_path, scenario = world_files(tmp_path)
    scenario.write_text(scenario.read_text().replace(f"{APPEAR_S}", f"{PIC_APPEAR_S}"))
    truth = probe.collect("sim/true_pose", common_pb2.Pose2D)
    stats = probe.collect("sim/stats", sim_pb2.SimStats)
    pic = EmulatedPic(
        pair.device,
        tmp_path,
        f"--scenario={scenario}",
        f"--start-x-m={START[0]}",
        f"--start-y-m={START[1]}",
        "--max-speed-m-s=0.5",
        "--max-accel-m-s2=0.5",
        f"--robot-radius-m={ROBOT_R}",
        "--seed=3",
        "--truth",
        *mesh.args(clock="wall"),
    )
    try:
        service("guia-pic-bridge", f"--port={pair.host}", *bridge_flags, alive_name="pic_bridge")
        progress = probe.collect("base/progress", base_pb2.SetpointProgress)
        truth.wait(lambda p: p.stamp_s >= PIC_APPEAR_S - 4.5, timeout_s=20)
        probe.publish("base/setpoints", batch([(9.0, 5.0)], batch_id=1))
        progress.wait(lambda p: p.batch_id == 1 and not p.idle, timeout_s=5)
        truth.wait(lambda p: p.stamp_s >= PIC_APPEAR_S + 5.0, timeout_s=20)
        before = [p for p in truth.messages if PIC_APPEAR_S - 0.6 <= p.stamp_s <= PIC_APPEAR_S]
        speed = (before[-1].x_m - before[0].x_m) / (before[-1].stamp_s - before[0].stamp_s)
        after = [p for p in truth.messages if p.stamp_s >= PIC_APPEAR_S]
        at_appear = after[0]
        run = {
            "speed": speed,
            "at_appear": at_appear,
            "min_gap": min(gap(p) for p in after),
            "last": after[-1],
            "collisions": max(s.collisions for s in stats.wait_count(1, timeout_s=5)),
            "truth": truth,
            "progress": progress,
        }
        recent = [p for p in after if p.stamp_s >= after[-1].stamp_s - 1.0]
        run["still"] = max(p.x_m for p in recent) - min(p.x_m for p in recent) < 0.02
        if "--safety-monitor=false" not in bridge_flags:
            # Told to go elsewhere (to its left, in the odometry frame), it goes on.
            odom = probe.collect("base/odom", common_pb2.Pose2D)
            here = odom.wait(timeout_s=5)
            goal = (
                here.x_m - 1.5 * math.sin(here.yaw_rad),
                here.y_m + 1.5 * math.cos(here.yaw_rad),
            )
            probe.publish("base/setpoints", batch([goal], batch_id=2))
            progress.wait(lambda p: p.batch_id == 2 and p.idle and p.next_index == 1, timeout_s=15)
            final = truth.wait(timeout_s=5, after=len(truth.messages))
            run["went_on_m"] = math.hypot(final.x_m - run["last"].x_m, final.y_m - run["last"].y_m)
            time.sleep(0.5)
            run["collisions_after"] = max(s.collisions for s in stats.wait_count(1, timeout_s=5))
        return run
    finally:
        pic.stop()
        pair.close()


def test_through_the_pic_bridge_the_monitor_caps_the_emulated_pic(service, probe, mesh, tmp_path):
    states = probe.collect("safety/monitor", safety_pb2.SafetyMonitorState)
    incidents = probe.collect("incidents", common_pb2.Incident)
    run = bridge_run(service, probe, mesh, tmp_path)
    print(
        f"PIC bridge, monitor on: {run['speed']:.3f} m/s when the visitor stepped in "
        f"{gap(run['at_appear']):.3f} m ahead; min clearance {run['min_gap']:.3f} m, "
        f"collisions {run['collisions']}"
    )
    assert run["speed"] == pytest.approx(SPEED, abs=0.05), "not driving at 0.5 m/s"
    assert run["collisions"] == 0
    assert 0.0 < run["min_gap"] < 0.3 and run["still"]
    held = states.wait(lambda s: s.holding and s.action == safety_pb2.SAFETY_ACTION_STOP)
    assert held.zone == "stop" and held.forward.speed_m_s == 0.0
    stop = incidents.wait(lambda i: i.kind == "safety_stop", timeout_s=5)
    assert stop.source == "pic_bridge"
    assert run["went_on_m"] > 1.3 and run["collisions_after"] == 0


def test_through_the_pic_bridge_without_the_monitor_the_same_run_collides(
    service, probe, mesh, tmp_path
):
    run = bridge_run(service, probe, mesh, tmp_path, "--safety-monitor=false")
    print(f"PIC bridge, monitor off: collisions {run['collisions']}")
    assert run["speed"] == pytest.approx(SPEED, abs=0.05)
    assert run["collisions"] >= 1
