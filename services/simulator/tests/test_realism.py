"""The realistic robot: odometry errors (random and systematic), range sensors that
miss echoes and do not see glass, beacons, the kidnapped robot, and the perfect world."""

from __future__ import annotations

import argparse
import math

import numpy as np
import pytest
from guia_sim.config import add_sim_args, world_params
from guia_sim.geometry import wrap_angle
from guia_sim.mapfile import MapError, parse_map
from guia_sim.robot import Pose, Robot, RobotParams
from guia_sim.scene import StaticScene
from guia_sim.world import BeaconParams, SensorParams, World, WorldParams

DT = 0.01

# 10 m x 6 m, 10 cm walls: a glass case at x 4..5 (y 2.5..3.5), a wall panel at
# x 7..7.2 (y 0.1..4), and three beacons: one behind the panel, one behind the case,
# one in the open.
GLASS_XML = """<mapa id="glass" ancho="1000" alto="600" pxcm="1" pared="10">
  <objetivos>
    <objetivo id="V1" vidrio="Si">
      <punto x="400" y="250"/> <punto x="500" y="250"/>
      <punto x="500" y="350"/> <punto x="400" y="350"/>
    </objetivo>
  </objetivos>
  <obstaculos>
    <obstaculo vidrio="false">
      <punto x="700" y="10"/> <punto x="720" y="10"/>
      <punto x="720" y="400"/> <punto x="700" y="400"/>
    </obstaculo>
  </obstaculos>
  <balizas>
    <baliza id="behind_panel" x="950" y="200"/>
    <baliza id="behind_case" x="600" y="300"/>
    <baliza id="open" x="200" y="550"/>
  </balizas>
</mapa>
"""


@pytest.fixture
def glass() -> StaticScene:
    return StaticScene(parse_map(GLASS_XML, "glass.xml"))


def drive(robot: Robot, seconds: float) -> tuple[float, float]:
    """Step `robot`; the unwrapped yaw change of the truth and of the odometry."""
    turned_true = turned_odom = 0.0
    for _ in range(round(seconds / DT)):
        t0, o0 = robot.true_pose.yaw_rad, robot.odom_pose.yaw_rad
        robot.step(DT)
        turned_true += wrap_angle(robot.true_pose.yaw_rad - t0)
        turned_odom += wrap_angle(robot.odom_pose.yaw_rad - o0)
    return turned_true, turned_odom


def square(robot: Robot, side: float, ccw: bool) -> None:
    s = 1.0 if ccw else -1.0
    corners = [(side, 0.0), (side, s * side), (0.0, s * side), (0.0, 0.0)]
    robot.command_setpoints([(x, y, 0.0) for x, y in corners], batch_id=1, replace=True)


@pytest.mark.parametrize("ccw", [True, False])
def test_a_square_by_odometry_ends_rotated_the_way_the_wheels_say(ccw):
    """UMBmark: with the right wheel 0.4 % bigger and the wheel base 1 % longer, a
    square the odometry closes is not closed in truth, and differently each way."""
    e_d, e_b = 0.004, 0.01
    params = RobotParams(wheel_diameter_ratio_error=e_d, wheelbase_error=e_b)
    robot = Robot(params, Pose(0.0, 0.0, 0.0))
    square(robot, 2.0, ccw)
    turned_true, turned_odom = drive(robot, 60.0)
    assert robot.progress().idle and robot.progress().next_index == 4
    o = robot.odom_pose
    assert math.hypot(o.x_m, o.y_m) < 0.06, "the odometry closes the square"
    # Three corners turned (it ends facing along the last side).
    assert turned_odom == pytest.approx(1.5 * math.pi if ccw else -1.5 * math.pi, abs=0.1)
    # The right wheel runs long by 2 e_d / (2 + e_d) of the mean: a left turn of that
    # much per metre over the wheel base; the longer base shortens every turn.
    path = robot.distance_m
    expected = (turned_odom + 2 * e_d / (2 + e_d) * path / params.wheel_base_m) / (1 + e_b)
    assert turned_true == pytest.approx(expected, abs=2e-3)
    # The end rotation (truth minus odometry, counter-clockwise positive).
    rotation = turned_true - turned_odom
    if ccw:  # the straight legs' left curve, less the short left turns: ~ +3 deg
        assert 0.035 < rotation < 0.07
    else:  # the straight legs' left curve, plus the short right turns: ~ +8.3 deg
        assert 0.125 < rotation < 0.165
    t = robot.true_pose
    assert math.hypot(t.x_m - o.x_m, t.y_m - o.y_m) > 0.03, "the truth closed it"


