"""The mesh adapter: commands in, world stepped in pace, readings and clock out.

One loop thread steps the world to where the pacer says sim time should be,
then sleeps (a condition wait, woken by commands and control) until the next
output is due: a pose or a scan on the sim-time cadence, a clock message on
the wall-time one. A command first catches the world up to now, so it acts
at the sim time it arrived. When nothing moves the clock jumps instead of
stepping, and pose and scan go out only on change plus the slow republish
(`idle_period_s`, wall): a still robot costs the mesh almost nothing, and the
planners work from the last pose and scan they hold.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable

from guia.base.v1 import base_pb2
from guia.common.v1 import common_pb2
from guia.map.v1 import map_pb2
from guia.nav.v1 import nav_pb2
from guia.sim.v1 import sim_pb2
from guia.sound.v1 import sound_pb2
from guia_mesh import EVENT, STREAM, Node, keys
from guia_safety.lease import Commanders, Lease, Settle
from guia_safety.monitor import MonitorParams

from . import convert
from .pace import PlannerPace
from .pacer import Pacer
from .robot import Mode
from .safety import SimMonitor
from .truth import Truth
from .world import World

# Error codes (simulator range 800-899; the collision's, 820, in truth.py).
ERR_BAD_ACTION = 801
ERR_BAD_STEP = 802
ERR_BAD_SPEEDUP = 803
ERR_BAD_TELEPORT = 804
ERR_REJECTED_COMMAND = 810
ERR_LEASE_EXPIRED = 811
ERR_COMMANDER_GONE = 812
MAX_STEP_S = 3600.0
# Held for an answer, the frame goes out again this often (wall s): a stream
# sample may be dropped on a loaded machine, and an answer to a frame never
# received never comes.
PACE_RESEND_S = 0.25


class SimService:
    def __init__(
        self,
        node: Node,
        world: World,
        *,
        speedup: float,
        paused: bool,
        pose_period_s: float,
        sensor_period_s: float,
        clock_period_s: float,
        beacon_period_s: float = 0.2,
        idle_period_s: float,
        pace_lead_s: float = 0.0,
        yield_sound: str = "",
        commanders: tuple[str, ...] = (),
        safety: MonitorParams | None = None,
        safety_state_period_s: float = 1.0,
        monotonic: Callable[[], float] = time.monotonic,
    ) -> None:
        self.node = node
        self.world = world
        self.log = node.log
        self._now = monotonic
        self._cond = threading.Condition()
        self._stop = False
        self.pacer = Pacer(speedup=speedup, paused=paused, wall_s=monotonic(), sim_s=world.time_s)
        self.pose_period_s = pose_period_s
        self.sensor_period_s = sensor_period_s
        self.beacon_period_s = beacon_period_s
        self.clock_period_s = clock_period_s
        self.idle_period_s = idle_period_s
        self.pace = PlannerPace(pace_lead_s, on_change=self._pace_changed)
        # What commands the base: the queue's lease, and who holds the base when gone.
        self.lease = Lease()
        self._renewed_wall = -math.inf  # when (wall) the lease was last granted or renewed
        self.commanders = Commanders(commanders)
        self._refused_while_held = False  # one incident per hold, not one per batch
        # Stopped for a commander's loss: the newest batch waits for 0.3 s at rest.
        self.settle: Settle[base_pb2.SetpointBatch] = Settle()
        self._paced = False  # held for the planner since the last clock message
        self._frame_sent_wall = 0.0  # when it last went out (sent again while held)
        self._next_pose_s = 0.0
        self._next_sensor_s = 0.0
        self._next_beacon_s = 0.0
        self._last_clock_wall = float("-inf")
        self._next_slow_wall = 0.0
        self._last_pose: tuple | None = None
        self._last_scan_version: tuple | None = None
        self._sensor_key: tuple | None = None
        self._sensor_msgs: tuple[base_pb2.RangeScan, base_pb2.SensedObstacles] | None = None
        self._last_progress: object = None
        self._last_bumpers: tuple | None = None
        self._lag_warned = False
        self._last_clock = (monotonic(), world.time_s)
        self.truth = Truth(node, world)  # clock, sim/*, collision incidents
        # The collision monitor between the controller and the motors (safety.py).
        self.safety = SimMonitor(
            node, world, self.truth, safety, state_period_s=safety_state_period_s
        )
        pub = node.publisher
        self.pub_odom = pub(keys.BASE_ODOM, common_pb2.Pose2D, STREAM)
        self.pub_range = pub(keys.SENSORS_RANGE, base_pb2.RangeScan, STREAM)
        # Declared whatever the map; published only when it has beacons.
        self.pub_beacons = pub(keys.SENSORS_BEACONS, base_pb2.BeaconRanges, STREAM)
        self.pub_obstacles = pub(keys.SENSORS_OBSTACLES, base_pb2.SensedObstacles, STREAM)
        self.pub_battery = pub(keys.BASE_BATTERY, base_pb2.Battery, STREAM)
        self.pub_progress = pub(keys.BASE_PROGRESS, base_pb2.SetpointProgress, STREAM)
        self.pub_bumpers = pub(keys.BASE_BUMPERS, base_pb2.Bumpers, EVENT)
        sub = node.subscribe
        sub(keys.BASE_SETPOINTS, base_pb2.SetpointBatch, self._on_setpoints)
        sub(keys.BASE_LEASE, base_pb2.Lease, self._on_lease)
        sub(keys.BASE_VELOCITY, base_pb2.VelocityCommand, self._on_velocity)
        sub(keys.BASE_TELEOP, base_pb2.TeleopCommand, self._on_teleop)
        sub(keys.BASE_STOP, base_pb2.StopCommand, self._on_stop)
        sub(keys.BASE_SET_POSE, common_pb2.Pose2D, self._on_set_pose)
        sub(keys.BRAIN_PREEMPT, nav_pb2.Preempt, self._on_preempt)
        if pace_lead_s > 0:
            sub(keys.MAP_LOCAL_OBSTACLES, map_pb2.LocalObstacles, self._on_answer)
        self.yield_sound = yield_sound
        if yield_sound:
            sub(keys.SOUND_STARTED, sound_pb2.SoundStarted, self._on_sound)
        node.queryable(
            keys.SIM_CONTROL, sim_pb2.SimControl, sim_pb2.SimControlReply, self._on_control
        )
        self._thread = threading.Thread(target=self._loop, name="sim-loop", daemon=True)
        if commanders:
            node.watch_alive(self._on_alive)

    # ----- lifetime -------------------------------------------------------
    def start(self) -> None:
        with self._cond:
            self._publish_pose()
            self._publish_sensors()
            self._publish_all()
            self._publish_clock()
        self._thread.start()

    def close(self) -> None:
        with self._cond:
            self._stop = True
            self._cond.notify_all()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)

    def _loop(self) -> None:
        with self._cond:
            while not self._stop:
                now = self._now()
                self._catch_up(now)
                self._wall_outputs(now)
                timeout = self._next_wake() - self._now()
                if timeout > 0:
                    self._cond.wait(timeout)

    def _next_wake(self) -> float:
        wake = min(self._clock_due(), self._next_slow_wall)
        if self.world.quiet:
            return wake  # nothing is due on the sim-time cadence until something moves
        due = min(self._next_pose_s, self._next_sensor_s)
        if self.world.beacons:
            due = min(due, self._next_beacon_s)
        due = max(due, self.world.time_s + self.world.params.dt_s)
        now = self._now()
        limit = self._pace_limit(now)
        if limit is not None and due > limit:
            # Held for the planner: its answer or renewal wakes the loop (`_on_answer`,
            # `_on_lease`); else the frame goes out again, or the planner is given up.
            wakes = [wake]
            give_up = self.pace.give_up_at()
            if self.pace.limit(now) is not None and give_up is not None:
                wakes += [self._frame_sent_wall + PACE_RESEND_S, give_up + 1e-3]
            if self._lease_holds(now):
                wakes.append(self._renewed_wall + self.lease.lease_s + 1e-3)
            return min(wakes)
        return min(wake, self.pacer.wall_at(due))

    # ----- pace ------------------------------------------------------------
    def _on_answer(self, msg: map_pb2.LocalObstacles) -> None:
        with self._cond:
            self.pace.answer(msg.stamp_s)
            self._cond.notify_all()

    def _pace_changed(self, pacing: bool) -> None:
        if pacing:
            self.log.info("the local planner answers again: pacing on it")
        else:
            self.log.warning("the local planner stopped answering: not pacing on it")

    # ----- stepping -------------------------------------------------------
    def _catch_up(self, now: float) -> None:
        """Step the world to the pacer's target; never more than ~50 ms of wall at once."""
        world = self.world
        dt = world.params.dt_s
        target = self.pacer.target(now)
        paced = False
        if not world.quiet:
            limit = self._pace_limit(now)
            if limit is not None and limit < target:
                target, paced = limit, True
        if world.quiet:
            # Nothing moves: jump the clock, nothing to score or to publish on the way.
            count = int((target - world.time_s) / dt + 1e-9)
            if count > 0:
                world.skip_quiet(count)
            self._after_step()  # a batch held for the settle after a stop may be due
            self._sim_outputs()
            return
        started = self._now()
        count = 0
        while world.time_s + dt <= target + 1e-9:
            world.step()
            self._after_step()
            frames = self.pace.frames
            self._sim_outputs()
            if self.pace.frames != frames:
                # A new sensor frame went out: from here on it waits for its answer.
                limit = self._pace_limit(self._now())
                if limit is not None and limit < target:
                    target, paced = limit, True
            count += 1
            if count % 32 == 0:
                now = self._now()
                if now >= self._clock_due():
                    self._publish_clock()  # a long catch-up still keeps the followers in step
                if now - started > 0.05:
                    break
            if world.quiet:
                # It just came to rest: say so now, not at the next period.
                self._flush_changed()
        if paced:
            # Held for the planner: go on from here at the speedup, owing nothing.
            self._paced = True
            self.pacer.rebase(self._now(), world.time_s)
            return
        behind = target - world.time_s
        if behind > max(0.5, 0.5 * self.pacer.speedup):
            # Slower than the speedup asks: carry on from here rather than race to catch up.
            if not self._lag_warned:
                self.log.warning("cannot keep up with the speedup", behind_s=round(behind, 3))
                self._lag_warned = True
            self.pacer.rebase(self._now(), world.time_s)

    def _lease_holds(self, now: float) -> bool:
        """The world waits at the lease's end for a renewal, for up to the lease in
        wall time: an accelerated world then never outruns its holder's heartbeat
        on a loaded machine, and a holder silent for a lease of real time has its
        lease run out at exactly `lease_s` of sim time after its last renewal."""
        return self.lease.held and now - self._renewed_wall < self.lease.lease_s

    def _pace_limit(self, now: float) -> float | None:
        """How far sim time may run: the pace's limit, and the lease's end while it holds."""
        limit = self.pace.limit(now)
        if self._lease_holds(now):
            limit = self.lease.expires_s if limit is None else min(limit, self.lease.expires_s)
        return limit

    def _after_step(self) -> None:
        """The base's own watch, each step: the lease, and the stop for a lost commander."""
        self._check_lease()
        deferred = self.settle.observe(self.world.robot.moving, self.world.time_s)
        if deferred is not None:
            try:
                self._apply_setpoints(deferred)
            except (convert.BadCommand, ValueError) as exc:
                self.log.warning("a batch held for rest was refused", error=str(exc))

    def _check_lease(self) -> None:
        lease, robot = self.lease, self.world.robot
        if not lease.held:
            return
        if robot.mode is not Mode.SETPOINTS:
            lease.release()  # the queue ended: nothing left to hold
        elif self.world.time_s > lease.expires_s:
            lease_s = lease.lease_s
            lease.check(self.world.time_s)
            robot.stop()
            self.truth.incident(
                "lease_expired",
                f"no renewal of the setpoint lease from {lease.holder or 'its holder'} "
                f"for {lease_s:.2f} s: stopped the base",
                severity=common_pb2.SEVERITY_WARNING,
                code=ERR_LEASE_EXPIRED,
            )
            self._publish_progress(only_changed=True)

    def _run_steps(self, count: int) -> None:
        """`count` steps as fast as possible (a `sim/control` step), outputs on their cadence."""
        world = self.world
        for done in range(count):
            if world.quiet:
                world.skip_quiet(count - done)
                break
            world.step()
            self._sim_outputs()
        self._flush_changed()

    # ----- outputs --------------------------------------------------------
    def _sim_outputs(self) -> None:
        """After each step: events now, readings when their sim-time period is due."""
        world = self.world
        t = world.time_s
        for _ in range(self.truth.collisions()):
            self.truth.stats()
        if world.bumpers != self._last_bumpers:
            self._publish_bumpers()
        if world.battery_changed:
            world.battery_changed = False
            self._publish_battery()
        if world.quiet:
            return  # still: pose and readings go out with the slow republish
        eps = 1e-9
        if t + eps >= self._next_pose_s:
            self._next_pose_s = t + self.pose_period_s
            self._publish_pose()
            # With every pose, not only on change: a stream sample may be dropped.
            self._publish_progress(only_changed=False)
        if t + eps >= self._next_sensor_s:
            self._next_sensor_s = t + self.sensor_period_s
            self._publish_sensors()
            if self.truth.world_changed:
                self.truth.crowd()
        if self.world.beacons and t + eps >= self._next_beacon_s:
            self._next_beacon_s = t + self.beacon_period_s
            self._publish_beacons()

    def _flush_changed(self) -> None:
        """Publish whatever differs from what was last published (cheap when nothing does)."""
        world = self.world
        pose = world.true_pose
        if (pose.x_m, pose.y_m, pose.yaw_rad, world.odometry_pose.x_m) != self._last_pose:
            self._publish_pose()
        self._publish_progress(only_changed=True)
        if world.scan_version != self._last_scan_version:
            self._publish_sensors()
        if self.truth.world_changed:
            self.truth.crowd()

    def _wall_outputs(self, now: float) -> None:
        if (
            self._sensor_msgs is not None
            and self.pace.limit(now) is not None
            and now - self._frame_sent_wall >= PACE_RESEND_S
        ):
            # Held for an answer that did not come: the same frame again.
            self._frame_sent_wall = now
            self.pub_range.put(self._sensor_msgs[0])
            self.pub_obstacles.put(self._sensor_msgs[1])
        # Awake anyway for a pose and the clock nearly due: send it now, one wake-up less.
        if now >= self._clock_due() - self.clock_period_s / 2:
            self._publish_clock()
        if now >= self._next_slow_wall:
            self._next_slow_wall = now + self.idle_period_s
            self._publish_all()

    def _publish_all(self) -> None:
        """The slow republish of what changes rarely (and, at start, of everything)."""
        if self.world.quiet:
            # Moving, they go out on their sim-time period; still, this is their heartbeat
            # (a stream sample may be dropped, a late joiner must see where the robot is).
            self._publish_pose()
            self._publish_sensors()
            self._publish_beacons()
        self.truth.crowd()
        self._publish_battery()
        self._publish_progress(only_changed=False)
        self._publish_bumpers()
        self.truth.stats()
        self.safety.heartbeat()

    def _clock_due(self) -> float:
        """When the next clock message is due (wall): on its period while anything moves;
        still, at the slow republish (followers extrapolate the unchanged rate exactly)."""
        period = self.clock_period_s
        if self.world.quiet:
            period = max(period, self.idle_period_s)
        return self._last_clock_wall + period

    def _publish_clock(self) -> common_pb2.Clock:
        now, sim = self._now(), self.world.time_s
        rate = self.pacer.rate
        behind = self.pacer.target(now) - sim
        lagging = behind > 2 * self.world.params.dt_s or self._paced
        self._paced = False
        if rate > 0 and lagging and now > self._last_clock[0]:
            # Behind the speedup (or held for the planner): followers extrapolate at
            # `rate`, give them the pace kept.
            kept = max(0.0, (sim - self._last_clock[1]) / (now - self._last_clock[0]))
            if kept < 0.9 * rate:
                rate = kept
        self._last_clock = (now, sim)
        msg = self.truth.clock(rate=rate, paused=self.pacer.paused)
        self._last_clock_wall = self._now()
        return msg

    def _publish_pose(self) -> None:
        world, t = self.world, self.world.time_s
        pose = world.true_pose
        self._last_pose = (pose.x_m, pose.y_m, pose.yaw_rad, world.odometry_pose.x_m)
        self.pub_odom.put(convert.pose_to_proto(world.odometry_pose, t))
        self.truth.true_pose()

    def _publish_beacons(self) -> None:
        """The beacons in line of sight and range (nothing at all without beacons)."""
        world = self.world
        if world.beacons:
            ranges = world.beacon_ranges()
            self.pub_beacons.put(
                convert.beacons_to_proto(ranges, world.odometry_pose, world.time_s)
            )

    def _publish_sensors(self) -> None:
        world, t = self.world, self.world.time_s
        odom = world.odometry_pose
        key = (world.scan_version, odom.x_m, odom.y_m, odom.yaw_rad, len(world.crowd.phantoms()))
        if key != self._sensor_key or self._sensor_msgs is None:
            readings = world.scan()
            obstacles = world.sensed_obstacles()
            self._sensor_msgs = (
                convert.scan_to_proto(readings, odom, t),
                convert.obstacles_to_proto(obstacles, odom, world.sensors.max_range_m, t),
            )
            self._sensor_key = key
        scan, sensed = self._sensor_msgs
        # Nothing moved: the same readings, stamped now.
        scan.stamp_s = scan.pose.stamp_s = t
        sensed.stamp_s = sensed.robot_pose.stamp_s = t
        self._last_scan_version = world.scan_version
        self._frame_sent_wall = self._now()
        self.pace.frame(t, self._frame_sent_wall)
        self.safety.scan(world.scan(), odom, t)  # the very readings published
        self.pub_range.put(scan)
        self.pub_obstacles.put(sensed)

    def _publish_battery(self) -> None:
        b = self.world.battery
        self.pub_battery.put(
            base_pb2.Battery(
                fraction=b.fraction,
                voltage_v=b.voltage_v,
                charging=b.charging,
                stamp_s=self.world.time_s,
            )
        )

    def _publish_progress(self, *, only_changed: bool) -> None:
        progress = self.world.robot.progress()
        if only_changed and progress == self._last_progress:
            return
        self._last_progress = progress
        self.pub_progress.put(convert.progress_to_proto(progress, self.world.time_s))

    def _publish_bumpers(self) -> None:
        self._last_bumpers = self.world.bumpers
        self.pub_bumpers.put(
            base_pb2.Bumpers(pressed=list(self.world.bumpers), stamp_s=self.world.time_s)
        )

    # ----- commands -------------------------------------------------------
    def _command(self, what: str, apply: Callable[[], None]) -> None:
        with self._cond:
            self._catch_up(self._now())
            try:
                apply()
            except (convert.BadCommand, ValueError) as exc:
                self.truth.incident(
                    "rejected_command",
                    f"{what}: {exc}",
                    severity=common_pb2.SEVERITY_WARNING,
                    code=ERR_REJECTED_COMMAND,
                )
                return
            self._publish_progress(only_changed=True)
            self._cond.notify_all()

    def _on_setpoints(self, msg: base_pb2.SetpointBatch) -> None:
        self._command(keys.BASE_SETPOINTS, lambda: self._apply_setpoints(msg))

    def _apply_setpoints(self, msg: base_pb2.SetpointBatch) -> None:
        """A batch, now (the caller holds the loop's lock and catches up first)."""
        if self._refuse_while_held(f"setpoint batch {msg.batch_id}"):
            return
        if self.settle.hold(msg):
            return  # the stop ends first: the newest batch waits for it
        points = convert.setpoints_from_proto(msg)
        if not (math.isfinite(msg.lease_s) and msg.lease_s >= 0):
            raise convert.BadCommand(f"lease_s {msg.lease_s} is not a duration")
        self.world.robot.command_setpoints(points, batch_id=msg.batch_id, replace=msg.replace)
        if msg.lease_s > 0 or msg.replace:
            self.lease.grant(msg.lease_s, self.world.time_s, holder="local_planner")
            self._renewed_wall = self._now()
        pose = self.world.odometry_pose
        self.log.debug(
            "setpoints",
            t=round(self.world.time_s, 2),
            batch=msg.batch_id,
            n=len(points),
            replace=msg.replace,
            first=points[0][:2] if points else None,
            last=points[-1][:2] if points else None,
            at=(round(pose.x_m, 2), round(pose.y_m, 2)),
        )

    def _on_lease(self, msg: base_pb2.Lease) -> None:
        with self._cond:
            self._catch_up(self._now())
            if self.lease.renew(self.world.time_s, msg.lease_s):
                self._renewed_wall = self._now()
            if msg.holder:
                self.lease.holder = msg.holder
            self._cond.notify_all()

    def _on_velocity(self, msg: base_pb2.VelocityCommand) -> None:
        self.log.debug("velocity", v=msg.linear_m_s, w=msg.angular_rad_s)

        def apply() -> None:
            if not self._refuse_while_held("velocity command"):
                self.lease.release()
                self.world.robot.command_velocity(*convert.velocity_from_proto(msg))

        self._command(keys.BASE_VELOCITY, apply)

    def _on_teleop(self, msg: base_pb2.TeleopCommand) -> None:
        self.log.debug("teleop", move=msg.move, fraction=msg.speed_fraction, source=msg.source)
        self._command(
            keys.BASE_TELEOP,
            lambda: self.world.robot.command_teleop(*convert.teleop_from_proto(msg)),
        )

    def _on_stop(self, msg: base_pb2.StopCommand) -> None:
        self.log.debug("stop", reason=msg.reason)
        self._command(keys.BASE_STOP, self.world.robot.stop)

    def _on_sound(self, msg: sound_pb2.SoundStarted) -> None:
        if msg.sound_id != self.yield_sound:
            return

        def make_way() -> None:
            pose = self.world.robot.true_pose
            robot = (pose.x_m, pose.y_m, self.world.params.robot.radius_m)
            count = self.world.crowd.make_way(self.world.time_s, robot)
            self.log.info("the robot asks to pass", sound=msg.sound_id, stepping_aside=count)

        self._command(keys.SOUND_STARTED, make_way)

    # ----- what commands the base ----------------------------------------
    def _refuse_while_held(self, what: str) -> bool:
        """True (and one incident per hold) while a commander seen before is gone."""
        missing = self.commanders.missing
        if not missing:
            return False
        if not self._refused_while_held:
            self._refused_while_held = True
            self.truth.incident(
                "base_held",
                f"{what} refused: {', '.join(missing)} gone; the base holds until back",
                severity=common_pb2.SEVERITY_WARNING,
                code=ERR_COMMANDER_GONE,
            )
        return True

    def _on_alive(self, name: str, up: bool) -> None:
        with self._cond:
            self._catch_up(self._now())
            if up:
                if self.commanders.appeared(name):
                    self.log.info("a commander is back: the base takes commands again", name=name)
                    if not self.commanders.holding:
                        self._refused_while_held = False
                return
            if not self.commanders.vanished(name):
                return
            robot = self.world.robot
            moving = robot.moving
            robot.stop()
            self.lease.release()
            if moving:
                self.settle.start()
            if name == "local_planner":
                self.pace.gone()  # no answer will come: do not wait the give-up time for it
            self.truth.incident(
                "commander_gone",
                f"{name} went away{' while the robot moved' if moving else ''}: "
                "stopped the base; it holds until it is back",
                severity=common_pb2.SEVERITY_WARNING,
                code=ERR_COMMANDER_GONE,
            )
            self._publish_progress(only_changed=True)
            self._cond.notify_all()

    def _on_preempt(self, msg: nav_pb2.Preempt) -> None:
        self.log.debug("preempt", reason=msg.reason, detail=msg.detail)
        self._command(keys.BRAIN_PREEMPT, self.world.robot.stop)

    def _on_set_pose(self, msg: common_pb2.Pose2D) -> None:
        def apply() -> None:
            self.world.set_pose(convert.pose_from_proto(msg))
            self.safety.reset()
            self._publish_pose()
            self._publish_sensors()

        self._command(keys.BASE_SET_POSE, apply)

    # ----- control --------------------------------------------------------
    def _teleport(self, req: sim_pb2.SimControl) -> tuple[int, str] | None:
        """Carry the robot to `req.pose` (map frame); an error (code, reason) if it cannot."""
        if not req.HasField("pose"):
            return ERR_BAD_TELEPORT, "SIM_ACTION_TELEPORT needs SimControl.pose"
        try:
            pose = convert.pose_from_proto(req.pose, ("", "map"))
            self.world.teleport(pose)
        except (convert.BadCommand, ValueError) as exc:
            return ERR_BAD_TELEPORT, f"teleport refused: {exc}"
        self.log.info("teleported", x=pose.x_m, y=pose.y_m, yaw=pose.yaw_rad)
        self._publish_pose()
        self._publish_sensors()
        self._publish_beacons()
        return None

    def _on_control(self, req: sim_pb2.SimControl) -> sim_pb2.SimControlReply:
        with self._cond:
            now = self._now()
            self._catch_up(now)
            error = None
            if req.action == sim_pb2.SIM_ACTION_PAUSE:
                self.pacer.pause(now, self.world.time_s)
            elif req.action == sim_pb2.SIM_ACTION_RESUME:
                self.pacer.resume(now, self.world.time_s)
            elif req.action == sim_pb2.SIM_ACTION_SET_SPEEDUP:
                if req.speedup > 0 and math.isfinite(req.speedup):
                    self.pacer.set_speedup(req.speedup, now, self.world.time_s)
                else:
                    error = (
                        ERR_BAD_SPEEDUP,
                        f"speedup must be a finite number > 0, got {req.speedup}",
                    )
            elif req.action == sim_pb2.SIM_ACTION_STEP:
                if 0 < req.step_s <= MAX_STEP_S:
                    self.pacer.pause(now, self.world.time_s)
                    self._run_steps(round(req.step_s / self.world.params.dt_s))
                    self.pacer.pause(self._now(), self.world.time_s)
                    self._publish_pose()
                    self._publish_progress(only_changed=True)
                else:
                    error = (ERR_BAD_STEP, f"step_s must be in (0, {MAX_STEP_S}], got {req.step_s}")
            elif req.action == sim_pb2.SIM_ACTION_TELEPORT:
                error = self._teleport(req)
            else:
                error = (ERR_BAD_ACTION, f"SimControl.action {req.action} is not an action")
            clock = self._publish_clock()
            self._cond.notify_all()
        reply = sim_pb2.SimControlReply(clock=clock)
        if error is not None:
            reply.error.code, reply.error.reason = error
        return reply
