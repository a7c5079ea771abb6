"""The PIC bridge on the mesh: the simulator's keys, served over the serial line.

Commands in (`base/*`, `brain/preempt`) become protocol frames; telemetry frames
become `base/odom`, `base/progress`, `base/battery`, `base/bumpers`,
`sensors/obstacles` and `sensors/range`, so the manifest swaps this for the
simulator and nothing else changes. Line trouble and lost commands become
`incidents`. Everything the PIC reports, and the setpoints and poses it is
sent, is in its odometry frame ("odom").
"""

from __future__ import annotations

import math
import queue
import threading
import time
from collections.abc import Callable

from guia.base.v1.base_pb2 import (
    SENSOR_KIND_INFRARED,
    SENSOR_KIND_ULTRASONIC,
    TELEOP_MOVE_STOP,
    TELEOP_MOVE_UNSPECIFIED,
    Battery,
    Bumpers,
    Lease,
    RangeScan,
    SensedObstacles,
    SetpointBatch,
    SetpointProgress,
    StopCommand,
    TeleopCommand,
    VelocityCommand,
)
from guia.common.v1.common_pb2 import SEVERITY_ERROR, SEVERITY_INFO, Pose2D
from guia.nav.v1.nav_pb2 import Preempt
from guia_mesh import EVENT, STREAM, Node, keys
from guia_safety.lease import Commanders, Settle
from guia_safety.lease import Lease as SetpointLease
from guia_safety.monitor import MonitorParams
from guia_wire import protocol as p
from guia_wire.ring import INFRARED, RingSensor

from .plan import SetpointPlan, setpoint_frames
from .safety import BridgeMonitor
from .serial_port import LinkCallbacks, LinkConfig, PicLink
from .watchdog import MotionWatchdog

ERR_LINK_LOST = 701
ERR_UNPLUGGED = 702
ERR_COMMAND_LOST = 703
ERR_BAD_COMMAND = 704
ERR_LEASE_EXPIRED = 705
ERR_COMMANDER_GONE = 706
# Slower than this by odometry, the robot is at rest (m/s).
AT_REST_M_S = 0.01
ODOM = "odom"
ACCEPTED_FRAMES = ("", ODOM)
SENSOR_KINDS = {"ultrasonic": SENSOR_KIND_ULTRASONIC, INFRARED: SENSOR_KIND_INFRARED}


