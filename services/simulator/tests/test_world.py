from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from guia_sim.mapfile import load_map
from guia_sim.robot import Pose
from guia_sim.scene import StaticScene
from guia_sim.visitors import RandomMode
from guia_sim.world import World, WorldParams


def make(room, **kw) -> World:
    return World(room, WorldParams(**kw))


def test_driving_into_a_wall_is_one_collision_and_the_body_stays_out(room):
    world = make(room, start=Pose(9.0, 3.0, 0.0))  # inner wall face at x = 9.9
    for _ in range(20):
        world.robot.command_velocity(0.3, 0.0)
        world.advance(0.5)
    assert world.collisions == 1
    [hit] = world.drain_collisions()
    assert hit.what == "wall" and hit.x_m == pytest.approx(9.9 - 0.19, abs=0.01)
    assert world.true_pose.x_m <= 9.9 - 0.19
    assert world.bumpers == (True, False, False, False)  # front
    ticks = list(world.robot.encoder_ticks)
    world.robot.command_velocity(0.3, 0.0)
    world.advance(0.5)
    assert world.robot.encoder_ticks == ticks, "blocked wheels counted pulses"
    # Backing off releases the bumper and ends the contact; a second push is a second hit.
    world.robot.command_velocity(-0.2, 0.0)
    world.advance(1.0)
    assert world.bumpers == (False,) * 4 and not world.in_contact
    for _ in range(6):
        world.robot.command_velocity(0.3, 0.0)
        world.advance(0.5)
    assert world.collisions == 2
    assert world.min_clearance_m == pytest.approx(0.0, abs=0.01)


def test_backing_into_an_exhibit_presses_the_back_bumper(room):
    world = make(room, start=Pose(5.3, 3.0, 0.0))  # exhibit V1 spans x 4..5
    for _ in range(6):
        world.robot.command_velocity(-0.2, 0.0)
        world.advance(0.5)
    assert world.collisions == 1 and world.drain_collisions()[0].what == "obstacle"
    assert world.bumpers == (False, False, True, False)


def test_start_inside_an_obstacle_is_refused(room):
    with pytest.raises(ValueError, match="inside an obstacle"):
        make(room, start=Pose(4.5, 3.0, 0.0))


def pose_log(room, seed: int) -> list[tuple[float, float, float]]:
    world = make(
        room,
        seed=seed,
        visitors=6,
        start=Pose(1.0, 1.0, 0.0),
        random_mode=RandomMode(probability=0.5, period_s=1.0),
    )
    log = []
    world.robot.command_setpoints(
        [(3.0, 1.0, 0.0), (3.0, 5.0, 0.0), (9.0, 5.0, 0.0)], batch_id=1, replace=True
    )
    for _ in range(300):
        world.advance(0.1)
        p = world.true_pose
        log.append((p.x_m, p.y_m, p.yaw_rad))
        log.extend((e.x_m, e.y_m, e.radius_m) for e in world.crowd.active())
    return log


def test_same_seed_same_trajectory_other_seed_other_crowd(room):
    first, second, other = pose_log(room, 7), pose_log(room, 7), pose_log(room, 8)
    assert first == second
    assert first != other


def test_noisy_odometry_is_deterministic_per_seed(room):
    from guia_sim.robot import RobotParams

    def run(seed):
        world = make(room, seed=seed, robot=RobotParams(odometry_noise_m_per_sqrt_m=0.02))
        world.robot.command_setpoints([(6.0, 1.0, 0.0)], batch_id=1, replace=True)
        world.advance(20.0)
        return world.true_pose, world.odometry_pose

    assert run(3) == run(3)
    assert run(3) != run(4)


def test_scan_sees_visitors_and_is_not_recast_while_still(room):
    world = make(room, start=Pose(1.0, 3.0, 0.0))
    world.crowd.add_surprise(2.0, 3.0, radius_m=0.3)
    world.advance(0.1)
    readings = world.scan()
    assert readings[0].hit and readings[0].range_m == pytest.approx(2.0 - 0.3 - 1.0 - 0.19)
    assert world.scan() is readings  # cached: nothing moved
    sensed = world.sensed_obstacles()
    assert any(abs(o.x_m - 1.7) < 0.1 and abs(o.y_m - 3.0) < 0.1 for o in sensed)
    assert world.quiet


