from __future__ import annotations

import math

import numpy as np
import pytest
from guia_sim.robot import Mode, Pose, Robot, RobotParams

DT = 0.01


def run(robot: Robot, seconds: float, log: list | None = None) -> None:
    for _ in range(round(seconds / DT)):
        robot.step(DT)
        if log is not None:
            log.append((robot.linear_m_s, robot.angular_rad_s, robot.true_pose))


def test_setpoints_are_reached_within_speed_and_acceleration_limits():
    params = RobotParams(
        max_speed_m_s=0.4,
        max_accel_m_s2=0.5,
        max_angular_speed_rad_s=1.2,
        max_angular_accel_rad_s2=2.0,
    )
    robot = Robot(params, Pose(0.0, 0.0, 0.0))
    robot.command_setpoints(
        [(1.0, 0.0, 0.0), (2.0, 1.0, 0.3), (2.0, 2.0, 0.0)], batch_id=4, replace=True
    )
    log: list = []
    run(robot, 20.0, log)
    end = robot.true_pose
    assert math.hypot(end.x_m - 2.0, end.y_m - 2.0) <= params.setpoint_tolerance_m
    assert robot.progress().idle and robot.progress().next_index == 3
    v = np.array([e[0] for e in log])
    w = np.array([e[1] for e in log])
    assert np.abs(v).max() <= 0.4 + 1e-9 and np.abs(v).max() > 0.35
    assert np.abs(np.diff(v)).max() <= 0.5 * DT + 1e-9
    assert np.abs(w).max() <= 1.2 + 1e-9
    assert np.abs(np.diff(w)).max() <= 2.0 * DT + 1e-9
    # Wheels never exceed the speed limit either.
    wheels = np.abs(v[:, None] + np.outer(w, [-1, 1]) * params.wheel_base_m / 2)
    assert wheels.max() <= 0.4 + 1e-9


def test_stretch_speed_limit_is_obeyed():
    robot = Robot(RobotParams(), Pose(0.0, 0.0, 0.0))
    robot.command_setpoints([(3.0, 0.0, 0.2)], batch_id=1, replace=True)
    log: list = []
    run(robot, 5.0, log)
    assert max(e[0] for e in log) == pytest.approx(0.2, abs=1e-9)


def test_append_keeps_the_queue_and_replace_drops_it():
    robot = Robot(RobotParams(), Pose(0.0, 0.0, 0.0))
    robot.command_setpoints([(1.0, 0.0, 0.0)], batch_id=1, replace=True)
    robot.command_setpoints([(2.0, 0.0, 0.0), (3.0, 0.0, 0.0)], batch_id=2, replace=False)
    assert robot.progress().remaining == 3 and robot.progress().batch_id == 1
    robot.command_setpoints([(0.0, 1.0, 0.0)], batch_id=3, replace=True)
    assert robot.progress().remaining == 1 and robot.progress().batch_id == 3
    robot.stop()
    assert robot.progress().remaining == 0 and robot.mode is Mode.IDLE


def test_teleop_and_velocity_hold_only_for_their_timeouts():
    params = RobotParams(teleop_timeout_s=0.5, velocity_timeout_s=1.0, teleop_speed_m_s=0.3)
    robot = Robot(params, Pose(0.0, 0.0, 0.0))
    robot.command_teleop("forward")
    run(robot, 0.4)
    assert robot.mode is Mode.TELEOP and robot.linear_m_s > 0
    run(robot, 2.0)
    assert robot.mode is Mode.IDLE and robot.linear_m_s == 0.0
    travelled = robot.true_pose.x_m
    assert 0.05 < travelled < 0.3 * 0.5 + 0.1
    robot.command_velocity(0.2, 0.5)
    run(robot, 0.9)
    assert robot.mode is Mode.VELOCITY
    run(robot, 2.0)
    assert robot.mode is Mode.IDLE and not robot.moving
    with pytest.raises(ValueError, match="unknown teleop move"):
        robot.command_teleop("jump")


