"""The ring of range sensors and the low-level fusion into sensed obstacles.

Each sensor sits on the robot's rim at a bearing, looks outwards and has a
beam cone: it is cast as `rays_per_beam` rays across the cone and reports
the nearest hit (an ultrasonic echo comes from the closest thing in its
cone). Ranges are measured from the rim; Gaussian noise is added to hits.

`fuse_obstacles` turns hits into obstacles as the low-level layer gives
them: a position and an extent (the cone's half width at that range, the
disc's near edge at the measured range), hits close together merged into
one (up to `max_merged_radius_m`, so a wall stays a row of small obstacles,
and only when the union comes no nearer the robot than its nearest part
does, by `max_merge_bulge_m`: a disc never spreads over space a beam saw
free), all within each sensor's range of the rim.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from guia_wire.ring import RingConfig

from .geometry import cast_rays_circles, cast_rays_segments


@dataclass(frozen=True)
class SensorSpec:
    kind: str  # "ultrasonic" or "infrared"
    bearing_rad: float
    max_range_m: float
    beam_width_rad: float


@dataclass(frozen=True)
class Reading:
    index: int
    spec: SensorSpec
    range_m: float
    hit: bool


@dataclass(frozen=True)
class Obstacle:
    x_m: float
    y_m: float
    radius_m: float


def sensor_ring(
    *,
    ultrasonic_count: int,
    ultrasonic_range_m: float,
    ultrasonic_beam_rad: float,
    infrared_count: int,
    infrared_range_m: float,
    infrared_beam_rad: float,
) -> list[SensorSpec]:
    """The ring as the PIC and the host know it (`guia_wire.ring`, one layout for both):
    evenly spaced ultrasonic sensors from the front, infrared ones offset by half a step."""
    ring = RingConfig(
        ultrasonic_count=ultrasonic_count,
        ultrasonic_range_m=ultrasonic_range_m,
        ultrasonic_beam_rad=ultrasonic_beam_rad,
        infrared_count=infrared_count,
        infrared_range_m=infrared_range_m,
        infrared_beam_rad=infrared_beam_rad,
    )
    return [
        SensorSpec(s.kind, s.bearing_rad, s.max_range_m, s.beam_width_rad) for s in ring.sensors()
    ]


class SensorRing:
    """Precomputed ray fan for a list of sensors on a robot of `robot_radius_m`."""

    def __init__(
        self,
        specs: list[SensorSpec],
        *,
        robot_radius_m: float,
        rays_per_beam: int = 3,
        noise_m: float = 0.0,
        missed_echo_probability: float = 0.0,
    ) -> None:
        if not 0.0 <= missed_echo_probability <= 1.0:
            raise ValueError(f"missed_echo_probability {missed_echo_probability} is not in [0, 1]")
        if noise_m < 0:
            raise ValueError(f"range noise {noise_m} must be >= 0")
        self.specs = specs
        self.robot_radius_m = robot_radius_m
        self.noise_m = noise_m
        self.missed_echo_probability = missed_echo_probability
        rays = max(1, rays_per_beam)
        offsets = np.linspace(-0.5, 0.5, rays) if rays > 1 else np.zeros(1)
        self._sensor_of_ray = np.repeat(np.arange(len(specs)), rays)
        self._bearings = np.array([s.bearing_rad for s in specs], dtype=float)
        fans = [s.bearing_rad + offsets * s.beam_width_rad for s in specs]
        self._ray_angles = np.concatenate(fans) if fans else np.zeros(0)
        self._max_ranges = np.array([s.max_range_m for s in specs], dtype=float)
        self._rays = rays

    @property
    def max_range_m(self) -> float:
        return float(self._max_ranges.max()) if len(self.specs) else 0.0

    def scan(
        self,
        x_m: float,
        y_m: float,
        yaw_rad: float,
        segments: np.ndarray,
        centers: np.ndarray,
        radii: np.ndarray,
        rng: np.random.Generator,
    ) -> list[Reading]:
        """Readings of every sensor from the true pose against segments and circles.

        Each hit gets Gaussian noise, and with `missed_echo_probability` none at
        all (no echo came back: the reading says nothing within range).
        """
        if not self.specs:
            return []
        sensor_angles = self._bearings + yaw_rad
        mounts = np.column_stack(
            (
                x_m + self.robot_radius_m * np.cos(sensor_angles),
                y_m + self.robot_radius_m * np.sin(sensor_angles),
            )
        )
        origins = np.repeat(mounts, self._rays, axis=0)
        angles = self._ray_angles + yaw_rad
        dirs = np.column_stack((np.cos(angles), np.sin(angles)))
        dist = cast_rays_segments(origins, dirs, segments)
        if centers.shape[0]:
            dist = np.minimum(dist, cast_rays_circles(origins, dirs, centers, radii))
        per_sensor = dist.reshape(len(self.specs), self._rays).min(axis=1)
        if self.noise_m > 0:
            per_sensor = per_sensor + rng.normal(0.0, self.noise_m, len(self.specs))
        missed = np.zeros(len(self.specs), dtype=bool)
        if self.missed_echo_probability > 0:
            missed = rng.random(len(self.specs)) < self.missed_echo_probability
        readings = []
        for i, spec in enumerate(self.specs):
            value = float(per_sensor[i])
            hit = value <= spec.max_range_m and not missed[i]
            readings.append(Reading(i, spec, max(0.0, value) if hit else spec.max_range_m, hit))
        return readings


def fuse_obstacles(
    readings: list[Reading],
    *,
    x_m: float,
    y_m: float,
    yaw_rad: float,
    robot_radius_m: float,
    min_radius_m: float = 0.05,
    merge_gap_m: float = 0.10,
    max_merged_radius_m: float = 0.50,
    max_merge_bulge_m: float = 0.02,
) -> list[Obstacle]:
    """Hits as obstacles (on the beam axis, near edge at the range, radius the cone's half width)."""
    found: list[Obstacle] = []
    for reading in readings:
        if not reading.hit:
            continue
        angle = yaw_rad + reading.spec.bearing_rad
        half_width = reading.range_m * math.tan(reading.spec.beam_width_rad / 2)
        radius = max(min_radius_m, half_width)
        # The echo says nothing is nearer than the range: the disc's near edge is
        # there, and it spreads behind, never over the free space in front.
        reach = robot_radius_m + reading.range_m + radius
        found.append(Obstacle(x_m + reach * math.cos(angle), y_m + reach * math.sin(angle), radius))

    # A union must not come nearer the robot than its nearest part: the smallest
    # circle holding two echoes side by side bulges towards the robot by about
    # half their distance, over space the beams saw free (three echoes of a
    # table 20 cm away merged into a disc 1 cm from the rim).
    def near_edge(o: Obstacle) -> float:
        return math.hypot(o.x_m - x_m, o.y_m - y_m) - o.radius_m

    merged: list[Obstacle] = []
    for obstacle in found:
        for k, other in enumerate(merged):
            gap = math.hypot(obstacle.x_m - other.x_m, obstacle.y_m - other.y_m)
            if gap > obstacle.radius_m + other.radius_m + merge_gap_m:
                continue
            union = _enclosing(other, obstacle)
            nearest = min(near_edge(other), near_edge(obstacle))
            if (
                union.radius_m <= max_merged_radius_m
                and near_edge(union) >= nearest - max_merge_bulge_m
            ):
                merged[k] = union
                break
        else:
            merged.append(obstacle)
    return merged


def _enclosing(a: Obstacle, b: Obstacle) -> Obstacle:
    """The smallest circle holding circles a and b."""
    d = math.hypot(b.x_m - a.x_m, b.y_m - a.y_m)
    if d + b.radius_m <= a.radius_m:
        return a
    if d + a.radius_m <= b.radius_m:
        return b
    radius = (d + a.radius_m + b.radius_m) / 2
    t = (radius - a.radius_m) / d
    return Obstacle(a.x_m + (b.x_m - a.x_m) * t, a.y_m + (b.y_m - a.y_m) * t, radius)