def test_a_surprise_waits_until_the_robot_is_clear(room):
    world = make(room, start=Pose(1.0, 3.0, 0.0))
    surprise = world.crowd.add_surprise(1.1, 3.0, radius_m=0.3, appear_s=0.5)
    world.advance(1.0)
    assert not surprise.active and world.collisions == 0
    world.robot.command_setpoints([(2.5, 3.0, 0.0)], batch_id=1, replace=True)
    world.advance(8.0)
    assert surprise.active and world.collisions == 0


def test_random_mode_nasty_cases(room):
    # Inside the robot: a phantom the sensors report, never a collision.
    world = make(
        room,
        start=Pose(2.0, 2.0, 0.0),
        random_mode=RandomMode(
            probability=1.0,
            period_s=1.0,
            lifetime_s=2.5,
            inside_fraction=1.0,
            surround_fraction=0.0,
        ),
    )
    world.advance(1.05)
    sensed = world.sensed_obstacles()
    assert any(math.hypot(o.x_m - 2.0, o.y_m - 2.0) < 0.01 for o in sensed)
    assert world.collisions == 0
    world.advance(3.0)
    assert len(world.crowd.phantoms()) <= 3  # they expire after their lifetime
    # Surrounded: a ring of bodies the robot cannot leave without touching one.
    world = make(
        room,
        start=Pose(2.0, 2.0, 0.0),
        random_mode=RandomMode(
            probability=1.0,
            period_s=100.0,
            lifetime_s=50.0,
            inside_fraction=0.0,
            surround_fraction=1.0,
        ),
    )
    world.advance(100.05)
    ring = world.crowd.active()
    assert len(ring) == 6 and world.collisions == 0
    assert all(math.hypot(e.x_m - 2.0, e.y_m - 2.0) - e.radius_m > 0.19 for e in ring)
    world.robot.command_velocity(0.3, 0.0)
    world.advance(2.0)
    assert world.collisions == 1


def test_visitors_walk_stop_at_exhibits_and_never_into_the_robot(room):
    world = make(room, seed=5, visitors=8, start=Pose(1.0, 1.0, 0.0))
    start = [(e.x_m, e.y_m) for e in world.crowd.entities]
    dwelt = set()
    for _ in range(1200):
        world.advance(0.1)
        for e in world.crowd.entities:
            assert room.clearance(e.x_m, e.y_m) >= e.radius_m - 1e-6, "walked into the map"
            if world.time_s < e.dwell_until_s and e.target_is_exhibit:
                dwelt.add(e.id)
    moved = [
        math.hypot(e.x_m - x, e.y_m - y) > 0.5
        for e, (x, y) in zip(world.crowd.entities, start, strict=True)
    ]
    assert sum(moved) >= 6
    assert dwelt, "nobody stopped at the exhibit"
    assert world.collisions == 0  # the robot stood still: any contact would be theirs


def test_battery_drains_with_distance_and_charges_at_the_station(room):
    from guia_sim.battery import BatteryParams

    params = BatteryParams(
        initial_fraction=0.5,
        charger_x_m=1.0,
        charger_y_m=1.0,
        charge_per_s=0.01,
        drain_per_s=0.001,
        drain_per_m=0.01,
    )
    world = make(room, start=Pose(1.0, 1.0, 0.0), battery=params)
    world.advance(10.0)
    assert world.battery.charging and world.battery.fraction == pytest.approx(0.6)
    assert world.battery.charges == 1
    assert 10.0 < world.battery.voltage_v < 14.0
    # Away from the station: 15 s and the 3 m driven, exactly.
    far = BatteryParams(
        initial_fraction=0.5, charger_x_m=9.0, charger_y_m=5.0, drain_per_s=0.001, drain_per_m=0.01
    )
    world = make(room, start=Pose(1.0, 1.0, 0.0), battery=far)
    world.robot.command_setpoints([(4.0, 1.0, 0.0)], batch_id=1, replace=True)
    world.advance(15.0)
    assert not world.battery.charging and world.battery.charges == 0
    driven = world.robot.distance_m
    assert driven == pytest.approx(3.0, abs=0.05)
    assert world.battery.fraction == pytest.approx(0.5 - 15 * 0.001 - driven * 0.01, abs=1e-9)