class BridgeService:
    def __init__(
        self,
        node: Node,
        config: LinkConfig,
        *,
        watchdog_s: float,
        setpoint_watchdog_s: float,
        sensor_range_m: float,
        ring: list[RingSensor] | None = None,
        setpoints_per_frame: int = 1,
        commanders: tuple[str, ...] = (),
        safety: MonitorParams | None = None,
        safety_state_period_s: float = 1.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.node = node
        self.setpoints_per_frame = max(1, min(p.MAX_SETPOINTS_PER_FRAME, setpoints_per_frame))
        self.sensor_range_m = sensor_range_m
        # The PIC's ring (the same configuration as its end): RANGES carry only numbers.
        self.ring = ring or []
        self.ring_mismatch = 0  # readings of sensors the ring does not have
        self.watchdog = MotionWatchdog(watchdog_s)
        self.setpoint_watchdog = MotionWatchdog(setpoint_watchdog_s)
        # What commands the base: the queue's lease, and who holds the base when gone.
        self.lease = SetpointLease()
        self.commanders = Commanders(commanders)
        self._refused_while_held = False
        self._lease_batch = 0  # the batch the lease was granted with
        # A lease runs out when it is late by the bridge's clock and by the wall's: on
        # the robot the two are one; on an accelerated emulated PIC's sim clock, a
        # loaded machine's delays must not stop a live planner.
        self._renewed_wall = -math.inf
        # Stopped for a commander's loss: the newest batch waits for 0.3 s at rest (by
        # odometry: `_odom_at` is the last odometry's x, y, t).
        self.settle: Settle[SetpointBatch] = Settle()
        self._odom_at: tuple[float, float, float] | None = None  # x, y, t
        self._guard = threading.Lock()  # lease and commanders: mesh and tick threads
        self._odom = node.publisher(keys.BASE_ODOM, Pose2D, STREAM)
        self._progress = node.publisher(keys.BASE_PROGRESS, SetpointProgress, STREAM)
        self._battery = node.publisher(keys.BASE_BATTERY, Battery, STREAM)
        self._bumpers = node.publisher(keys.BASE_BUMPERS, Bumpers, EVENT)
        self._obstacles = node.publisher(keys.SENSORS_OBSTACLES, SensedObstacles, STREAM)
        self._range = node.publisher(keys.SENSORS_RANGE, RangeScan, STREAM)
        self._last_odometry: p.Odometry | None = None
        self._scans = p.ScanAssembler()
        self._range_scans = p.RangeAssembler()
        self._last_bumpers: tuple[bool, ...] | None = None
        self._lost_lock = threading.Lock()
        self._lost_pending: list[str] = []
        # What the PIC should be following, given back after a resync it did not ask
        # for (plan.py); the lock keeps a batch's frames and a restore from interleaving.
        self._plan = SetpointPlan(self.setpoints_per_frame)
        self._plan_lock = threading.Lock()
        # The link thread only queues; publishing (which may block on congestion) is here.
        self._outbox: queue.Queue = queue.Queue(maxsize=10_000)
        self.link = PicLink(
            config,
            LinkCallbacks(
                telemetry=lambda msg, t: self._queue(self._on_telemetry, msg, t),
                delivered=self._on_delivered,
                failed=self._on_failed,
                link=lambda kind, detail, up: self._queue(self._on_link, kind, detail, up),
                resynced=lambda cause: self._queue(self._on_resynced, cause),
            ),
            clock,
        )
        # The collision monitor on the ring that comes up the line (safety.py).
        self.safety = BridgeMonitor(
            node,
            self.link.send,
            safety,
            ring=self.ring,
            clock=self.link.clock,
            state_period_s=safety_state_period_s,
        )
        self._publisher = threading.Thread(
            target=self._publish, name="guia-pic-publish", daemon=True
        )
        node.subscribe(keys.BASE_SETPOINTS, SetpointBatch, self._on_setpoints, qos=EVENT)
        node.subscribe(keys.BASE_LEASE, Lease, self._on_lease, qos=EVENT)
        node.subscribe(keys.BASE_VELOCITY, VelocityCommand, self._on_velocity, qos=EVENT)
        node.subscribe(keys.BASE_TELEOP, TeleopCommand, self._on_teleop, qos=EVENT)
        node.subscribe(
            keys.BASE_STOP, StopCommand, lambda m: self._stop(f"base/stop: {m.reason}"), qos=EVENT
        )
        node.subscribe(
            keys.BRAIN_PREEMPT, Preempt, lambda m: self._stop(keys.BRAIN_PREEMPT), qos=EVENT
        )
        node.subscribe(keys.BASE_SET_POSE, Pose2D, self._on_set_pose, qos=EVENT)
        self._closing = threading.Event()
        self._ticker = threading.Thread(target=self._tick, name="guia-pic-watchdog", daemon=True)
        if commanders:
            node.watch_alive(self._on_alive)

    def start(self) -> None:
        self._publisher.start()
        self.link.start()
        self._ticker.start()

    def close(self) -> None:
        self._closing.set()
        self._send_stop("shutdown")
        time.sleep(0.1)
        self.link.close()
        sender, link = self.link.sender, self.link.stats
        self.node.log.info(
            "line statistics",
            sent=sender.stats.sent,
            resent=sender.stats.resent,
            delivered=sender.stats.delivered,
            failed=sender.stats.failed,
            syncs=sender.stats.syncs,
            srtt_ms=None if sender.srtt_s is None else round(1000 * sender.srtt_s, 1),
            corrupt_frames=self.link.decoder.stats.corrupt,
            telemetry=link.telemetry,
            lost=link.lost,
            slowest_loop_ms=round(1000 * link.slowest_loop_s, 1),
            plans_restored=self._plan.restores,
            ring_mismatch=self.ring_mismatch,
        )

    # ----- commands -------------------------------------------------------
    def _on_setpoints(self, batch: SetpointBatch) -> None:
        if batch.frame not in ACCEPTED_FRAMES:
            self._bad(f"base/setpoints: frame '{batch.frame}' (only 'odom', the base's odometry)")
            return
        points = []
        for i, sp in enumerate(batch.setpoints):
            values = (sp.point.x_m, sp.point.y_m, sp.max_speed_m_s)
            if not all(math.isfinite(v) for v in values):
                self._bad(f"base/setpoints batch {batch.batch_id}: setpoint {i} is not finite")
                return
            points.append(p.Setpoint(*values))
        if not (math.isfinite(batch.lease_s) and batch.lease_s >= 0):
            self._bad(f"base/setpoints batch {batch.batch_id}: lease_s {batch.lease_s}")
            return
        if not points:
            if batch.replace:
                self._stop("empty replacing batch")
            return
        if self._refuse_while_held(f"setpoint batch {batch.batch_id}"):
            return
        with self._guard:
            if self.settle.hold(batch):
                return  # the stop ends first: the newest batch waits for it
        if batch.lease_s > 0 or batch.replace:
            with self._guard:
                self.lease.grant(batch.lease_s, self.link.clock(), holder="local_planner")
                self._lease_batch = batch.batch_id
                self._renewed_wall = time.monotonic()
        frames = setpoint_frames(batch.batch_id, 0, points, batch.replace, self.setpoints_per_frame)
        with self._plan_lock:
            self._plan.batch(batch.batch_id, points, batch.replace)
            for frame in frames:
                self.link.send(frame, f"setpoints {batch.batch_id}")
        self.watchdog.stopped()
        self.setpoint_watchdog.command(self.link.clock())

    def _on_lease(self, msg: Lease) -> None:
        with self._guard:
            if self.lease.renew(self.link.clock(), msg.lease_s):
                self._renewed_wall = time.monotonic()
            if msg.holder:
                self.lease.holder = msg.holder

    def _refuse_while_held(self, what: str) -> bool:
        """True (and one incident per hold) while a commander seen before is gone."""
        with self._guard:
            missing = self.commanders.missing
            first = bool(missing) and not self._refused_while_held
            self._refused_while_held = self._refused_while_held or bool(missing)
        if first:
            self.node.incident(
                "base_held",
                f"{what} refused: {', '.join(missing)} gone; the base holds until back",
                code=ERR_COMMANDER_GONE,
            )
        return bool(missing)

    def _on_alive(self, name: str, up: bool) -> None:
        with self._guard:
            if up:
                if self.commanders.appeared(name) and not self.commanders.holding:
                    self._refused_while_held = False
                    self.node.log.info("commanders back: the base takes commands again")
                return
            if not self.commanders.vanished(name):
                return
            self.settle.start()
        self._stop(f"{name} gone")
        self.node.incident(
            "commander_gone",
            f"{name} went away: stopped the base; it holds until it is back",
            code=ERR_COMMANDER_GONE,
        )

    def _settle(self, odom: p.Odometry, now: float) -> None:
        """After a commander's loss: at rest long enough, the held batch goes on."""
        last, self._odom_at = self._odom_at, (odom.x_m, odom.y_m, now)
        if last is None or now <= last[2]:
            return
        speed = math.hypot(odom.x_m - last[0], odom.y_m - last[1]) / (now - last[2])
        with self._guard:
            deferred = self.settle.observe(speed >= AT_REST_M_S, now)
        if deferred is not None:
            self._on_setpoints(deferred)

    def _on_velocity(self, cmd: VelocityCommand) -> None:
        if not (math.isfinite(cmd.linear_m_s) and math.isfinite(cmd.angular_rad_s)):
            self._bad("base/velocity: not finite")
            return
        if self._refuse_while_held("velocity command"):
            return
        with self._guard:
            self.lease.release()
        with self._plan_lock:
            self._plan.clear()
            self.link.send(p.Velocity(cmd.linear_m_s, cmd.angular_rad_s), "velocity")
        self.setpoint_watchdog.stopped()
        self.watchdog.command(self.link.clock())

    def _on_teleop(self, cmd: TeleopCommand) -> None:
        if cmd.move == TELEOP_MOVE_UNSPECIFIED or not 1 <= cmd.move <= 9:
            self._bad(f"base/teleop: move {cmd.move} is not a TeleopMove")
            return
        if cmd.move == TELEOP_MOVE_STOP:
            self._stop(f"teleop stop from {cmd.source or '?'}")
            return
        fraction = cmd.speed_fraction if 0 < cmd.speed_fraction <= 1 else 1.0
        with self._guard:
            self.lease.release()
        with self._plan_lock:
            self._plan.clear()
            self.link.send(p.Teleop(cmd.move, fraction), "teleop")
        self.setpoint_watchdog.stopped()
        self.watchdog.command(self.link.clock())

    def _on_set_pose(self, pose: Pose2D) -> None:
        if pose.frame not in ACCEPTED_FRAMES:
            self._bad(f"base/set_pose: frame '{pose.frame}' (only 'odom', the base's odometry)")
            return
        if not all(math.isfinite(v) for v in (pose.x_m, pose.y_m, pose.yaw_rad)):
            self._bad("base/set_pose: not finite")
            return
        self.link.send(p.SetPose(pose.x_m, pose.y_m, pose.yaw_rad), "set_pose")

    def _stop(self, why: str) -> None:
        self.node.log.info("stop", why=why)
        self.watchdog.stopped()
        self.setpoint_watchdog.stopped()
        with self._guard:
            self.lease.release()
        self._send_stop("stop")

    def _send_stop(self, token: str) -> None:
        with self._plan_lock:
            self._plan.clear()
            self.link.send(p.Stop(), token)

    def _bad(self, detail: str) -> None:
        self.node.incident("malformed_message", detail, code=ERR_BAD_COMMAND)

    def _tick(self) -> None:
        last_report = self.link.clock()
        while not self._closing.wait(0.01):
            now = self.link.clock()
            for dog, what in (
                (self.watchdog, "velocity/teleop"),
                (self.setpoint_watchdog, "setpoints"),
            ):
                if dog.check(now):
                    self._send_stop("watchdog")
                    self.node.incident(
                        "watchdog_stop",
                        f"no fresh {what} command for {dog.timeout_s:.2f} s: stopped the motors",
                        severity=SEVERITY_INFO,
                    )
            with self._guard:
                holder, lease_s = self.lease.holder, self.lease.lease_s
                late = time.monotonic() - self._renewed_wall > lease_s
                expired = late and self.lease.check(now)
            if expired:
                self._send_stop("lease")
                self.node.incident(
                    "lease_expired",
                    f"no renewal of the setpoint lease from {holder or 'its holder'} "
                    f"for {lease_s:.2f} s: stopped the base",
                    code=ERR_LEASE_EXPIRED,
                )
            if now - last_report >= 1.0:
                last_report = now
                self._report_lost()

    # ----- link -> mesh ---------------------------------------------------
    def _queue(self, fn, *args) -> None:
        try:
            self._outbox.put_nowait((fn, args))
        except queue.Full:
            pass  # the mesh is stuck; telemetry is a stream, newer samples follow

    def _publish(self) -> None:
        while not self._closing.is_set():
            try:
                fn, args = self._outbox.get(timeout=0.1)
            except queue.Empty:
                continue
            fn(*args)

    def _on_delivered(self, token) -> None:
        with self._plan_lock:
            self._plan.done(token)

    def _on_resynced(self, cause: str) -> None:
        """The PIC stopped and dropped its queue: give it the plan back (plan.py)."""
        with self._plan_lock:
            frames = self._plan.resynced(cause)
            for frame, token in frames:
                self.link.send(frame, token)
        if frames:
            self.node.log.info(
                "plan given back to the PIC after a resync",
                setpoints=sum(len(f.points) for f, _ in frames),
                batch=frames[0][0].batch_id,
            )

    def _on_failed(self, token, reason: str) -> None:
        with self._plan_lock:
            self._plan.done(token)
        with self._lost_lock:
            self._lost_pending.append(f"{token} ({reason})")

    def _report_lost(self) -> None:
        with self._lost_lock:
            lost, self._lost_pending = self._lost_pending, []
        if lost:
            head = ", ".join(lost[:5]) + (f" and {len(lost) - 5} more" if len(lost) > 5 else "")
            self.node.incident(
                "serial_command_lost",
                f"{len(lost)} command(s) not acknowledged by the PIC: {head}",
                code=ERR_COMMAND_LOST,
            )

    def _on_link(self, kind: str, detail: str, up: bool) -> None:
        if up:
            self.node.incident(kind, detail, severity=SEVERITY_INFO)
        else:
            code = ERR_UNPLUGGED if kind == "serial_unplugged" else ERR_LINK_LOST
            self.node.incident(kind, detail, severity=SEVERITY_ERROR, code=code)

    def _on_telemetry(self, msg: p.Payload, _wall_s: float) -> None:
        now = self.node.clock.now()
        for scan in self._scans.feed(msg, now):  # first: a scan ends before what follows it
            self._obstacles.put(self._sensed(scan, now))
        for ranges in self._range_scans.feed(msg):
            self.safety.ranges(ranges)
            self._range.put(self._range_scan(ranges, now))
        self.safety.telemetry(msg)
        if isinstance(msg, p.Odometry):
            self._last_odometry = msg
            self._settle(msg, self.link.clock())
            self._odom.put(
                Pose2D(x_m=msg.x_m, y_m=msg.y_m, yaw_rad=msg.yaw_rad, stamp_s=now, frame=ODOM)
            )
        elif isinstance(msg, p.Progress):
            with self._plan_lock:
                if not self._plan.progress(msg.batch_id, msg.next_index, msg.idle):
                    return  # the stop of a resync being undone, not the end of the plan
            if msg.idle and msg.remaining == 0:
                with self._guard:
                    if msg.batch_id == self._lease_batch:
                        self.lease.release()  # the queue ended: nothing left to hold
            self._progress.put(
                SetpointProgress(
                    batch_id=msg.batch_id,
                    next_index=msg.next_index,
                    remaining=msg.remaining,
                    idle=msg.idle,
                    stamp_s=now,
                )
            )
        elif isinstance(msg, p.BatteryState):
            self._battery.put(
                Battery(
                    fraction=msg.fraction,
                    voltage_v=msg.voltage_v,
                    charging=msg.charging,
                    stamp_s=now,
                )
            )
        elif isinstance(msg, p.BumperState):
            if msg.pressed != self._last_bumpers:
                self._last_bumpers = msg.pressed
                self._bumpers.put(Bumpers(pressed=list(msg.pressed), stamp_s=now))

    def _sensed(self, found: tuple[p.Obstacle, ...], now: float) -> SensedObstacles:
        """A scan as the simulator sends it: obstacles and robot pose in the odometry frame."""
        out = SensedObstacles(sensor_range_m=self.sensor_range_m, stamp_s=now, frame=ODOM)
        pose = self._last_odometry
        if pose is not None:
            out.robot_pose.x_m, out.robot_pose.y_m, out.robot_pose.yaw_rad = (
                pose.x_m,
                pose.y_m,
                pose.yaw_rad,
            )
            out.robot_pose.stamp_s, out.robot_pose.frame = now, ODOM
        for ob in found:
            o = out.obstacles.add(radius_m=ob.radius_m, id=ob.track_id)
            o.center.x_m, o.center.y_m = ob.x_m, ob.y_m
        return out

    def _range_scan(self, scan: p.RangeScan, now: float) -> RangeScan:
        """A range scan as the simulator sends it: the readings that came, each with its
        sensor's geometry from the ring, and the odometry pose it was taken at."""
        out = RangeScan(stamp_s=now)
        out.pose.x_m, out.pose.y_m, out.pose.yaw_rad = scan.x_m, scan.y_m, scan.yaw_rad
        out.pose.stamp_s, out.pose.frame = now, ODOM
        for index in sorted(scan.ranges_m):
            if index >= len(self.ring):
                self.ring_mismatch += 1
                continue
            sensor, value = self.ring[index], scan.ranges_m[index]
            out.readings.add(
                sensor_index=index,
                kind=SENSOR_KINDS[sensor.kind],
                range_m=sensor.max_range_m if value is None else value,
                max_range_m=sensor.max_range_m,
                bearing_rad=sensor.bearing_rad,
                beam_width_rad=sensor.beam_width_rad,
                hit=value is not None,
            )
        return out
