"""Domain types <-> protobuf messages, validated once at the boundary."""

from __future__ import annotations

import math

from guia.base.v1 import base_pb2
from guia.common.v1 import common_pb2
from guia.sim.v1 import sim_pb2

from .robot import Pose, Progress
from .sensors import Obstacle, Reading
from .visitors import Entity

TELEOP_NAMES = {
    base_pb2.TELEOP_MOVE_STOP: "stop",
    base_pb2.TELEOP_MOVE_FORWARD: "forward",
    base_pb2.TELEOP_MOVE_BACK: "back",
    base_pb2.TELEOP_MOVE_FORWARD_LEFT: "forward_left",
    base_pb2.TELEOP_MOVE_FORWARD_RIGHT: "forward_right",
    base_pb2.TELEOP_MOVE_BACK_LEFT: "back_left",
    base_pb2.TELEOP_MOVE_BACK_RIGHT: "back_right",
    base_pb2.TELEOP_MOVE_SPIN_LEFT: "spin_left",
    base_pb2.TELEOP_MOVE_SPIN_RIGHT: "spin_right",
}
SENSOR_KINDS = {
    "ultrasonic": base_pb2.SENSOR_KIND_ULTRASONIC,
    "infrared": base_pb2.SENSOR_KIND_INFRARED,
}
# The base works in its own odometry frame: setpoints and base/set_pose come in
# "odom" (empty: the same). A map-frame pose is for the localizer, and says so.
ODOM = "odom"
ACCEPTED_FRAMES = ("", ODOM)


class BadCommand(ValueError):
    """A command that is not acted on; the message says which field is wrong."""


def _finite(value: float, field: str) -> float:
    if not math.isfinite(value):
        raise BadCommand(f"{field} is not finite ({value})")
    return value


def setpoints_from_proto(batch: base_pb2.SetpointBatch) -> list[tuple[float, float, float]]:
    if batch.frame not in ACCEPTED_FRAMES:
        raise BadCommand(
            f"SetpointBatch.frame {batch.frame!r}: expected 'odom' (the base's odometry frame)"
        )
    points = []
    for i, sp in enumerate(batch.setpoints):
        if not sp.HasField("point"):
            raise BadCommand(f"SetpointBatch.setpoints[{i}].point is missing")
        points.append(
            (
                _finite(sp.point.x_m, f"setpoints[{i}].point.x_m"),
                _finite(sp.point.y_m, f"setpoints[{i}].point.y_m"),
                _finite(sp.max_speed_m_s, f"setpoints[{i}].max_speed_m_s"),
            )
        )
    return points


def velocity_from_proto(cmd: base_pb2.VelocityCommand) -> tuple[float, float]:
    return (
        _finite(cmd.linear_m_s, "VelocityCommand.linear_m_s"),
        _finite(cmd.angular_rad_s, "VelocityCommand.angular_rad_s"),
    )


def teleop_from_proto(cmd: base_pb2.TeleopCommand) -> tuple[str, float]:
    name = TELEOP_NAMES.get(cmd.move)
    if name is None:
        raise BadCommand(f"TeleopCommand.move {cmd.move} is not a move (UNSPECIFIED or unknown)")
    fraction = _finite(cmd.speed_fraction, "TeleopCommand.speed_fraction")
    if fraction < 0 or fraction > 1:
        raise BadCommand(f"TeleopCommand.speed_fraction {fraction} is outside [0, 1]")
    return name, fraction if fraction > 0 else 1.0


def pose_from_proto(msg: common_pb2.Pose2D, frames: tuple[str, ...] = ACCEPTED_FRAMES) -> Pose:
    """A pose in one of `frames` (the odometry's by default; the map's for a teleport)."""
    if msg.frame not in frames:
        wanted = " or ".join(repr(f) for f in frames if f)
        raise BadCommand(f"Pose2D.frame {msg.frame!r}: expected {wanted}")
    return Pose(
        _finite(msg.x_m, "Pose2D.x_m"),
        _finite(msg.y_m, "Pose2D.y_m"),
        _finite(msg.yaw_rad, "Pose2D.yaw_rad"),
    )


def pose_to_proto(pose: Pose, stamp_s: float, frame: str = ODOM) -> common_pb2.Pose2D:
    """The odometry pose (frame "odom"), or with `frame="map"` the true one."""
    return common_pb2.Pose2D(
        x_m=pose.x_m, y_m=pose.y_m, yaw_rad=pose.yaw_rad, stamp_s=stamp_s, frame=frame
    )


def scan_to_proto(readings: list[Reading], pose: Pose, stamp_s: float) -> base_pb2.RangeScan:
    """The readings with the odometry pose they were taken at."""
    msg = base_pb2.RangeScan(pose=pose_to_proto(pose, stamp_s), stamp_s=stamp_s)
    for r in readings:
        msg.readings.add(
            sensor_index=r.index,
            kind=SENSOR_KINDS[r.spec.kind],
            range_m=r.range_m,
            max_range_m=r.spec.max_range_m,
            bearing_rad=r.spec.bearing_rad,
            beam_width_rad=r.spec.beam_width_rad,
            hit=r.hit,
        )
    return msg


def obstacles_to_proto(
    obstacles: list[Obstacle], pose: Pose, range_m: float, stamp_s: float
) -> base_pb2.SensedObstacles:
    msg = base_pb2.SensedObstacles(
        robot_pose=pose_to_proto(pose, stamp_s),
        sensor_range_m=range_m,
        stamp_s=stamp_s,
        frame=ODOM,
    )
    for o in obstacles:
        msg.obstacles.add(center=common_pb2.Point2(x_m=o.x_m, y_m=o.y_m), radius_m=o.radius_m)
    return msg


def beacons_to_proto(
    ranges: list[tuple[str, float]], odom: Pose, stamp_s: float
) -> base_pb2.BeaconRanges:
    msg = base_pb2.BeaconRanges(odom=pose_to_proto(odom, stamp_s), stamp_s=stamp_s)
    for beacon_id, range_m in ranges:
        msg.ranges.add(id=beacon_id, range_m=range_m)
    return msg


def progress_to_proto(p: Progress, stamp_s: float) -> base_pb2.SetpointProgress:
    return base_pb2.SetpointProgress(
        batch_id=p.batch_id,
        next_index=p.next_index,
        remaining=p.remaining,
        idle=p.idle,
        stamp_s=stamp_s,
    )


def world_to_proto(entities: list[Entity], stamp_s: float) -> sim_pb2.World:
    msg = sim_pb2.World(stamp_s=stamp_s)
    for e in entities:
        msg.visitors.add(
            id=e.id,
            position=common_pb2.Point2(x_m=e.x_m, y_m=e.y_m),
            radius_m=e.radius_m,
            kind=e.kind,
        )
    return msg