def test_skipping_a_quiet_world_equals_stepping_it(room):
    stepped, skipped = make(room), make(room)
    for _ in range(500):
        stepped.step()
    skipped.skip_quiet(500)
    assert stepped.time_s == skipped.time_s == pytest.approx(5.0)
    assert stepped.battery.fraction == pytest.approx(skipped.battery.fraction, abs=1e-12)
    skipped.robot.command_velocity(0.1, 0.0)
    with pytest.raises(RuntimeError, match="something moves"):
        skipped.skip_quiet(1)


def test_set_pose_into_an_obstacle_is_refused(room):
    world = make(room, start=Pose(1.0, 1.0, 0.0), set_pose_moves_truth=True)
    with pytest.raises(ValueError, match="inside an obstacle"):
        world.set_pose(Pose(4.5, 3.0, 0.0))
    assert world.true_pose.x_m == 1.0 and world.odometry_pose.x_m == 1.0
    world.set_pose(Pose(2.0, 2.0, 1.0))
    assert (world.true_pose.x_m, world.odometry_pose.yaw_rad) == (2.0, 1.0)


def test_min_clearance_is_exact_passing_an_exhibit(room):
    # Along y = 4.2 the exhibit's top edge (y = 3.5) is the nearest thing: 0.7 - 0.19.
    world = make(room, start=Pose(1.0, 4.2, 0.0))
    world.robot.command_setpoints([(9.0, 4.2, 0.0)], batch_id=1, replace=True)
    world.advance(30.0)
    assert world.true_pose.x_m == pytest.approx(9.0, abs=0.06)
    assert world.min_clearance_m == pytest.approx(0.7 - 0.19, abs=1e-6)
    assert world.collisions == 0


def test_visitors_near_the_robot_step_aside_when_it_asks_to_pass(room):
    world = make(room, seed=3, visitors=8, start=Pose(2.0, 2.0, 0.0))
    x, y, r = world.robot.true_pose.x_m, world.robot.true_pose.y_m, world.params.robot.radius_m
    hear = world.params.visitor.hear_m

    def gaps() -> dict[int, float]:
        return {
            e.id: math.hypot(e.x_m - x, e.y_m - y) - e.radius_m - r for e in world.crowd.entities
        }

    for _ in range(600):  # until some stand within earshot
        world.advance(0.1)
        if sum(g <= hear for g in gaps().values()) >= 2:
            break
    before = gaps()
    near = {i for i, g in before.items() if g <= hear}
    assert len(near) >= 2, before
    assert world.crowd.make_way(world.time_s, (x, y, r)) == len(near)
    world.advance(4.0)
    after = gaps()
    assert all(after[i] > before[i] for i in near), (before, after)
    assert sum(after[i] - before[i] for i in near) / len(near) > 0.5, (before, after)
    assert world.collisions == 0


def test_no_sensed_disc_comes_nearer_the_robot_than_what_it_echoes():
    """The seed's planta3 pocket and gaps: every disc the low level reports keeps
    its near edge at least as far from the robot's centre as the nearest real
    obstacle is (the merge's 2 cm aside). Merging echoes by their enclosing
    circle once put a disc 1 cm from the rim with the table 20 cm away, and the
    local planner took it for a visitor and found the pocket closed."""
    repo = Path(__file__).resolve().parents[3]
    scene = StaticScene(load_map(repo / "maps" / "planta3" / "map.xml"))
    checked = 0
    for x in np.arange(0.25, 5.8, 0.15):
        for y in np.arange(0.22, 1.8, 0.06):
            clearance = scene.clearance(x, y)
            if clearance < 0.2:
                continue
            for yaw in (0.0, 0.4, 1.3):
                world = World(scene, WorldParams(start=Pose(x, y, yaw)))
                for o in world.sensed_obstacles():
                    near = math.hypot(o.x_m - x, o.y_m - y) - o.radius_m
                    assert near >= clearance - 0.02 - 1e-9, (x, y, yaw, o, clearance)
                checked += 1
    assert checked > 100
