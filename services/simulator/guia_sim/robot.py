"""Differential-drive base: commands, limits, wheel encoders and odometry.

The base behaves as the real low-level layer would: it follows setpoints,
velocity or teleop commands with speed and acceleration limits, driving on
its own odometry (the only pose the PIC knows). The true pose moves with the
true wheels; the odometry integrates the encoder counts with the nominal
geometry, so the reported pose drifts from the true one as a real base's
does: the wheels slip (random, growing with the square root of the distance)
and they are not the ones the odometry assumes (the systematic errors
UMBmark measures: the right wheel's diameter `wheel_diameter_ratio_error`
bigger than the left's, the true wheel base `wheelbase_error` longer than
nominal). A straight line in the odometry curves left in truth; a turn in the
odometry is short in truth.

Commands (last kind wins): `command_setpoints` queues points (replace
drops the queue), `command_velocity` holds a body velocity for
`velocity_timeout_s`, `command_teleop` holds a move for `teleop_timeout_s`,
`stop` halts and clears everything.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum

import numpy as np

from .geometry import wrap_angle


@dataclass(frozen=True)
class RobotParams:
    """Geometry and limits of the base (SI units)."""

    radius_m: float = 0.19
    wheel_base_m: float = 0.32
    wheel_radius_m: float = 0.05
    encoder_pulses_per_rev: int = 500
    gear_ratio: float = 50.0
    max_speed_m_s: float = 0.5
    max_accel_m_s2: float = 0.5
    # A stop (a stop command, a lease run out, a commander gone) brakes this hard.
    stop_decel_m_s2: float = 1.5
    max_angular_speed_rad_s: float = 1.5
    max_angular_accel_rad_s2: float = 3.0
    setpoint_tolerance_m: float = 0.05
    setpoint_pass_m: float = 0.15
    turn_in_place_rad: float = 0.8
    lookahead_m: float = 0.25
    heading_gain: float = 3.0
    teleop_speed_m_s: float = 0.3
    teleop_turn_rad_s: float = 0.8
    teleop_timeout_s: float = 0.5
    velocity_timeout_s: float = 1.0
    # Wheel slip: std of each wheel's error after 1 m of travel (metres per sqrt(metre)).
    odometry_noise_m_per_sqrt_m: float = 0.0
    # The true wheels against the nominal ones the odometry assumes (UMBmark's E_d and
    # E_b): right diameter / left diameter - 1 (their mean is nominal), and the true
    # wheel base / nominal - 1.
    wheel_diameter_ratio_error: float = 0.0
    wheelbase_error: float = 0.0

    def validate(self) -> None:
        for name in (
            "radius_m",
            "wheel_base_m",
            "wheel_radius_m",
            "gear_ratio",
            "max_speed_m_s",
            "max_accel_m_s2",
            "stop_decel_m_s2",
            "max_angular_speed_rad_s",
            "max_angular_accel_rad_s2",
            "setpoint_tolerance_m",
        ):
            if not getattr(self, name) > 0:
                raise ValueError(f"robot parameter {name} must be > 0, got {getattr(self, name)}")
        if self.encoder_pulses_per_rev < 1:
            raise ValueError("robot parameter encoder_pulses_per_rev must be >= 1")
        if self.odometry_noise_m_per_sqrt_m < 0:
            raise ValueError("robot parameter odometry_noise_m_per_sqrt_m must be >= 0")
        for name in ("wheel_diameter_ratio_error", "wheelbase_error"):
            if not -0.5 < getattr(self, name) < 0.5:
                raise ValueError(f"robot parameter {name} must be within (-0.5, 0.5)")

    def true_wheel_scales(self) -> tuple[float, float]:
        """True travel per nominal travel of the left and right wheels (mean 1)."""
        e = self.wheel_diameter_ratio_error
        return 2.0 / (2.0 + e), 2.0 * (1.0 + e) / (2.0 + e)


# A setpoint where the path turns more than this is reached, not passed early.
PASS_TURN_RAD = 0.5


class Mode(Enum):
    IDLE = "idle"
    SETPOINTS = "setpoints"
    VELOCITY = "velocity"
    TELEOP = "teleop"


# (linear sign, angular sign) of each teleop move. Back-left reverses with the
# rear swinging to the robot's left, as a car does: the heading turns clockwise.
TELEOP_MOVES: dict[str, tuple[float, float]] = {
    "stop": (0.0, 0.0),
    "forward": (1.0, 0.0),
    "back": (-1.0, 0.0),
    "forward_left": (1.0, 1.0),
    "forward_right": (1.0, -1.0),
    "back_left": (-1.0, -1.0),
    "back_right": (-1.0, 1.0),
    "spin_left": (0.0, 1.0),
    "spin_right": (0.0, -1.0),
}


@dataclass
class QueuedSetpoint:
    batch_id: int
    index: int
    x_m: float
    y_m: float
    max_speed_m_s: float


@dataclass(frozen=True)
class Progress:
    batch_id: int
    next_index: int
    remaining: int
    idle: bool


@dataclass(frozen=True)
class Snapshot:
    """What a step changes in the body and its sensing, to undo a blocked step."""

    true_pose: Pose
    odom_pose: Pose
    distance_m: float
    encoder_ticks: tuple[int, int]
    tick_residue: tuple[float, float]


@dataclass
class Pose:
    x_m: float
    y_m: float
    yaw_rad: float


class Robot:
    """One differential-drive base. Time advances only through `step(dt_s)`."""

    def __init__(
        self, params: RobotParams, pose: Pose, rng: np.random.Generator | None = None
    ) -> None:
        params.validate()
        self.params = params
        self.true_pose = Pose(pose.x_m, pose.y_m, pose.yaw_rad)
        self.odom_pose = Pose(pose.x_m, pose.y_m, pose.yaw_rad)
        self.linear_m_s = 0.0
        self.angular_rad_s = 0.0
        self.mode = Mode.IDLE
        self.braking = False  # stopped: decelerating at stop_decel_m_s2 until at rest
        self.queue: deque[QueuedSetpoint] = deque()
        self._hold_v = 0.0
        self._hold_w = 0.0
        self._hold_until_s = 0.0
        self._time_s = 0.0
        self._rng = rng if rng is not None else np.random.default_rng(0)
        self._ticks_per_m = (
            params.encoder_pulses_per_rev
            * params.gear_ratio
            / (2 * math.pi * params.wheel_radius_m)
        )
        self.encoder_ticks = [0, 0]  # left, right, cumulative
        self._tick_residue = [0.0, 0.0]
        self._true_scales = params.true_wheel_scales()
        self._true_wheel_base_m = params.wheel_base_m * (1.0 + params.wheelbase_error)
        self.distance_m = 0.0
        self.last_batch_id = 0
        self.last_next_index = 0
        self._segment_start = (pose.x_m, pose.y_m)
        # (v, w) the controller wants -> (v, w) the motors get: the collision monitor
        # (guia_sim.safety) or the firmware's bumpers; None: straight to the motors.
        self.velocity_guard: Callable[[float, float], tuple[float, float]] | None = None

    # ----- commands -------------------------------------------------------
    def command_setpoints(
        self,
        points: list[tuple[float, float, float]],
        *,
        batch_id: int,
        replace: bool,
    ) -> None:
        """Queue (x_m, y_m, max_speed_m_s) setpoints; max speed <= 0 means the base's max."""
        if replace or self.mode is not Mode.SETPOINTS:
            self.queue.clear()
        if not self.queue:
            self._segment_start = (self.odom_pose.x_m, self.odom_pose.y_m)
        for index, (x, y, speed) in enumerate(points):
            self.queue.append(QueuedSetpoint(batch_id, index, x, y, speed))
        self.last_batch_id = batch_id
        self.last_next_index = 0
        self.mode = Mode.SETPOINTS if self.queue else Mode.IDLE

    def command_velocity(self, linear_m_s: float, angular_rad_s: float) -> None:
        """Hold a body velocity (clamped to the limits) for `velocity_timeout_s`."""
        p = self.params
        self.queue.clear()
        self._hold_v = max(-p.max_speed_m_s, min(p.max_speed_m_s, linear_m_s))
        self._hold_w = max(
            -p.max_angular_speed_rad_s, min(p.max_angular_speed_rad_s, angular_rad_s)
        )
        timeout = p.velocity_timeout_s
        self._hold_until_s = self._time_s + timeout if timeout > 0 else math.inf
        self.mode = Mode.VELOCITY

    def command_teleop(self, move: str, speed_fraction: float = 1.0) -> None:
        """One of `TELEOP_MOVES`, kept for `teleop_timeout_s`."""
        if move not in TELEOP_MOVES:
            raise ValueError(f"unknown teleop move {move!r}")
        if move == "stop":
            self.stop()
            return
        p = self.params
        fraction = speed_fraction if 0 < speed_fraction <= 1 else 1.0
        lin, ang = TELEOP_MOVES[move]
        self.queue.clear()
        self._hold_v = lin * p.teleop_speed_m_s * fraction
        self._hold_w = ang * p.teleop_turn_rad_s * fraction
        self._hold_until_s = self._time_s + p.teleop_timeout_s
        self.mode = Mode.TELEOP

    def stop(self) -> None:
        """Stop now (braking at `stop_decel_m_s2`) and clear the queue."""
        self.queue.clear()
        self._hold_v = self._hold_w = 0.0
        self.mode = Mode.IDLE
        self.braking = True

    def teleport(self, pose: Pose) -> None:
        """Carry the body to `pose` (the kidnapped robot): the odometry does not notice."""
        self.true_pose = Pose(pose.x_m, pose.y_m, pose.yaw_rad)

    def set_pose(self, pose: Pose, *, move_truth: bool) -> None:
        """Set the odometry pose (the operator's correction); optionally teleport the body."""
        self.odom_pose = Pose(pose.x_m, pose.y_m, pose.yaw_rad)
        if move_truth:
            self.true_pose = Pose(pose.x_m, pose.y_m, pose.yaw_rad)
            self.linear_m_s = self.angular_rad_s = 0.0

    def halt(self) -> None:
        """Bumper hit: motors off at once and the queue cleared."""
        self.stop()
        self.linear_m_s = self.angular_rad_s = 0.0

    def snapshot(self) -> Snapshot:
        t, o = self.true_pose, self.odom_pose
        return Snapshot(
            Pose(t.x_m, t.y_m, t.yaw_rad),
            Pose(o.x_m, o.y_m, o.yaw_rad),
            self.distance_m,
            (self.encoder_ticks[0], self.encoder_ticks[1]),
            (self._tick_residue[0], self._tick_residue[1]),
        )

    def restore(self, snap: Snapshot) -> None:
        """Undo the motion since `snap` (the commands and speeds are left as they are)."""
        self.true_pose, self.odom_pose = snap.true_pose, snap.odom_pose
        self.distance_m = snap.distance_m
        self.encoder_ticks = list(snap.encoder_ticks)
        self._tick_residue = list(snap.tick_residue)

    # ----- state ----------------------------------------------------------
    @property
    def moving(self) -> bool:
        return self.mode is not Mode.IDLE or self.linear_m_s != 0.0 or self.angular_rad_s != 0.0

    def progress(self) -> Progress:
        if self.queue:
            head = self.queue[0]
            return Progress(head.batch_id, head.index, len(self.queue), False)
        return Progress(self.last_batch_id, self.last_next_index, 0, not self.moving)

    # ----- dynamics -------------------------------------------------------
    def desired_velocity(self) -> tuple[float, float]:
        """What the controller wants now, before acceleration limits."""
        if self.mode in (Mode.VELOCITY, Mode.TELEOP):
            if self._time_s >= self._hold_until_s:
                self.stop()
                return 0.0, 0.0
            return self._hold_v, self._hold_w
        if self.mode is Mode.SETPOINTS:
            return self._follow_setpoints()
        return 0.0, 0.0

    def _turn_at_head(self) -> float | None:
        """How sharply the path turns at the head setpoint (None at the end of the queue)."""
        if len(self.queue) < 2:
            return None
        head, nxt = self.queue[0], self.queue[1]
        sx, sy = self._segment_start
        if math.hypot(head.x_m - sx, head.y_m - sy) < 1e-9:
            return 0.0
        return wrap_angle(
            math.atan2(nxt.y_m - head.y_m, nxt.x_m - head.x_m)
            - math.atan2(head.y_m - sy, head.x_m - sx)
        )

    def _follow_setpoints(self) -> tuple[float, float]:
        """Pure pursuit along the polyline of setpoints, braking for corners and the end.

        A setpoint is passed within `setpoint_pass_m` where the path goes on almost
        straight; at a corner sharper than `PASS_TURN_RAD` and at the end, the base
        goes within `setpoint_tolerance_m`: cutting a corner would take it toward
        the obstacle the path turns around.
        """
        p = self.params
        pose = self.odom_pose
        while self.queue:
            head = self.queue[0]
            dist = math.hypot(head.x_m - pose.x_m, head.y_m - pose.y_m)
            turn = self._turn_at_head()
            gentle = turn is not None and abs(turn) < PASS_TURN_RAD
            if dist > (p.setpoint_pass_m if gentle else p.setpoint_tolerance_m):
                break
            self.queue.popleft()
            self._segment_start = (head.x_m, head.y_m)
            self.last_batch_id = head.batch_id
            self.last_next_index = head.index + 1
        if not self.queue:
            self.mode = Mode.IDLE
            return 0.0, 0.0
        head = self.queue[0]
        dist = math.hypot(head.x_m - pose.x_m, head.y_m - pose.y_m)
        cx, cy = self._carrot(pose, head)
        heading_error = wrap_angle(math.atan2(cy - pose.y_m, cx - pose.x_m) - pose.yaw_rad)
        w = max(
            -p.max_angular_speed_rad_s,
            min(p.max_angular_speed_rad_s, p.heading_gain * heading_error),
        )
        if abs(heading_error) > p.turn_in_place_rad:
            return 0.0, w
        v_limit = head.max_speed_m_s if head.max_speed_m_s > 0 else p.max_speed_m_s
        v_limit = min(v_limit, p.max_speed_m_s)
        # Speed allowed at the head: 0 at the end of the queue and before a turn it
        # must make in place, lower the sharper the corner (v^2 = v0^2 + 2 a d).
        turn = self._turn_at_head()
        v_at_head = 0.0
        if turn is not None and abs(turn) <= p.turn_in_place_rad:
            v_at_head = v_limit * math.cos(turn)
        # Done on entering the tolerance, then it stops: aim the stop at half of it.
        braking = dist - (p.setpoint_tolerance_m / 2 if v_at_head == 0.0 else 0.0)
        v = min(
            v_limit, math.sqrt(v_at_head * v_at_head + 2 * p.max_accel_m_s2 * max(0.0, braking))
        )
        # Slow down while still turning toward the path, so the turn does not swing it wide.
        return v * (1.0 - abs(heading_error) / p.turn_in_place_rad), w

    def _carrot(self, pose: Pose, head: QueuedSetpoint) -> tuple[float, float]:
        """The point `lookahead_m` ahead of the robot's projection on the current segment."""
        sx, sy = self._segment_start
        ex, ey = head.x_m - sx, head.y_m - sy
        length = math.hypot(ex, ey)
        if length < 1e-9:
            return head.x_m, head.y_m
        along = ((pose.x_m - sx) * ex + (pose.y_m - sy) * ey) / length
        reach = max(0.0, along) + self.params.lookahead_m
        if reach >= length:
            return head.x_m, head.y_m
        return sx + ex * reach / length, sy + ey * reach / length

    def step(self, dt_s: float) -> None:
        """Advance `dt_s`: controller, limits, wheels, true pose and odometry."""
        self._time_s += dt_s
        p = self.params
        v_des, w_des = self.desired_velocity()
        capped = False
        if self.velocity_guard is not None:
            # The safety layer between the controller and the motors (the collision monitor):
            # a speed it cuts is cut with the stop's braking.
            v_want = v_des
            v_des, w_des = self.velocity_guard(v_des, w_des)
            capped = abs(v_des) < abs(v_want) - 1e-9
        v_des, w_des = self._within_wheel_limit(v_des, w_des)
        # One step straight toward the target, as long as both limits allow: the new
        # (v, w) lies between two states within the wheel limit, so it is within too.
        dv, dw = v_des - self.linear_m_s, w_des - self.angular_rad_s
        stopping = self.braking and self.mode is Mode.IDLE
        braking = stopping or capped and abs(v_des) < abs(self.linear_m_s)
        accel = max(p.stop_decel_m_s2, p.max_accel_m_s2) if braking else p.max_accel_m_s2
        fraction = 1.0
        if abs(dv) > accel * dt_s:
            fraction = accel * dt_s / abs(dv)
        if abs(dw) > p.max_angular_accel_rad_s2 * dt_s:
            fraction = min(fraction, p.max_angular_accel_rad_s2 * dt_s / abs(dw))
        v = self.linear_m_s + fraction * dv
        w = self.angular_rad_s + fraction * dw
        if abs(v) < 1e-9 and abs(w) < 1e-9 and v_des == 0.0 and w_des == 0.0:
            v = w = 0.0
        if v == 0.0 and w == 0.0 or not stopping:
            self.braking = False
        # The motor controller turns the wheels for (v, w) on the nominal geometry.
        half_base = p.wheel_base_m / 2
        left, right = v - w * half_base, v + w * half_base
        self.linear_m_s, self.angular_rad_s = v, w
        if v == 0.0 and w == 0.0:
            return
        d_left, d_right = left * dt_s, right * dt_s  # nominal travel: the wheels' turns
        scale_left, scale_right = self._true_scales
        self.distance_m += abs(v) * dt_s
        self.true_pose = _integrate(
            self.true_pose, d_left * scale_left, d_right * scale_right, self._true_wheel_base_m
        )
        m_left, m_right = self._measure(d_left, d_right)
        self.odom_pose = _integrate(self.odom_pose, m_left, m_right, p.wheel_base_m)

    def _within_wheel_limit(self, v: float, w: float) -> tuple[float, float]:
        """Scale (v, w) together so that neither wheel exceeds the speed limit."""
        p = self.params
        peak = abs(v) + abs(w) * p.wheel_base_m / 2
        if peak > p.max_speed_m_s:
            scale = p.max_speed_m_s / peak
            return v * scale, w * scale
        return v, w

    def _measure(self, d_left: float, d_right: float) -> tuple[float, float]:
        """Wheel travel as the quantised encoders count it, slip noise included."""
        p = self.params
        measured = [d_left, d_right]
        if p.odometry_noise_m_per_sqrt_m > 0:
            sigma = p.odometry_noise_m_per_sqrt_m
            noise = self._rng.standard_normal(2)
            measured[0] += sigma * math.sqrt(abs(d_left)) * noise[0]
            measured[1] += sigma * math.sqrt(abs(d_right)) * noise[1]
        out = []
        for wheel in (0, 1):
            exact = measured[wheel] * self._ticks_per_m + self._tick_residue[wheel]
            ticks = math.floor(exact)
            self._tick_residue[wheel] = exact - ticks
            self.encoder_ticks[wheel] += ticks
            out.append(ticks / self._ticks_per_m)
        return out[0], out[1]


def _integrate(pose: Pose, d_left: float, d_right: float, wheel_base_m: float) -> Pose:
    """Midpoint dead reckoning of one step of wheel travel."""
    ds = (d_left + d_right) / 2
    dyaw = (d_right - d_left) / wheel_base_m
    mid = pose.yaw_rad + dyaw / 2
    return Pose(
        pose.x_m + ds * math.cos(mid),
        pose.y_m + ds * math.sin(mid),
        wrap_angle(pose.yaw_rad + dyaw),
    )
