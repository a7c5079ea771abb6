"""The collision monitor in the simulated base (services/safety): between the robot
controller's desired velocity and the motion, on the robot's own range ring.

The monitor sees exactly the readings published on `sensors/range` (noise,
missed echoes, unseen glass and all), when they are published, placed with
the odometry pose they were taken at, and the bumpers; it decides at every
physics step on the current odometry pose (`Robot.velocity_guard`). Its
state goes out on `safety/monitor`, a stop as a `safety_stop` incident.
"""

from __future__ import annotations

from guia_mesh import Node
from guia_safety.monitor import CollisionMonitor, MonitorParams, RangeReading
from guia_safety_mesh import MonitorPublisher

from .robot import Pose
from .sensors import Reading
from .truth import Truth
from .world import World

ERR_SAFETY_STOP = 830


class SimMonitor:
    def __init__(
        self,
        node: Node,
        world: World,
        truth: Truth,
        params: MonitorParams | None,
        *,
        state_period_s: float = 1.0,
    ) -> None:
        self.world = world
        self.monitor = CollisionMonitor(params) if params is not None else None

        def incident(kind: str, detail: str, severity: int, code: int) -> None:
            pose = world.true_pose
            truth.incident(kind, detail, where=(pose.x_m, pose.y_m), severity=severity, code=code)

        self.publisher = MonitorPublisher(
            node, params, incident=incident, code=ERR_SAFETY_STOP, state_period_s=state_period_s
        )
        if self.monitor is not None:
            world.robot.velocity_guard = self._guard

    def scan(self, readings: list[Reading], odom: Pose, stamp_s: float) -> None:
        """The scan just published on `sensors/range`, with its odometry pose."""
        if self.monitor is None:
            return
        self.monitor.observe(
            [
                RangeReading(r.index, r.spec.bearing_rad, r.range_m, r.hit, r.spec.beam_width_rad)
                for r in readings
            ],
            pose=(odom.x_m, odom.y_m, odom.yaw_rad),
            stamp_s=stamp_s,
        )

    def reset(self) -> None:
        """The odometry was reset: the readings kept in its old frame are gone."""
        if self.monitor is not None:
            self.monitor.reset()

    def heartbeat(self) -> None:
        self.publisher.update(self.publisher.last, self.world.time_s, force=True)

    def _guard(self, linear_m_s: float, angular_rad_s: float) -> tuple[float, float]:
        assert self.monitor is not None
        world = self.world
        odom = world.odometry_pose
        self.monitor.bumpers(world.bumpers)
        decision = self.monitor.limit(
            linear_m_s, angular_rad_s, pose=(odom.x_m, odom.y_m, odom.yaw_rad), stamp_s=world.time_s
        )
        self.publisher.update(decision, world.time_s)
        return decision.linear_m_s, decision.angular_rad_s
