from __future__ import annotations

import math

import numpy as np
import pytest
from guia_sim.sensors import Reading, SensorRing, SensorSpec, fuse_obstacles, sensor_ring

RNG = np.random.default_rng(0)


def ring(noise=0.0, beam=0.0, rays=1):
    specs = sensor_ring(
        ultrasonic_count=4,
        ultrasonic_range_m=2.0,
        ultrasonic_beam_rad=beam,
        infrared_count=4,
        infrared_range_m=0.5,
        infrared_beam_rad=0.0,
    )
    return SensorRing(specs, robot_radius_m=0.2, rays_per_beam=rays, noise_m=noise)


WALL = np.array([[1.5, -5.0, 1.5, 5.0]])  # a wall at x = 1.5


def test_ranges_are_measured_from_the_rim_and_limited():
    readings = ring().scan(0.0, 0.0, 0.0, WALL, np.zeros((0, 2)), np.zeros(0), RNG)
    front = readings[0]
    assert front.spec.kind == "ultrasonic" and front.hit
    assert front.range_m == pytest.approx(1.3)
    assert not readings[1].hit and readings[1].range_m == 2.0  # the left one sees nothing
    # Facing away (yaw pi): the back sensor sees the wall.
    readings = ring().scan(0.0, 0.0, math.pi, WALL, np.zeros((0, 2)), np.zeros(0), RNG)
    assert readings[2].hit and readings[2].range_m == pytest.approx(1.3)
    # Infrared at 45 deg: 1.3/cos(45) - from its rim mount, beyond 0.5 m: no hit.
    assert not readings[4].hit


def test_a_wide_beam_sees_what_a_narrow_one_misses():
    post = (np.array([[1.5, 0.4]]), np.array([0.1]))
    narrow = ring(beam=0.0).scan(0.0, 0.0, 0.0, np.zeros((0, 4)), *post, RNG)
    wide = ring(beam=0.6, rays=5).scan(0.0, 0.0, 0.0, np.zeros((0, 4)), *post, RNG)
    assert not narrow[0].hit
    assert wide[0].hit and wide[0].range_m < 1.5


def test_noise_spreads_readings_around_the_truth():
    noisy = ring(noise=0.02)
    rng = np.random.default_rng(1)
    values = [
        noisy.scan(0.0, 0.0, 0.0, WALL, np.zeros((0, 2)), np.zeros(0), rng)[0].range_m
        for _ in range(200)
    ]
    assert np.mean(values) == pytest.approx(1.3, abs=0.01)
    assert 0.01 < np.std(values) < 0.03


def test_fusion_places_hits_in_the_map_and_merges_an_echo_behind_another():
    spec = SensorSpec("ultrasonic", 0.0, 2.0, 0.3)
    behind = SensorSpec("infrared", 0.02, 2.0, 0.3)
    far = SensorSpec("ultrasonic", math.pi / 2, 2.0, 0.3)
    readings = [
        Reading(0, spec, 1.0, True),
        Reading(1, behind, 1.1, True),
        Reading(2, far, 1.5, True),
        Reading(3, far, 2.0, False),
    ]
    found = fuse_obstacles(readings, x_m=1.0, y_m=1.0, yaw_rad=0.0, robot_radius_m=0.2)
    assert len(found) == 2
    merged, left = found
    # Each hit: near edge at rim + range, radius the half cone.
    for bearing, rng in ((0.0, 1.0), (0.02, 1.1)):
        half = rng * math.tan(0.15)
        cx = 1.0 + (1.2 + rng - 1.0 + half) * math.cos(bearing)
        cy = 1.0 + (1.2 + rng - 1.0 + half) * math.sin(bearing)
        inside = math.hypot(cx - merged.x_m, cy - merged.y_m) + half
        assert inside <= merged.radius_m + 1e-9, "the merged disc lost a hit"
    near = math.hypot(merged.x_m - 1.0, merged.y_m - 1.0) - merged.radius_m
    assert near >= 1.2 - 0.02, "the union spread over space the beam saw free"
    left_half = 1.5 * math.tan(0.15)
    assert (left.x_m, left.y_m) == pytest.approx((1.0, 1.0 + 0.2 + 1.5 + left_half))
    assert left.radius_m == pytest.approx(left_half)


def test_echoes_side_by_side_stay_apart_rather_than_bulge_towards_the_robot():
    """Two echoes 0.2 rad apart at 1 m: their enclosing circle would come 14 cm
    nearer than either; they stay two discs, each with its near edge at the range."""
    a = SensorSpec("ultrasonic", 0.0, 2.0, 0.3)
    b = SensorSpec("ultrasonic", 0.2, 2.0, 0.3)
    found = fuse_obstacles(
        [Reading(0, a, 1.0, True), Reading(1, b, 1.0, True)],
        x_m=1.0,
        y_m=1.0,
        yaw_rad=0.0,
        robot_radius_m=0.2,
    )
    assert len(found) == 2
    for o in found:
        assert math.hypot(o.x_m - 1.0, o.y_m - 1.0) - o.radius_m == pytest.approx(1.2)


def test_a_robot_without_sensors_senses_nothing():
    empty = SensorRing([], robot_radius_m=0.2)
    assert empty.scan(0.0, 0.0, 0.0, WALL, np.zeros((0, 2)), np.zeros(0), RNG) == []
    assert empty.max_range_m == 0.0
