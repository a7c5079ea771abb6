"""What the emulated PIC runs: the serial protocol on top of the simulator's world.

The world is `guia_sim`'s pure core (robot, sensors, visitors, battery), so a
tour driven through the bridge and a pty moves the same robot among the
same visitors as one driven through the simulator's direct keys. No serial
port here: bytes in, bytes out, time passed in (the emulated PIC's clock:
wall seconds in real time, sim seconds when it runs faster).

The PIC's watchdog: no valid frame from the host for `host_timeout_s`, the
motors stop. A setpoint queue is held, not dropped: a noisy line goes
silent for half a second now and then, and the host, back within
`host_hold_s` in the same session, expects its plan to go on (so does the
planner above it, as on the simulator). Longer silence, a SYNC or a power
cycle drop it.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

from guia_sim.robot import TELEOP_MOVES, Pose, QueuedSetpoint
from guia_sim.world import World
from guia_wire import protocol as p
from guia_wire.arq import CommandReceiver
from guia_wire.framing import Frame, FrameDecoder

VERSION = 1
# base.v1.TeleopMove numbers -> the simulator's move names.
TELEOP_NAMES = {
    1: "stop",
    2: "forward",
    3: "back",
    4: "forward_left",
    5: "forward_right",
    6: "back_left",
    7: "back_right",
    8: "spin_left",
    9: "spin_right",
}
assert set(TELEOP_NAMES.values()) == set(TELEOP_MOVES)


@dataclass
class FirmwareParams:
    # Odometry and progress, and the ACK state again (a lost ACK is repaired within a
    # period). 20 Hz: on a line losing most frames, enough of them still get through.
    odometry_period_s: float = 0.05
    sensor_period_s: float = 0.1
    battery_period_s: float = 1.0
    # No valid frame from the host for this long: motors off (the PIC's own watchdog).
    host_timeout_s: float = 0.5
    # The host back within this (from its last frame): the held setpoint queue goes on.
    host_hold_s: float = 2.0
    # Obstacles per OBSTACLES frame: short frames get through a noisy line.
    obstacles_per_frame: int = 1
    # Raw ranges per RANGES frame (each frame with the scan's pose: 25 bytes of payload).
    ranges_per_frame: int = 4


class PicFirmware:
    def __init__(self, world: World, params: FirmwareParams | None = None) -> None:
        self.world = world
        self.params = params or FirmwareParams()
        self.decoder = FrameDecoder()
        self.receiver = CommandReceiver()
        self.acted: list[p.Payload] = []  # every command acted on, for tests and benches
        self.record_acted = False
        self._last_host_s: float | None = None
        self.host_lost = False
        self.watchdog_stops = 0
        self.resumed = 0  # held queues taken up again when the host came back
        self.refused_poses = 0  # SET_POSE into an obstacle of the emulated world: ignored
        self._held: list[QueuedSetpoint] = []  # the queue paused while the host is silent
        self._next = {"odometry": 0.0, "sensors": 0.0, "battery": 0.0}
        self._bumpers: tuple[bool, ...] | None = None
        self._start_s: float | None = None
        self._hello_due = True
        self._scan = 0
        self._range_scan = 0
        # The host's collision monitor (SPEED_LIMIT) and the bumpers, between the
        # firmware's controller and its motors: never the turn, only the speed into
        # what is there. Kept until the next SPEED_LIMIT or a power cycle.
        self.speed_limit = p.SpeedLimit(None, None)
        self.limited_steps = 0  # motor steps the limit or a bumper cut
        world.robot.velocity_guard = self._guard

    def reset(self) -> None:
        """A power cycle: forget the link, stop, say HELLO."""
        self.receiver.reset()
        self.decoder = FrameDecoder()
        self.world.robot.stop()
        self._held = []
        self._hello_due = True
        self.speed_limit = p.SpeedLimit(None, None)

    # ----- host -> PIC ----------------------------------------------------
    def receive(self, data: bytes, now_s: float) -> list[bytes]:
        """Bytes read from the line; returns the frames to write back: one ACK for the
        sequenced frames that came together. An ACK is the whole state (cumulative,
        plus what is held), so the last one says all the others would: a burst of
        commands costs one ACK, not one each, on a line the telemetry shares (one
        each, a flood of commands filled the line back with ACKs, their round trip
        grew and the resends fed the flood)."""
        answer: p.Ack | None = None
        for frame in self.decoder.feed(data):
            if self.host_lost:
                self.host_lost = False
                held, self._held = self._held, []
                last = self._last_host_s
                if held and last is not None and now_s - last <= self.params.host_hold_s:
                    self._resume(held)
            self._last_host_s = now_s
            acted, ack = self.receiver.on_frame(frame)
            for command in acted:
                self._act(command)
            if ack is not None:
                answer = ack
        if answer is None:
            return []
        return [Frame(seq=0, type=p.ACK, payload=answer.pack()).encode()]

    def _act(self, command: p.Payload) -> None:
        robot = self.world.robot
        if self.record_acted:
            self.acted.append(command)
        if isinstance(command, p.Sync | p.Stop):
            robot.stop()
        elif isinstance(command, p.Setpoints):
            points = [(s.x_m, s.y_m, s.max_speed_m_s) for s in command.points]
            first = command.first_index  # a batch split over several frames
            self._enqueue(
                command.batch_id, range(first, first + len(points)), points, command.replace
            )
        elif isinstance(command, p.Velocity):
            robot.command_velocity(command.linear_m_s, command.angular_rad_s)
        elif isinstance(command, p.Teleop):
            robot.command_teleop(TELEOP_NAMES[command.move], command.speed_fraction)
        elif isinstance(command, p.SpeedLimit):
            self.speed_limit = command
        elif isinstance(command, p.SetPose):
            try:
                self.world.set_pose(Pose(command.x_m, command.y_m, command.yaw_rad))
            except ValueError:
                # A PIC knows no map and would take any pose; the emulation, moving its
                # body there, cannot put it inside an obstacle: it keeps the old pose.
                self.refused_poses += 1

    def _guard(self, linear_m_s: float, angular_rad_s: float) -> tuple[float, float]:
        """The motors' speed: the host's limit, and a pressed bumper holds the motion
        into it (front: forward, back: backward); moving away is always allowed."""
        forward, reverse = self.speed_limit.forward_m_s, self.speed_limit.reverse_m_s
        bumpers = self.world.bumpers
        if bumpers and bumpers[0]:
            forward = 0.0
        if len(bumpers) > 2 and bumpers[2]:
            reverse = 0.0
        v = linear_m_s
        if forward is not None and v > forward:
            v = forward
        elif reverse is not None and v < -reverse:
            v = -reverse
        if v != linear_m_s:
            self.limited_steps += 1
        return v, angular_rad_s

    def _enqueue(
        self,
        batch_id: int,
        indices: Sequence[int],
        points: list[tuple[float, float, float]],
        replace: bool,
    ) -> None:
        robot = self.world.robot
        robot.command_setpoints(points, batch_id=batch_id, replace=replace)
        for queued, index in zip(list(robot.queue)[-len(points) :], indices, strict=True):
            queued.index = index

    def _resume(self, held: list[QueuedSetpoint]) -> None:
        """The held queue again, batch by batch, with its own ids and indices."""
        self.resumed += 1
        for n, (batch_id, group) in enumerate(itertools.groupby(held, lambda q: q.batch_id)):
            items = list(group)
            points = [(q.x_m, q.y_m, q.max_speed_m_s) for q in items]
            self._enqueue(batch_id, [q.index for q in items], points, replace=n == 0)

    def scan_now(self) -> None:
        """The next tick sends a scan, due or not (time held for the planner's
        answer to one the line may have lost)."""
        self._next["sensors"] = 0.0

    # ----- time and PIC -> host -------------------------------------------
    def tick(self, now_s: float) -> list[bytes]:
        """Advance the world to `now_s` and return the telemetry frames due."""
        if self._start_s is None:
            self._start_s = now_s
        self.world.advance(max(0.0, now_s - self._start_s - self.world.time_s))
        frames: list[p.Payload] = []
        if self._hello_due:
            frames.append(p.Hello(VERSION))
            self._hello_due = False
        last = self._last_host_s
        robot = self.world.robot
        if last is not None and not self.host_lost and now_s - last > self.params.host_timeout_s:
            self.host_lost = True
            if robot.moving:
                self.watchdog_stops += 1
            self._held = list(robot.queue)
            robot.stop()
        if self._held and last is not None and now_s - last > self.params.host_hold_s:
            self._held = []  # silent too long: the plan is stale
        odometry_due = now_s >= self._next["odometry"]
        if odometry_due:
            self._next["odometry"] = now_s + self.params.odometry_period_s
            odom = self.world.odometry_pose
            t_ms = int(self.world.time_s * 1000)
            frames.append(p.Odometry(odom.x_m, odom.y_m, odom.yaw_rad, t_ms))
            if self._held:  # paused, not done
                head = self._held[0]
                frames.append(p.Progress(head.batch_id, head.index, len(self._held), False))
            else:
                prog = robot.progress()
                frames.append(p.Progress(prog.batch_id, prog.next_index, prog.remaining, prog.idle))
        if now_s >= self._next["sensors"]:
            self._next["sensors"] = now_s + self.params.sensor_period_s
            frames += self._obstacles()
            frames += self._ranges()
        bumpers = tuple(self.world.bumpers)
        if now_s >= self._next["battery"] or bumpers != self._bumpers:
            if now_s >= self._next["battery"]:
                self._next["battery"] = now_s + self.params.battery_period_s
                b = self.world.battery
                frames.append(p.BatteryState(b.fraction, b.voltage_v, b.charging))
            self._bumpers = bumpers
            frames.append(p.BumperState(bumpers))
        out = [Frame(seq=0, type=p.TYPE_OF[type(f)], payload=f.pack()).encode() for f in frames]
        if odometry_due and self.receiver.synced:  # the ACK state again: a lost ACK repaired
            ack = self.receiver.ack().pack()
            out.insert(0, Frame(seq=p.ACK_REPEAT, type=p.ACK, payload=ack).encode())
        return out

    def _obstacles(self) -> list[p.Payload]:
        """This scan's sensed obstacles, in the odometry frame (what the PIC believes), in parts."""
        found = [
            p.Obstacle(ob.x_m, ob.y_m, ob.radius_m)
            for ob in self.world.sensed_obstacles()[: p.MAX_OBSTACLES_PER_SCAN]
        ]
        n = max(1, min(p.MAX_OBSTACLES_PER_FRAME, self.params.obstacles_per_frame))
        parts = [tuple(found[i : i + n]) for i in range(0, len(found), n)] or [()]
        self._scan = (self._scan + 1) & 0xFF
        return [p.Obstacles(self._scan, i, len(parts), part) for i, part in enumerate(parts)]

    def _ranges(self) -> list[p.Payload]:
        """The same scan's raw readings (ring order, None: no echo) with the odometry
        pose it was taken at, in parts of `ranges_per_frame`."""
        readings = self.world.scan()[: p.MAX_RING_SENSORS]
        values = tuple(r.range_m if r.hit else None for r in readings)
        n = max(1, min(p.MAX_RANGES_PER_FRAME, self.params.ranges_per_frame))
        starts = list(range(0, len(values), n)) or [0]
        odom = self.world.odometry_pose
        self._range_scan = (self._range_scan + 1) & 0xFF
        return [
            p.Ranges(
                self._range_scan,
                i,
                len(starts),
                first,
                odom.x_m,
                odom.y_m,
                odom.yaw_rad,
                values[first : first + n],
            )
            for i, first in enumerate(starts)
        ]
