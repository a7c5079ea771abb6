"""Frames: what the base reports in its odometry frame, put on the map.

The bases work in their own frame `odom` (setpoints, sensed obstacles, range
scans); the localizer publishes, on `localizer/pose`, the map pose and the
odometry pose of the same instant. Their quotient is the map-from-odom
transform: ``map_from_odom = pose * inverse(odom)``. A service that shows or
uses odometry-frame things keeps the latest one (`MapFromOdom.update`) and
applies it; before the first `localizer/pose` it has none (`None`).

Plain arithmetic on (x, y, yaw) tuples; the message is only read in `update`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Rigid:
    """A planar rigid transform (or pose): rotate by `yaw`, then move by (x, y)."""

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0

    def compose(self, other: Rigid) -> Rigid:
        """self * other: `other` expressed in the frame `self` maps from."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return Rigid(
            self.x + c * other.x - s * other.y,
            self.y + s * other.x + c * other.y,
            _wrap(self.yaw + other.yaw),
        )

    def inverse(self) -> Rigid:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return Rigid(-(c * self.x + s * self.y), s * self.x - c * self.y, _wrap(-self.yaw))

    def apply(self, x: float, y: float) -> tuple[float, float]:
        """A point of the source frame in the target frame."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return self.x + c * x - s * y, self.y + s * x + c * y


def _wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


class MapFromOdom:
    """The latest map-from-odom transform, from `localizer.v1.LocalizedPose`s."""

    def __init__(self) -> None:
        self.transform: Rigid | None = None

    def update(self, localized: Any) -> Rigid | None:
        """Takes a LocalizedPose; one without both poses leaves the transform as it was."""
        if localized.HasField("pose") and localized.HasField("odom"):
            p, o = localized.pose, localized.odom
            self.transform = Rigid(p.x_m, p.y_m, p.yaw_rad).compose(
                Rigid(o.x_m, o.y_m, o.yaw_rad).inverse()
            )
        return self.transform

    def point(self, x: float, y: float) -> tuple[float, float] | None:
        """An odometry-frame point on the map, or None before the first pose."""
        return None if self.transform is None else self.transform.apply(x, y)