def test_teleop_moves_turn_the_named_way():
    for move, forward, turns_left in [
        ("forward_left", True, True),
        ("forward_right", True, False),
        ("back_left", False, False),
        ("back_right", False, True),
        ("spin_left", None, True),
        ("spin_right", None, False),
    ]:
        robot = Robot(RobotParams(teleop_timeout_s=1.0), Pose(0.0, 0.0, 0.0))
        robot.command_teleop(move, 0.5)
        run(robot, 0.8)
        pose = robot.true_pose
        assert (pose.yaw_rad > 0) == turns_left, move
        if forward is None:
            assert math.hypot(pose.x_m, pose.y_m) < 1e-9, move
        else:
            assert (pose.x_m > 0) == forward, move


def test_odometry_follows_truth_without_noise_and_drifts_with_it():
    exact = Robot(RobotParams(), Pose(0.0, 0.0, 0.0))
    exact.command_setpoints([(3.0, 0.0, 0.0), (3.0, 3.0, 0.0)], batch_id=1, replace=True)
    run(exact, 20.0)
    t, o = exact.true_pose, exact.odom_pose
    assert math.hypot(t.x_m - o.x_m, t.y_m - o.y_m) < 1e-3  # encoder quantisation only
    ticks_per_m = 500 * 50 / (2 * math.pi * 0.05)
    mean_ticks = sum(exact.encoder_ticks) / 2
    assert mean_ticks / ticks_per_m == pytest.approx(6.0, rel=0.05)  # ~6 m driven (plus the turn)

    noisy = Robot(
        RobotParams(odometry_noise_m_per_sqrt_m=0.02, wheel_diameter_ratio_error=0.01),
        Pose(0.0, 0.0, 0.0),
        np.random.default_rng(3),
    )
    noisy.command_setpoints([(3.0, 0.0, 0.0), (3.0, 3.0, 0.0)], batch_id=1, replace=True)
    run(noisy, 20.0)
    t, o = noisy.true_pose, noisy.odom_pose
    # It drives on its odometry: the belief is at the goal, the body is not.
    assert math.hypot(o.x_m - 3.0, o.y_m - 3.0) < 0.06
    assert math.hypot(t.x_m - o.x_m, t.y_m - o.y_m) > 0.05


def test_set_pose_corrects_odometry_and_optionally_the_body():
    robot = Robot(RobotParams(), Pose(0.0, 0.0, 0.0))
    robot.set_pose(Pose(1.0, 2.0, 0.5), move_truth=False)
    assert (robot.odom_pose.x_m, robot.true_pose.x_m) == (1.0, 0.0)
    robot.set_pose(Pose(4.0, 2.0, 0.5), move_truth=True)
    assert robot.true_pose.x_m == 4.0


def test_invalid_parameters_are_refused():
    with pytest.raises(ValueError, match="max_speed_m_s must be > 0"):
        Robot(RobotParams(max_speed_m_s=0.0), Pose(0, 0, 0))


def _distance_to_polyline(x: float, y: float, points: list[tuple[float, float]]) -> float:
    best = math.inf
    for (ax, ay), (bx, by) in zip(points, points[1:], strict=False):
        ex, ey = bx - ax, by - ay
        t = max(0.0, min(1.0, ((x - ax) * ex + (y - ay) * ey) / (ex * ex + ey * ey)))
        best = min(best, math.hypot(ax + t * ex - x, ay + t * ey - y))
    return best


def test_a_path_sampled_every_40_cm_is_followed_closely():
    # The local planner's style: an L of setpoints 0.4 m apart, a right-angle corner.
    path = [(0.4 * i, 0.0) for i in range(1, 8)] + [(2.8, 0.4 * j) for j in range(1, 7)]
    robot = Robot(RobotParams(), Pose(0.0, 0.0, 0.0))
    robot.command_setpoints([(x, y, 0.0) for x, y in path], batch_id=1, replace=True)
    worst, fastest = 0.0, 0.0
    for _ in range(round(30 / DT)):
        robot.step(DT)
        pose = robot.true_pose
        worst = max(worst, _distance_to_polyline(pose.x_m, pose.y_m, [(0.0, 0.0), *path]))
        fastest = max(fastest, robot.linear_m_s)
    assert robot.progress().idle and robot.progress().next_index == len(path)
    assert worst < 0.05, f"strayed {worst:.3f} m from the path"
    assert fastest > 0.45, "it crawled along straight stretches"
