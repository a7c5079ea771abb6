"""The collision monitor in the PIC bridge (services/safety), right before the line.

It reads the raw ring that comes up the serial line (RANGES, with the
odometry pose of each scan) and the odometry, never the map or the planners,
and gives the PIC a SPEED_LIMIT (proto/SERIAL.md): how fast it may drive
forward and backward whatever it follows. The firmware applies it between
its own controller and the motors, so the cap holds between two frames and
through anything the PIC queued. Sent on every change (and again every
`REFRESH_S`: a power-cycled PIC forgets it); before the first scan, and when
scans stop coming for the monitor's `scan_timeout_s`, the limit is 0 both
ways. Its state goes out on `safety/monitor`, a stop as a `safety_stop`
incident. What the robot is told to do (to say whether it is being held) the
monitor hears on the same command keys as the bridge.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable

from guia.base.v1.base_pb2 import SetpointBatch, StopCommand, TeleopCommand, VelocityCommand
from guia.nav.v1.nav_pb2 import Preempt
from guia_mesh import EVENT, Node, keys
from guia_safety.monitor import CollisionMonitor, MonitorParams, RangeReading
from guia_safety_mesh import MonitorPublisher
from guia_wire import protocol as p
from guia_wire.ring import RingSensor

ERR_SAFETY_STOP = 705
REFRESH_S = 0.5
STEP_M_S = 0.02  # a limit this much different from the one the PIC has is sent
TURN_IN_PLACE_RAD = 0.8  # the firmware's follower turns in place beyond this
FORWARD_MOVES = {2, 4, 5}  # base.v1.TeleopMove forward, forward_left, forward_right
BACK_MOVES = {3, 6, 7}


class BridgeMonitor:
    def __init__(
        self,
        node: Node,
        send: Callable[[p.Payload, str], None],
        params: MonitorParams | None,
        *,
        ring: list[RingSensor],
        clock: Callable[[], float],
        max_speed_m_s: float = 0.5,
        state_period_s: float = 1.0,
    ) -> None:
        self.node = node
        self.monitor = CollisionMonitor(params) if params is not None else None
        self._send = send
        self.ring = ring
        self.clock = clock
        self.max_speed_m_s = max_speed_m_s
        self.publisher = MonitorPublisher(
            node,
            params,
            incident=lambda kind, detail, severity, code: node.incident(
                kind, detail, severity=severity, code=code
            ),
            code=ERR_SAFETY_STOP,
            state_period_s=state_period_s,
        )
        self._lock = threading.Lock()
        self._pose: tuple[float, float, float] | None = None
        self._sent: tuple[float | None, float | None] | None = None
        self._sent_s = -math.inf
        self.limits_sent = 0
        # What the base is told to do: the setpoints of the batches, or a velocity.
        self._points: dict[int, list[tuple[float, float, float]]] = {}
        self._head: tuple[int, int] | None = None
        self._velocity = 0.0
        if self.monitor is None:
            return
        node.subscribe(keys.BASE_SETPOINTS, SetpointBatch, self._on_setpoints, qos=EVENT)
        node.subscribe(keys.BASE_VELOCITY, VelocityCommand, self._on_velocity, qos=EVENT)
        node.subscribe(keys.BASE_TELEOP, TeleopCommand, self._on_teleop, qos=EVENT)
        node.subscribe(keys.BASE_STOP, StopCommand, lambda _m: self._halt(), qos=EVENT)
        node.subscribe(keys.BRAIN_PREEMPT, Preempt, lambda _m: self._halt(), qos=EVENT)

    # ----- what the base is told ------------------------------------------
    def _on_setpoints(self, batch: SetpointBatch) -> None:
        with self._lock:
            if batch.replace:
                self._points.clear()
                self._head = (batch.batch_id, 0)
            elif self._head is None:
                self._head = (batch.batch_id, 0)
            self._points[batch.batch_id] = [
                (s.point.x_m, s.point.y_m, s.max_speed_m_s) for s in batch.setpoints
            ]
            self._velocity = 0.0

    def _on_velocity(self, cmd: VelocityCommand) -> None:
        with self._lock:
            self._points.clear()
            self._head = None
            self._velocity = cmd.linear_m_s

    def _on_teleop(self, cmd: TeleopCommand) -> None:
        with self._lock:
            self._points.clear()
            self._head = None
            sign = 1.0 if cmd.move in FORWARD_MOVES else -1.0 if cmd.move in BACK_MOVES else 0.0
            self._velocity = sign * (cmd.speed_fraction or 1.0) * self.max_speed_m_s

    def _halt(self) -> None:
        with self._lock:
            self._points.clear()
            self._head = None
            self._velocity = 0.0

    def _commanded(self, pose: tuple[float, float, float]) -> float:
        """The speed the PIC is after now: a velocity's, or toward its head setpoint."""
        if self._head is None:
            return self._velocity
        batch_id, index = self._head
        points = self._points.get(batch_id, [])
        if index >= len(points):
            return 0.0
        x, y, speed = points[index]
        bearing = math.atan2(y - pose[1], x - pose[0]) - pose[2]
        bearing = math.atan2(math.sin(bearing), math.cos(bearing))
        if abs(bearing) > TURN_IN_PLACE_RAD:
            return 0.0  # turning in place first
        return speed if speed > 0 else self.max_speed_m_s

    # ----- the line -------------------------------------------------------
    def ranges(self, scan: p.RangeScan) -> None:
        """A RANGES scan as the bridge assembled it (the sensors that came)."""
        if self.monitor is None:
            return
        readings = []
        for index, value in scan.ranges_m.items():
            if index >= len(self.ring):
                continue
            s = self.ring[index]
            reach = s.max_range_m if value is None else value
            readings.append(
                RangeReading(index, s.bearing_rad, reach, value is not None, s.beam_width_rad)
            )
        with self._lock:
            self.monitor.observe(
                readings, pose=(scan.x_m, scan.y_m, scan.yaw_rad), stamp_s=self.clock()
            )
        self._decide()

    def telemetry(self, msg: p.Payload) -> None:
        """Odometry and progress: where the robot is, how far along its plan."""
        if self.monitor is None:
            return
        if isinstance(msg, p.Odometry):
            with self._lock:
                self._pose = (msg.x_m, msg.y_m, msg.yaw_rad)
            self._decide()
        elif isinstance(msg, p.Progress):
            with self._lock:
                if msg.idle and msg.remaining == 0:
                    self._head = None
                    self._points.clear()
                    self._velocity = 0.0
                elif msg.batch_id in self._points:
                    self._head = (msg.batch_id, msg.next_index)

    def _decide(self) -> None:
        assert self.monitor is not None
        now = self.clock()
        with self._lock:
            pose = self._pose
            if pose is None:
                return
            commanded = self._commanded(pose)
            decision = self.monitor.limit(commanded, 0.0, pose=pose, stamp_s=now)
        fwd = None if math.isinf(decision.forward.speed_m_s) else decision.forward.speed_m_s
        rev = None if math.isinf(decision.reverse.speed_m_s) else decision.reverse.speed_m_s
        if self._changed((fwd, rev)) or now - self._sent_s >= REFRESH_S:
            self._sent, self._sent_s = (fwd, rev), now
            self.limits_sent += 1
            self._send(p.SpeedLimit(fwd, rev), "speed_limit")
        self.publisher.update(decision, self.node.clock.now())

    def _changed(self, limit: tuple[float | None, float | None]) -> bool:
        if self._sent is None:
            return True
        for new, old in zip(limit, self._sent, strict=True):
            if (new is None) != (old is None):
                return True
            if new is not None and old is not None:
                if abs(new - old) >= STEP_M_S or (new == 0.0) != (old == 0.0):
                    return True
        return False