def test_no_error_no_drift():
    robot = Robot(RobotParams(), Pose(0.0, 0.0, 0.0))
    square(robot, 2.0, ccw=False)
    drive(robot, 60.0)
    t, o = robot.true_pose, robot.odom_pose
    assert math.hypot(t.x_m - o.x_m, t.y_m - o.y_m) < 1e-3  # encoder quantisation only
    assert abs(wrap_angle(t.yaw_rad - o.yaw_rad)) < 1e-3


def test_wheel_slip_spreads_the_heading_as_the_square_root_of_the_distance():
    """Each wheel's error has std sigma sqrt(d): after 4 m straight the heading error
    has std sigma sqrt(2 d) / b over seeds, and no mean."""
    sigma, metres = 0.01, 4.0
    params = RobotParams(odometry_noise_m_per_sqrt_m=sigma)
    errors = []
    for seed in range(40):
        robot = Robot(params, Pose(0.0, 0.0, 0.0), np.random.default_rng(seed))
        robot.command_setpoints([(metres, 0.0, 0.0)], batch_id=1, replace=True)
        drive(robot, 12.0)
        errors.append(wrap_angle(robot.true_pose.yaw_rad - robot.odom_pose.yaw_rad))
    expected = sigma * math.sqrt(2 * metres) / params.wheel_base_m  # 0.088 rad
    assert float(np.std(errors)) == pytest.approx(expected, rel=0.3)
    assert abs(float(np.mean(errors))) < 2.5 * expected / math.sqrt(len(errors))


