"""The simulated world: map, robot, crowd, battery, sensors and collision scoring.

Pure core, no transport: the mesh adapter (`adapter.py`) and the emulated
PIC both drive it the same way. Time advances only by fixed steps of
`dt_s`, every random draw comes from generators spawned from one seed, so
the same seed and the same commands at the same sim times give the same
trajectory.

    world = World(scene, WorldParams(seed=1))
    world.robot.command_setpoints([(2.0, 1.0, 0.3)], batch_id=1, replace=True)
    world.advance(5.0)
    world.true_pose, world.odometry_pose, world.scan(), world.sensed_obstacles()
    world.beacon_ranges()   # [(beacon id, range m)] in line of sight, with noise
    world.teleport(Pose(3.0, 1.0, 0.0))   # the kidnapped robot: truth jumps, odometry not
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .battery import Battery, BatteryParams
from .geometry import cast_rays_segments, point_segments_distance
from .robot import Pose, Robot, RobotParams
from .scene import StaticScene
from .sensors import Obstacle, Reading, SensorRing, fuse_obstacles, sensor_ring
from .visitors import Crowd, RandomMode, VisitorParams

BUMPER_NAMES = ("front", "left", "back", "right")


@dataclass(frozen=True)
class SensorParams:
    ultrasonic_count: int = 8
    ultrasonic_range_m: float = 2.0
    ultrasonic_beam_rad: float = 0.35
    infrared_count: int = 8
    infrared_range_m: float = 0.8
    infrared_beam_rad: float = 0.05
    rays_per_beam: int = 3
    noise_m: float = 0.0
    missed_echo_probability: float = 0.0
    # Glass cases reflect like any obstacle (the perfect world); else the rays go through.
    see_glass: bool = False


@dataclass(frozen=True)
class BeaconParams:
    """Range beacons (UWB-like) of the map: the range from the robot's centre to each
    one within `range_m` and in line of sight (walls and obstacles block it, glass
    and people do not), with Gaussian noise."""

    enabled: bool = True
    range_m: float = 15.0
    noise_m: float = 0.0


@dataclass(frozen=True)
class WorldParams:
    dt_s: float = 0.01
    seed: int = 1
    start: Pose = field(default_factory=lambda: Pose(1.0, 1.0, 0.0))
    robot: RobotParams = field(default_factory=RobotParams)
    battery: BatteryParams = field(default_factory=BatteryParams)
    sensors: SensorParams = field(default_factory=SensorParams)
    beacons: BeaconParams = field(default_factory=BeaconParams)
    visitors: int = 0
    visitor: VisitorParams = field(default_factory=VisitorParams)
    random_mode: RandomMode = field(default_factory=RandomMode)
    crowd_period_s: float = 0.05
    # Bumper shell travel: pressed while the robot is closer than this to something.
    bumper_travel_m: float = 0.01
    set_pose_moves_truth: bool = False


@dataclass(frozen=True)
class Collision:
    stamp_s: float
    x_m: float
    y_m: float
    what: str
    speed_m_s: float = 0.0  # the robot's speed just before
    yaw_rad: float = 0.0


class World:
    def __init__(self, scene: StaticScene, params: WorldParams) -> None:
        if not params.dt_s > 0:
            raise ValueError("dt_s must be > 0")
        self.scene = scene
        self.params = params
        streams = np.random.SeedSequence(params.seed).spawn(4)
        self._robot_rng, self._crowd_rng, self._sensor_rng, self._beacon_rng = (
            np.random.default_rng(s) for s in streams
        )
        self.robot = Robot(params.robot, params.start, self._robot_rng)
        self.battery = Battery(params.battery)
        self.crowd = Crowd(scene, self._crowd_rng)
        start = params.start
        radius = params.robot.radius_m
        if scene.clearance(start.x_m, start.y_m) < radius:
            raise ValueError(
                f"start pose ({start.x_m:.2f}, {start.y_m:.2f}) (--start-x-m, --start-y-m) "
                f"puts the robot (radius {radius} m) inside an obstacle or a wall"
            )
        self.crowd.add_visitors(params.visitors, params.visitor, (start.x_m, start.y_m, radius))
        self.crowd.set_random_mode(params.random_mode)
        s = params.sensors
        self.sensors = SensorRing(
            sensor_ring(
                ultrasonic_count=s.ultrasonic_count,
                ultrasonic_range_m=s.ultrasonic_range_m,
                ultrasonic_beam_rad=s.ultrasonic_beam_rad,
                infrared_count=s.infrared_count,
                infrared_range_m=s.infrared_range_m,
                infrared_beam_rad=s.infrared_beam_rad,
            ),
            robot_radius_m=radius,
            rays_per_beam=s.rays_per_beam,
            noise_m=s.noise_m,
            missed_echo_probability=s.missed_echo_probability,
        )
        self._ray_segments = scene.segments if s.see_glass else scene.sight_segments
        b = params.beacons
        if b.range_m <= 0 or b.noise_m < 0:
            raise ValueError("beacon range must be > 0 and beacon noise >= 0")
        self.beacons = scene.model.beacons if b.enabled else ()
        self._beacon_key: tuple | None = None
        self._beacon_ranges: list[tuple[str, float]] = []
        self.steps = 0
        self._crowd_every = max(1, round(params.crowd_period_s / params.dt_s))
        self._carry_s = 0.0
        self._bodies = self.crowd.bodies()
        self._bodies_version = self.crowd.version
        self.in_contact = False
        self.bumpers: tuple[bool, ...] = (False,) * len(BUMPER_NAMES)
        self.collisions = 0
        self.min_clearance_m = math.inf
        self._events: list[Collision] = []
        self._scan_key: tuple | None = None
        self._scan: list[Reading] = []
        self._clearance_key: tuple | None = None
        self._clearance_value: tuple[float, str, float] = (math.inf, "", 0.0)
        self._poly_anchor = (0.0, 0.0, -math.inf)
        self.battery_changed = False

    # ----- time -----------------------------------------------------------
    @property
    def time_s(self) -> float:
        return self.steps * self.params.dt_s

    def advance(self, duration_s: float) -> int:
        """Step as many fixed `dt_s` as fit in `duration_s` (remainders carry over)."""
        self._carry_s += duration_s
        count = int((self._carry_s + 1e-12) / self.params.dt_s)
        self._carry_s -= count * self.params.dt_s
        for _ in range(count):
            self.step()
        return count

    def skip_quiet(self, count: int) -> None:
        """`count` steps at once while `quiet` (only the clock and the battery change).

        Equal to `count` calls of `step` but for the rounding of the battery sum.
        """
        if not self.quiet:
            raise RuntimeError("skip_quiet while something moves")
        self.steps += count
        self._charge(count * self.params.dt_s, 0.0)

    def step(self) -> None:
        """One fixed step of `dt_s`."""
        dt = self.params.dt_s
        self.steps += 1
        robot = self.robot
        pose = robot.true_pose
        radius = self.params.robot.radius_m
        if self.steps % self._crowd_every == 0 and not self.crowd.quiet:
            self.crowd.step(self.time_s, dt * self._crowd_every, (pose.x_m, pose.y_m, radius))
        if not robot.moving:
            self._charge(dt, 0.0)
            if self.crowd.version != self._bodies_version:
                self._refresh_bodies()
                self._score_contact(*self._clearance(pose.x_m, pose.y_m))
            return
        before = robot.snapshot()
        speed = robot.linear_m_s
        before_true = before.true_pose
        distance_before = robot.distance_m
        robot.step(dt)
        if self.crowd.version != self._bodies_version:
            self._refresh_bodies()
        after = robot.true_pose
        clearance, what, angle = self._clearance(after.x_m, after.y_m)
        if clearance < 0:
            # The body would overlap: it stays where it was and the bumper cuts the motors.
            robot.restore(before)  # blocked wheels do not turn: no pulses, no odometry
            robot.halt()
            if not self.in_contact:
                self.collisions += 1
                self._events.append(
                    Collision(self.time_s, after.x_m, after.y_m, what, speed, after.yaw_rad)
                )
            self.in_contact = True
            self._set_bumpers(angle - before_true.yaw_rad)
            clearance = max(0.0, self._clearance(before_true.x_m, before_true.y_m)[0])
            self.min_clearance_m = min(self.min_clearance_m, clearance)
        else:
            self._score_contact(clearance, what, angle)
        self._charge(dt, robot.distance_m - distance_before)

    def _charge(self, dt: float, distance_m: float) -> None:
        pose = self.robot.true_pose
        if self.battery.step(dt, distance_m, pose.x_m, pose.y_m):
            self.battery_changed = True

    def _refresh_bodies(self) -> None:
        self._bodies = self.crowd.bodies()
        self._bodies_version = self.crowd.version

    def _score_contact(self, clearance: float, what: str, angle: float) -> None:
        self.min_clearance_m = min(self.min_clearance_m, max(0.0, clearance))
        if clearance < self.params.bumper_travel_m:
            if clearance < 0 and not self.in_contact:
                pose = self.robot.true_pose
                self.collisions += 1
                self._events.append(Collision(self.time_s, pose.x_m, pose.y_m, what))
                self.robot.halt()
            self.in_contact = self.in_contact or clearance < 0
            self._set_bumpers(angle - self.robot.true_pose.yaw_rad)
        else:
            self.in_contact = False
            if any(self.bumpers):
                self.bumpers = (False,) * len(BUMPER_NAMES)

    def _set_bumpers(self, bearing_rad: float) -> None:
        sector = round(bearing_rad / (math.pi / 2)) % len(BUMPER_NAMES)
        pressed = tuple(i == sector for i in range(len(BUMPER_NAMES)))
        self.bumpers = pressed

    def _clearance(self, x: float, y: float) -> tuple[float, str, float]:
        """Gap between the robot disc at (x, y) and the nearest thing, what it is, its bearing."""
        radius = self.params.robot.radius_m
        key = (x, y, self._bodies_version)
        if key == self._clearance_key:
            return self._clearance_value
        x0, y0, x1, y1 = self.scene.box
        walls = [(x - x0, math.pi), (x1 - x, 0.0), (y - y0, -math.pi / 2), (y1 - y, math.pi / 2)]
        gap, angle = min(walls)
        best = (gap - radius, "wall", angle)
        static = self._polygon_gap(x, y)
        if static - radius < best[0] and static - radius >= self.params.bumper_travel_m:
            best = (static - radius, "obstacle", 0.0)  # no contact: the bearing is not needed
        elif static - radius < best[0]:
            segs = self.scene.polygon_segments
            d = point_segments_distance(x, y, segs)
            k = int(d.argmin())
            sx, sy, ex, ey = segs[k]
            ux, uy = ex - sx, ey - sy
            t = max(0.0, min(1.0, ((x - sx) * ux + (y - sy) * uy) / max(ux * ux + uy * uy, 1e-12)))
            angle = math.atan2(sy + t * uy - y, sx + t * ux - x)
            best = (static - radius, "obstacle", angle)
        centers, radii = self._bodies
        if centers.shape[0]:
            gaps = np.hypot(centers[:, 0] - x, centers[:, 1] - y) - radii - radius
            k = int(gaps.argmin())
            if gaps[k] < best[0]:
                body = self._solid_entities()[k]
                best = (float(gaps[k]), body.kind, math.atan2(body.y_m - y, body.x_m - x))
        self._clearance_key, self._clearance_value = key, best
        return best

    def _polygon_gap(self, x: float, y: float) -> float:
        """Polygon clearance at (x, y), exact whenever it could matter.

        The body moves millimetres per step: from the last exact value at an
        anchor point, `gap - distance to the anchor` is a lower bound. While that
        bound is above both the bumper travel and the minimum clearance so far,
        the exact value changes nothing (no contact, no new minimum) and the
        bound is returned instead of searching every segment again.
        """
        ax, ay, anchor_gap = self._poly_anchor
        bound = anchor_gap - math.hypot(x - ax, y - ay)
        radius = self.params.robot.radius_m
        if bound - radius > max(self.params.bumper_travel_m, self.min_clearance_m):
            return bound
        gap = self.scene.polygon_clearance(x, y)
        self._poly_anchor = (x, y, gap)
        return gap

    def _solid_entities(self):
        return [e for e in self.crowd.entities if e.active and not e.phantom]

    # ----- readings -------------------------------------------------------
    @property
    def true_pose(self) -> Pose:
        return self.robot.true_pose

    @property
    def odometry_pose(self) -> Pose:
        return self.robot.odom_pose

    def scan(self) -> list[Reading]:
        """Range readings from the true pose; cached while nothing moved."""
        pose = self.robot.true_pose
        key = (pose.x_m, pose.y_m, pose.yaw_rad, self._bodies_version)
        if key != self._scan_key:
            centers, radii = self._bodies
            self._scan = self.sensors.scan(
                pose.x_m,
                pose.y_m,
                pose.yaw_rad,
                self._ray_segments,
                centers,
                radii,
                self._sensor_rng,
            )
            self._scan_key = key
        return self._scan

    @property
    def scan_version(self) -> tuple | None:
        """Changes whenever `scan()` would give new readings."""
        pose = self.robot.true_pose
        return (pose.x_m, pose.y_m, pose.yaw_rad, self._bodies_version)

    def sensed_obstacles(self) -> list[Obstacle]:
        """What the low-level layer reports, placed with the odometry pose (its belief).

        Phantoms (the seed's obstacle appearing inside the robot) come through as well.
        """
        odom = self.robot.odom_pose
        true = self.robot.true_pose
        found = fuse_obstacles(
            self.scan(),
            x_m=odom.x_m,
            y_m=odom.y_m,
            yaw_rad=odom.yaw_rad,
            robot_radius_m=self.params.robot.radius_m,
        )
        reach = self.sensors.max_range_m + self.params.robot.radius_m
        cos_d = math.cos(odom.yaw_rad - true.yaw_rad)
        sin_d = math.sin(odom.yaw_rad - true.yaw_rad)
        for ghost in self.crowd.phantoms():
            dx, dy = ghost.x_m - true.x_m, ghost.y_m - true.y_m
            if math.hypot(dx, dy) > reach:
                continue
            found.append(
                Obstacle(
                    odom.x_m + cos_d * dx - sin_d * dy,
                    odom.y_m + sin_d * dx + cos_d * dy,
                    ghost.radius_m,
                )
            )
        return found

    def beacon_ranges(self) -> list[tuple[str, float]]:
        """(id, range m) of each beacon in line of sight and range of the robot's centre,
        with noise; the same readings while the robot stands still."""
        if not self.beacons:
            return []
        pose = self.robot.true_pose
        key = (pose.x_m, pose.y_m)
        if key == self._beacon_key:
            return self._beacon_ranges
        b = self.params.beacons
        here = np.array([pose.x_m, pose.y_m])
        places = np.array([(beacon.x_m, beacon.y_m) for beacon in self.beacons])
        offsets = places - here
        dist = np.hypot(offsets[:, 0], offsets[:, 1])
        dirs = offsets / np.maximum(dist, 1e-12)[:, None]
        # The free box is convex and the robot inside it: a wall never stands between
        # them (a beacon on a wall, in the wall band, is on the far side of its face).
        blocked = cast_rays_segments(
            np.repeat(here[None, :], len(self.beacons), axis=0),
            dirs,
            self.scene.opaque_polygon_segments,
        )
        noise = self._beacon_rng.normal(0.0, b.noise_m, len(self.beacons)) if b.noise_m else None
        ranges = []
        for i, beacon in enumerate(self.beacons):
            if dist[i] > b.range_m or blocked[i] < dist[i] - 1e-9:
                continue
            value = float(dist[i]) + (float(noise[i]) if noise is not None else 0.0)
            ranges.append((beacon.beacon_id, max(0.0, value)))
        self._beacon_key, self._beacon_ranges = key, ranges
        return ranges

    def teleport(self, pose: Pose) -> None:
        """Carry the robot to `pose` (map frame): the true pose jumps, the odometry does
        not notice. ValueError (nothing changes) outside the map or inside an obstacle."""
        model = self.scene.model
        if not (0.0 <= pose.x_m <= model.width_m and 0.0 <= pose.y_m <= model.height_m):
            raise ValueError(
                f"pose ({pose.x_m:.2f}, {pose.y_m:.2f}) is outside the map "
                f"(0..{model.width_m:g} x 0..{model.height_m:g} m)"
            )
        if self._clearance(pose.x_m, pose.y_m)[0] < 0:
            raise ValueError(
                f"pose ({pose.x_m:.2f}, {pose.y_m:.2f}) puts the robot (radius "
                f"{self.params.robot.radius_m} m) inside an obstacle or a wall"
            )
        self.robot.teleport(pose)
        self.in_contact = False
        self._clearance_key = None
        self._poly_anchor = (0.0, 0.0, -math.inf)
        if any(self.bumpers):
            self.bumpers = (False,) * len(BUMPER_NAMES)

    def set_pose(self, pose: Pose) -> None:
        """The operator's pose: odometry always, the body too when `set_pose_moves_truth`.

        Placing the body inside an obstacle is refused (ValueError), nothing changes.
        """
        if self.params.set_pose_moves_truth:
            gap = self._clearance(pose.x_m, pose.y_m)[0]
            if gap < 0:
                raise ValueError(
                    f"pose ({pose.x_m:.2f}, {pose.y_m:.2f}) puts the robot inside an obstacle"
                )
        self.robot.set_pose(pose, move_truth=self.params.set_pose_moves_truth)
        self.in_contact = False
        self._clearance_key = None
        self._poly_anchor = (0.0, 0.0, -math.inf)

    def drain_collisions(self) -> list[Collision]:
        events, self._events = self._events, []
        return events

    @property
    def quiet(self) -> bool:
        """Nothing moves and nothing will change by itself."""
        return not self.robot.moving and self.crowd.quiet
