"""What the emulated PIC runs: the serial protocol on top of the simulator's world.

The world is `guia_sim`'s pure core (robot, sensors, visitors, battery), so a
tour driven through the bridge and a pty moves the same robot among the
same visitors as one driven through the simulator's direct keys. No serial
port here: bytes in, bytes out, time passed in (wall seconds, real time:
the PIC is hardware).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from guia_sim.robot import TELEOP_MOVES, Pose
from guia_sim.world import World

from . import protocol as p
from .framing import Frame, FrameDecoder
from .link import CommandReceiver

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
    odometry_period_s: float = 0.1
    sensor_period_s: float = 0.1
    battery_period_s: float = 1.0
    # No valid frame from the host for this long: motors off (the PIC's own watchdog).
    host_timeout_s: float = 0.5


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
        self._next = {"odometry": 0.0, "sensors": 0.0, "battery": 0.0}
        self._bumpers: tuple[bool, ...] | None = None
        self._start_s: float | None = None
        self._hello_due = True

    def reset(self) -> None:
        """A power cycle: forget the link, stop, say HELLO."""
        self.receiver.reset()
        self.decoder = FrameDecoder()
        self.world.robot.stop()
        self._hello_due = True

    # ----- host -> PIC ----------------------------------------------------
    def receive(self, data: bytes, now_s: float) -> list[bytes]:
        """Bytes read from the line; returns the frames to write back (ACKs)."""
        out = []
        for frame in self.decoder.feed(data):
            self._last_host_s = now_s
            if self.host_lost:
                self.host_lost = False
            acted, ack = self.receiver.on_frame(frame)
            for command in acted:
                self._act(command)
            if ack is not None:
                out.append(Frame(seq=0, type=p.ACK, payload=ack.pack()).encode())
        return out

    def _act(self, command: p.Payload) -> None:
        robot = self.world.robot
        if self.record_acted:
            self.acted.append(command)
        if isinstance(command, p.Sync | p.Stop):
            robot.stop()
        elif isinstance(command, p.Setpoints):
            points = [(s.x_m, s.y_m, s.max_speed_m_s) for s in command.points]
            robot.command_setpoints(points, batch_id=command.batch_id, replace=command.replace)
            if command.first_index:  # a batch split over several frames
                for queued in list(robot.queue)[-len(points) :]:
                    queued.index += command.first_index
        elif isinstance(command, p.Velocity):
            robot.command_velocity(command.linear_m_s, command.angular_rad_s)
        elif isinstance(command, p.Teleop):
            robot.command_teleop(TELEOP_NAMES[command.move], command.speed_fraction)
        elif isinstance(command, p.SetPose):
            self.world.set_pose(Pose(command.x_m, command.y_m, command.yaw_rad))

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
        if last is not None and not self.host_lost and now_s - last > self.params.host_timeout_s:
            self.host_lost = True
            if self.world.robot.moving:
                self.watchdog_stops += 1
            self.world.robot.stop()
        if now_s >= self._next["odometry"]:
            self._next["odometry"] = now_s + self.params.odometry_period_s
            odom = self.world.odometry_pose
            t_ms = int(self.world.time_s * 1000)
            frames.append(p.Odometry(odom.x_m, odom.y_m, odom.yaw_rad, t_ms))
            prog = self.world.robot.progress()
            frames.append(p.Progress(prog.batch_id, prog.next_index, prog.remaining, prog.idle))
        if now_s >= self._next["sensors"]:
            self._next["sensors"] = now_s + self.params.sensor_period_s
            frames.append(self._obstacles())
        bumpers = tuple(self.world.bumpers)
        if now_s >= self._next["battery"] or bumpers != self._bumpers:
            if now_s >= self._next["battery"]:
                self._next["battery"] = now_s + self.params.battery_period_s
                b = self.world.battery
                frames.append(p.BatteryState(b.fraction, b.voltage_v, b.charging))
            self._bumpers = bumpers
            frames.append(p.BumperState(bumpers))
        return [Frame(seq=0, type=p.TYPE_OF[type(f)], payload=f.pack()).encode() for f in frames]

    def _obstacles(self) -> p.Obstacles:
        """Sensed obstacles in the robot frame of the odometry pose (what the PIC knows)."""
        odom = self.world.odometry_pose
        c, s = math.cos(odom.yaw_rad), math.sin(odom.yaw_rad)
        items = []
        for ob in self.world.sensed_obstacles()[: p.MAX_OBSTACLES_PER_FRAME]:
            dx, dy = ob.x_m - odom.x_m, ob.y_m - odom.y_m
            items.append(p.Obstacle(c * dx + s * dy, -s * dx + c * dy, ob.radius_m))
        return p.Obstacles(tuple(items))