def parse(*flags: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    add_sim_args(parser)
    return parser.parse_args(["--map=m.xml", *flags])


def test_defaults_are_realistic_and_perfect_zeroes_them_all():
    real = world_params(parse())
    r, s, b = real.robot, real.sensors, real.beacons
    assert (r.odometry_noise_m_per_sqrt_m, r.wheel_diameter_ratio_error, r.wheelbase_error) == (
        0.01,
        0.004,
        0.01,
    )
    assert (s.noise_m, s.missed_echo_probability, s.see_glass) == (0.02, 0.05, False)
    assert (b.enabled, b.range_m, b.noise_m) == (True, 15.0, 0.15)
    for flags in (["--perfect"], ["--perfect=true", "--range-noise-m=0.5"]):
        ideal = world_params(parse(*flags))
        r, s, b = ideal.robot, ideal.sensors, ideal.beacons
        assert r.odometry_noise_m_per_sqrt_m == r.wheel_diameter_ratio_error == 0.0
        assert r.wheelbase_error == s.noise_m == s.missed_echo_probability == b.noise_m == 0.0
        assert s.see_glass
    assert not world_params(parse("--perfect=false")).sensors.see_glass
    assert not world_params(parse("--no-beacons")).beacons.enabled


def test_glass_is_a_body_but_the_ring_does_not_see_it(glass):
    # Facing the glass case (x 4..5) from x = 3.0: the front sensor would hit at 0.81 m.
    world = World(glass, WorldParams(start=Pose(3.0, 3.0, 0.0)))
    front = world.scan()[0]
    assert front.spec.bearing_rad == 0.0 and not front.hit
    assert not [o for o in world.sensed_obstacles() if 3.8 < o.x_m < 5.2]
    # A perfect world sees it.
    seeing = World(
        glass, WorldParams(start=Pose(3.0, 3.0, 0.0), sensors=SensorParams(see_glass=True))
    )
    assert seeing.scan()[0].hit
    assert seeing.scan()[0].range_m == pytest.approx(1.0 - 0.19, abs=1e-6)
    # Driving on, the robot runs into it: one collision, the body stays out.
    for _ in range(10):
        world.robot.command_velocity(0.3, 0.0)
        world.advance(0.5)
    assert world.collisions == 1 and world.drain_collisions()[0].what == "obstacle"
    assert world.true_pose.x_m <= 4.0 - 0.19 + 1e-6
    # The opaque panel behind is seen through the glass... from x = 5.5 it is 1.5 m away.
    world = World(glass, WorldParams(start=Pose(5.5, 3.0, 0.0)))
    assert world.scan()[0].hit and world.scan()[0].range_m == pytest.approx(1.5 - 0.19)


def test_missed_echoes_come_at_their_rate(room):
    # Facing the exhibit from 0.5 m: the front ultrasonic always should hit.
    world = World(
        room,
        WorldParams(start=Pose(3.0, 3.0, 0.0), sensors=SensorParams(missed_echo_probability=0.05)),
    )
    should, missed = 0, 0
    for k in range(2000):
        world.teleport(Pose(3.0, 3.0 + 1e-6 * (k % 2), 0.0))  # a new pose: a new cast
        for reading in world.scan():
            if reading.spec.kind == "ultrasonic" and reading.spec.bearing_rad == 0.0:
                should += 1
                missed += not reading.hit
    assert should == 2000
    assert missed / should == pytest.approx(0.05, abs=0.015)


def test_range_noise_has_its_std(room):
    world = World(room, WorldParams(start=Pose(3.0, 3.0, 0.0), sensors=SensorParams(noise_m=0.02)))
    ranges = []
    for k in range(500):
        world.teleport(Pose(3.0, 3.0 + 1e-6 * (k % 2), 0.0))
        ranges.append(world.scan()[0].range_m)
    assert float(np.mean(ranges)) == pytest.approx(1.0 - 0.19, abs=0.005)
    assert float(np.std(ranges)) == pytest.approx(0.02, rel=0.2)


def test_beacons_in_line_of_sight_and_range(glass):
    world = World(glass, WorldParams(start=Pose(3.0, 3.0, 0.0)))
    got = dict(world.beacon_ranges())
    # The panel hides its beacon; the glass case does not; the open one is 2.55 m away.
    assert set(got) == {"behind_case", "open"}
    assert got["behind_case"] == pytest.approx(3.0, abs=1e-9)
    assert got["open"] == pytest.approx(math.hypot(1.0, 2.5), abs=1e-9)
    assert world.beacon_ranges() is world.beacon_ranges(), "still: the same reading"
    near = World(glass, WorldParams(start=Pose(3.0, 3.0, 0.0), beacons=BeaconParams(range_m=2.9)))
    assert [i for i, _ in near.beacon_ranges()] == ["open"]
    off = World(glass, WorldParams(start=Pose(3.0, 3.0, 0.0), beacons=BeaconParams(enabled=False)))
    assert off.beacon_ranges() == []
    noisy = World(glass, WorldParams(start=Pose(3.0, 3.0, 0.0), beacons=BeaconParams(noise_m=0.15)))
    errors = []
    for k in range(400):
        noisy.teleport(Pose(3.0, 3.0 + 1e-6 * (k % 2), 0.0))
        errors.append(dict(noisy.beacon_ranges())["behind_case"] - 3.0)
    assert float(np.std(errors)) == pytest.approx(0.15, rel=0.2)


def test_teleport_moves_the_truth_not_the_odometry(glass):
    world = World(glass, WorldParams(start=Pose(1.0, 1.0, 0.0)))
    world.teleport(Pose(2.0, 4.0, 1.0))
    assert (world.true_pose.x_m, world.true_pose.y_m, world.true_pose.yaw_rad) == (2.0, 4.0, 1.0)
    assert (world.odometry_pose.x_m, world.odometry_pose.y_m) == (1.0, 1.0)
    with pytest.raises(ValueError, match="inside an obstacle"):
        world.teleport(Pose(4.5, 3.0, 0.0))  # the glass case is a body
    with pytest.raises(ValueError, match="inside an obstacle or a wall"):
        world.teleport(Pose(0.2, 3.0, 0.0))  # in the wall band
    with pytest.raises(ValueError, match="outside the map"):
        world.teleport(Pose(12.0, 3.0, 0.0))
    assert world.true_pose.x_m == 2.0
    # It drives on from where it is, by an odometry that knows nothing of the jump.
    world.robot.command_velocity(0.2, 0.0)
    world.advance(1.0)
    assert world.true_pose.y_m > 4.0 and world.odometry_pose.y_m == pytest.approx(1.0, abs=1e-3)


@pytest.mark.parametrize(
    ("attrs", "message"),
    [
        ('vidrio="maybe"', "'vidrio'='maybe' is not a boolean"),
    ],
)
def test_bad_glass_flag_is_refused(attrs, message):
    xml = GLASS_XML.replace('vidrio="false"', attrs)
    with pytest.raises(MapError, match=message):
        parse_map(xml, "g.xml")


def test_glass_flag_and_beacons_are_read():
    model = parse_map(GLASS_XML, "g.xml")
    assert [p.glass for p in model.polygons] == [True, False]
    assert [(b.beacon_id, b.x_m, b.y_m) for b in model.beacons] == [
        ("behind_panel", 9.5, 2.0),
        ("behind_case", 6.0, 3.0),
        ("open", 2.0, 5.5),
    ]
    for bad, message in (
        ('<baliza x="1" y="1"/>', "without an 'id'"),
        ('<baliza id="open" x="1" y="1"/>', "given twice"),
        ('<baliza id="z" x="a" y="1"/>', "is not a number"),
        ("<punto x='1' y='1'/>", "unexpected <punto> in <balizas>"),
    ):
        xml = GLASS_XML.replace("</balizas>", bad + "</balizas>")
        with pytest.raises(MapError, match=message):
            parse_map(xml, "g.xml")
