"""Payloads of the serial protocol (proto/SERIAL.md): fixed-point, little-endian.

Lengths: millimetres, angles: milliradians, speeds: mm/s and mrad/s. Each
type has one dataclass with `pack()` and a `unpack(payload)` that checks the
length and ranges and raises PayloadError: a frame with a good CRC but a
payload that does not fit its type is dropped as corrupt, never acted on.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field
from typing import Any

# Down: host -> PIC. Sequenced (acked, resent) except HEARTBEAT.
SYNC = 0x01
SETPOINTS = 0x02
VELOCITY = 0x03
TELEOP = 0x04
STOP = 0x05
SET_POSE = 0x06
HEARTBEAT = 0x07
SPEED_LIMIT = 0x08
# Up: PIC -> host. Never acked (the next one replaces a lost one).
ACK = 0x81
ODOMETRY = 0x82
PROGRESS = 0x83
OBSTACLES = 0x84
BATTERY = 0x85
BUMPERS = 0x86
HELLO = 0x87
RANGES = 0x88

SEQUENCED = {SYNC, SETPOINTS, VELOCITY, TELEOP, STOP, SET_POSE, SPEED_LIMIT}
# The header `seq` of an ACK the PIC repeats on its own period (its ACK state, not
# the answer to a frame just received: no round-trip sample). Other ACKs: 0.
ACK_REPEAT = 1
MAX_SETPOINTS_PER_FRAME = 20
MAX_OBSTACLES_PER_FRAME = 19  # 4 + 19 x 12 bytes <= 240
MAX_OBSTACLES_PER_SCAN = 30
MAX_RANGES_PER_FRAME = 64  # 17 + 64 x 2 bytes <= 240
MAX_RING_SENSORS = 256  # `first` is a u8
NO_ECHO_MM = 0xFFFF
NO_LIMIT_MM_S = 0xFFFF


class PayloadError(ValueError):
    pass


def _unpack(fmt: str, payload: bytes, what: str) -> tuple:
    if len(payload) != struct.calcsize(fmt):
        raise PayloadError(f"{what}: {len(payload)} bytes, expected {struct.calcsize(fmt)}")
    return struct.unpack(fmt, payload)


def _mm(value_m: float, lo: int = -(2**31), hi: int = 2**31 - 1) -> int:
    if not math.isfinite(value_m):
        raise ValueError(f"{value_m} is not finite")
    return max(lo, min(hi, round(value_m * 1000.0)))


@dataclass(frozen=True)
class Sync:
    """First command after (re)connecting: the PIC drops its queue, expects seq+1 next,
    and stamps every ACK with `session` so the host can ignore ACKs from before."""

    session: int = 1

    def pack(self) -> bytes:
        return struct.pack("<B", self.session)

    @staticmethod
    def unpack(payload: bytes) -> Sync:
        (session,) = _unpack("<B", payload, "SYNC")
        if session == 0:
            raise PayloadError("SYNC: session 0 is reserved (unsynced)")
        return Sync(session)


@dataclass(frozen=True)
class Setpoint:
    x_m: float
    y_m: float
    max_speed_m_s: float


@dataclass(frozen=True)
class Setpoints:
    batch_id: int
    first_index: int
    replace: bool
    points: tuple[Setpoint, ...]

    def pack(self) -> bytes:
        if len(self.points) > MAX_SETPOINTS_PER_FRAME:
            raise ValueError(f"{len(self.points)} setpoints > {MAX_SETPOINTS_PER_FRAME} per frame")
        head = struct.pack(
            "<IHBB",
            self.batch_id & 0xFFFFFFFF,
            self.first_index,
            int(self.replace),
            len(self.points),
        )
        body = b"".join(
            struct.pack("<iiH", _mm(p.x_m), _mm(p.y_m), _mm(p.max_speed_m_s, 0, 0xFFFF))
            for p in self.points
        )
        return head + body

    @staticmethod
    def unpack(payload: bytes) -> Setpoints:
        if len(payload) < 8:
            raise PayloadError(f"SETPOINTS: {len(payload)} bytes, shorter than its header")
        batch_id, first, flags, count = struct.unpack_from("<IHBB", payload)
        if flags > 1 or count > MAX_SETPOINTS_PER_FRAME or len(payload) != 8 + 10 * count:
            raise PayloadError(f"SETPOINTS: flags {flags}, count {count}, {len(payload)} bytes")
        points = tuple(
            Setpoint(x / 1000.0, y / 1000.0, v / 1000.0)
            for x, y, v in struct.iter_unpack("<iiH", payload[8:])
        )
        return Setpoints(batch_id, first, bool(flags), points)


@dataclass(frozen=True)
class Velocity:
    linear_m_s: float
    angular_rad_s: float

    def pack(self) -> bytes:
        return struct.pack(
            "<hh", _mm(self.linear_m_s, -32768, 32767), _mm(self.angular_rad_s, -32768, 32767)
        )

    @staticmethod
    def unpack(payload: bytes) -> Velocity:
        v, w = _unpack("<hh", payload, "VELOCITY")
        return Velocity(v / 1000.0, w / 1000.0)


@dataclass(frozen=True)
class Teleop:
    move: int  # base.v1.TeleopMove value, 1..9
    speed_fraction: float  # (0, 1]

    def pack(self) -> bytes:
        return struct.pack("<BB", self.move, max(1, min(255, round(self.speed_fraction * 255))))

    @staticmethod
    def unpack(payload: bytes) -> Teleop:
        move, speed = _unpack("<BB", payload, "TELEOP")
        if not 1 <= move <= 9 or speed == 0:
            raise PayloadError(f"TELEOP: move {move}, speed {speed}")
        return Teleop(move, speed / 255.0)


@dataclass(frozen=True)
class Stop:
    def pack(self) -> bytes:
        return b""

    @staticmethod
    def unpack(payload: bytes) -> Stop:
        _unpack("<", payload, "STOP")
        return Stop()


@dataclass(frozen=True)
class SetPose:
    x_m: float
    y_m: float
    yaw_rad: float

    def pack(self) -> bytes:
        return struct.pack("<iii", _mm(self.x_m), _mm(self.y_m), _mm(self.yaw_rad))

    @staticmethod
    def unpack(payload: bytes) -> SetPose:
        x, y, yaw = _unpack("<iii", payload, "SET_POSE")
        return SetPose(x / 1000.0, y / 1000.0, yaw / 1000.0)


@dataclass(frozen=True)
class SpeedLimit:
    """The host's collision monitor: the PIC drives forward at most `forward_m_s`
    and backward at most `reverse_m_s` whatever it follows (turning is never
    capped); None: no limit. Kept until the next one or a power cycle."""

    forward_m_s: float | None
    reverse_m_s: float | None

    def pack(self) -> bytes:
        def mm(v: float | None) -> int:
            return NO_LIMIT_MM_S if v is None else _mm(v, 0, NO_LIMIT_MM_S - 1)

        return struct.pack("<HH", mm(self.forward_m_s), mm(self.reverse_m_s))

    @staticmethod
    def unpack(payload: bytes) -> SpeedLimit:
        fwd, rev = _unpack("<HH", payload, "SPEED_LIMIT")
        return SpeedLimit(
            None if fwd == NO_LIMIT_MM_S else fwd / 1000.0,
            None if rev == NO_LIMIT_MM_S else rev / 1000.0,
        )


@dataclass(frozen=True)
class Heartbeat:
    def pack(self) -> bytes:
        return b""

    @staticmethod
    def unpack(payload: bytes) -> Heartbeat:
        _unpack("<", payload, "HEARTBEAT")
        return Heartbeat()


@dataclass(frozen=True)
class Ack:
    """`next_expected`: every seq before it was acted on. `held`: bit i set means
    next_expected+1+i arrived and waits for the gap. `session`: that of the last
    SYNC, 0 when the PIC is not synchronised (it wants a SYNC)."""

    next_expected: int
    held: int = 0
    session: int = 0

    @property
    def unsynced(self) -> bool:
        return self.session == 0

    def pack(self) -> bytes:
        return struct.pack("<BIB", self.next_expected, self.held, self.session)

    @staticmethod
    def unpack(payload: bytes) -> Ack:
        nxt, held, session = _unpack("<BIB", payload, "ACK")
        return Ack(nxt, held, session)


@dataclass(frozen=True)
class Odometry:
    x_m: float
    y_m: float
    yaw_rad: float
    pic_time_ms: int

    def pack(self) -> bytes:
        yaw = math.remainder(self.yaw_rad, 2 * math.pi)
        return struct.pack(
            "<iiiI", _mm(self.x_m), _mm(self.y_m), _mm(yaw), self.pic_time_ms & 0xFFFFFFFF
        )

    @staticmethod
    def unpack(payload: bytes) -> Odometry:
        x, y, yaw, t = _unpack("<iiiI", payload, "ODOMETRY")
        if abs(yaw) > 3142:
            raise PayloadError(f"ODOMETRY: yaw {yaw} mrad outside [-pi, pi]")
        return Odometry(x / 1000.0, y / 1000.0, yaw / 1000.0, t)


@dataclass(frozen=True)
class Progress:
    batch_id: int
    next_index: int
    remaining: int
    idle: bool

    def pack(self) -> bytes:
        return struct.pack(
            "<IHHB",
            self.batch_id & 0xFFFFFFFF,
            self.next_index,
            min(self.remaining, 0xFFFF),
            int(self.idle),
        )

    @staticmethod
    def unpack(payload: bytes) -> Progress:
        batch, nxt, rem, idle = _unpack("<IHHB", payload, "PROGRESS")
        if idle > 1:
            raise PayloadError(f"PROGRESS: idle flag {idle}")
        return Progress(batch, nxt, rem, bool(idle))


@dataclass(frozen=True)
class Obstacle:
    """Odometry frame (the one ODOMETRY reports the pose in): where the PIC believes it is."""

    x_m: float
    y_m: float
    radius_m: float
    track_id: int = 0


@dataclass(frozen=True)
class Obstacles:
    """Part `part` (0-based) of `parts` of scan `scan` (a counter, mod 256).

    A scan goes as several short frames: at a per-byte error rate a frame's
    odds fall with its length, and each obstacle is placed on its own (no
    pose from another frame needed), so whatever part arrives is good.
    """

    scan: int = 0
    part: int = 0
    parts: int = 1
    obstacles: tuple[Obstacle, ...] = field(default_factory=tuple)

    def pack(self) -> bytes:
        items = self.obstacles[:MAX_OBSTACLES_PER_FRAME]
        body = b"".join(
            struct.pack(
                "<iiHH",
                _mm(o.x_m),
                _mm(o.y_m),
                _mm(o.radius_m, 0, 0xFFFF),
                o.track_id & 0xFFFF,
            )
            for o in items
        )
        head = struct.pack("<BBBB", self.scan & 0xFF, self.part, self.parts, len(items))
        return head + body

    @staticmethod
    def unpack(payload: bytes) -> Obstacles:
        if len(payload) < 4:
            raise PayloadError(f"OBSTACLES: {len(payload)} bytes")
        scan, part, parts, count = struct.unpack_from("<BBBB", payload)
        if count > MAX_OBSTACLES_PER_FRAME or len(payload) != 4 + 12 * count:
            raise PayloadError(f"OBSTACLES: {len(payload)} bytes for {count} obstacles")
        if not part < parts:
            raise PayloadError(f"OBSTACLES: part {part} of {parts}")
        return Obstacles(
            scan,
            part,
            parts,
            tuple(
                Obstacle(x / 1000.0, y / 1000.0, r / 1000.0, i)
                for x, y, r, i in struct.iter_unpack("<iiHH", payload[4:])
            ),
        )


class ScanAssembler:
    """Whole scans from OBSTACLES parts, for the host.

    A scan is given out when all its parts are in, or, with the parts that
    came, at the first frame that is not one of its parts (the PIC writes a
    scan's parts back to back, so anything after them means the rest was
    lost). Parts of a scan already given out (line duplicates) are ignored.

    A part that did not come is filled with the last one of that index, if
    it is no older than `hold_s` (and the scan has that many parts): on a
    line that loses most frames a scan is rarely whole, and a consumer that
    takes each scan as what is there (the brain choosing which way to
    escape) must not find the table ahead missing from it. The obstacles are
    in the odometry frame, so a held one stays where it was; only a moving
    one lags, by at most `hold_s` (until a frame of its index gets through).
    3 s: with 5 % of the bytes corrupted and 2 % dropped, one 23-byte frame
    in five gets through, so a part goes 3 s (30 scans) unseen 0.2 % of the
    time; at 1 s, 12 %, and a scan of eight was whole only a third of the time.
    """

    def __init__(self, hold_s: float = 3.0) -> None:
        self.hold_s = hold_s
        self._scan: int | None = None
        self._parts: dict[int, tuple[Obstacle, ...]] = {}
        self._count = 0
        self._done: int | None = None
        self._last: dict[int, tuple[float, tuple[Obstacle, ...]]] = {}  # index -> (t, part)

    def feed(self, msg: Payload, now_s: float) -> list[tuple[Obstacle, ...]]:
        """Every telemetry frame, in order; returns the scans completed by it."""
        out = []
        if not isinstance(msg, Obstacles):
            if self._scan is not None:
                out.append(self._take(now_s))
            return out
        if msg.scan == self._done:
            return out
        if self._scan is not None and msg.scan != self._scan:
            out.append(self._take(now_s))
        self._scan, self._count = msg.scan, msg.parts
        self._parts[msg.part] = msg.obstacles
        if len(self._parts) >= msg.parts:
            out.append(self._take(now_s))
        return out

    def _take(self, now_s: float) -> tuple[Obstacle, ...]:
        for index, part in self._parts.items():
            self._last[index] = (now_s, part)
        self._last = {
            i: (t, part)
            for i, (t, part) in self._last.items()
            if i < self._count and now_s - t <= self.hold_s
        }
        found = tuple(o for i in sorted(self._last) for o in self._last[i][1])
        self._done, self._scan, self._parts = self._scan, None, {}
        return found


@dataclass(frozen=True)
class Ranges:
    """Part `part` (0-based) of `parts` of range scan `scan` (a counter, mod 256):
    the raw readings of sensors `first`, `first + 1`, ... in ring order
    (`guia_wire.ring`), in metres from the rim, None where no echo came, and the
    odometry pose the scan was taken at (each part stands on its own).
    """

    scan: int = 0
    part: int = 0
    parts: int = 1
    first: int = 0
    x_m: float = 0.0
    y_m: float = 0.0
    yaw_rad: float = 0.0
    ranges_m: tuple[float | None, ...] = field(default_factory=tuple)

    def pack(self) -> bytes:
        if len(self.ranges_m) > MAX_RANGES_PER_FRAME:
            raise ValueError(f"{len(self.ranges_m)} ranges > {MAX_RANGES_PER_FRAME} per frame")
        yaw = math.remainder(self.yaw_rad, 2 * math.pi)
        head = struct.pack(
            "<BBBBBiii",
            self.scan & 0xFF,
            self.part,
            self.parts,
            self.first,
            len(self.ranges_m),
            _mm(self.x_m),
            _mm(self.y_m),
            _mm(yaw),
        )
        body = b"".join(
            struct.pack("<H", NO_ECHO_MM if r is None else _mm(r, 0, NO_ECHO_MM - 1))
            for r in self.ranges_m
        )
        return head + body

    @staticmethod
    def unpack(payload: bytes) -> Ranges:
        if len(payload) < 17:
            raise PayloadError(f"RANGES: {len(payload)} bytes, shorter than its header")
        scan, part, parts, first, count, x, y, yaw = struct.unpack_from("<BBBBBiii", payload)
        if count > MAX_RANGES_PER_FRAME or len(payload) != 17 + 2 * count:
            raise PayloadError(f"RANGES: {len(payload)} bytes for {count} ranges")
        if not part < parts or first + count > MAX_RING_SENSORS:
            raise PayloadError(f"RANGES: part {part} of {parts}, sensors {first}+{count}")
        if abs(yaw) > 3142:
            raise PayloadError(f"RANGES: yaw {yaw} mrad outside [-pi, pi]")
        ranges = tuple(
            None if mm == NO_ECHO_MM else mm / 1000.0
            for (mm,) in struct.iter_unpack("<H", payload[17:])
        )
        return Ranges(scan, part, parts, first, x / 1000.0, y / 1000.0, yaw / 1000.0, ranges)


@dataclass(frozen=True)
class RangeScan:
    """A range scan as the host puts it together: the readings that came, by sensor
    index (None: no echo), and the odometry pose it was taken at."""

    scan: int
    x_m: float
    y_m: float
    yaw_rad: float
    ranges_m: dict[int, float | None]


class RangeAssembler:
    """Whole range scans from RANGES parts, for the host.

    As `ScanAssembler`: a scan is given out when all its parts are in, or with
    the parts that came at the first frame that is not one of them (the PIC
    writes a scan's parts back to back); parts of a scan already given out are
    ignored. Unlike obstacles, a lost part is not filled from an older scan: raw
    readings belong to the pose they were taken at, and a consumer (the
    localizer) takes the sensors that are there.
    """

    def __init__(self) -> None:
        self._parts: dict[int, Ranges] = {}
        self._scan: int | None = None
        self._done: int | None = None

    def feed(self, msg: Payload) -> list[RangeScan]:
        """Every telemetry frame, in order; returns the scans completed by it."""
        out = []
        if not isinstance(msg, Ranges):
            if self._scan is not None:
                out.append(self._take())
            return out
        if msg.scan == self._done:
            return out
        if self._scan is not None and msg.scan != self._scan:
            out.append(self._take())
        self._scan = msg.scan
        self._parts[msg.part] = msg
        if len(self._parts) >= msg.parts:
            out.append(self._take())
        return out

    def _take(self) -> RangeScan:
        parts = [self._parts[i] for i in sorted(self._parts)]
        ranges: dict[int, float | None] = {}
        for part in parts:
            for k, value in enumerate(part.ranges_m):
                ranges[part.first + k] = value
        head = parts[0]
        self._done, self._scan, self._parts = self._scan, None, {}
        return RangeScan(head.scan, head.x_m, head.y_m, head.yaw_rad, ranges)


@dataclass(frozen=True)
class BatteryState:
    fraction: float
    voltage_v: float
    charging: bool

    def pack(self) -> bytes:
        return struct.pack(
            "<HHB",
            round(max(0.0, min(1.0, self.fraction)) * 1000),
            _mm(self.voltage_v, 0, 0xFFFF),
            int(self.charging),
        )

    @staticmethod
    def unpack(payload: bytes) -> BatteryState:
        permille, mv, charging = _unpack("<HHB", payload, "BATTERY")
        if permille > 1000 or charging > 1:
            raise PayloadError(f"BATTERY: {permille} permille, charging {charging}")
        return BatteryState(permille / 1000.0, mv / 1000.0, bool(charging))


@dataclass(frozen=True)
class BumperState:
    pressed: tuple[bool, ...]

    def pack(self) -> bytes:
        mask = sum(1 << i for i, p in enumerate(self.pressed) if p)
        return struct.pack("<BB", len(self.pressed), mask)

    @staticmethod
    def unpack(payload: bytes) -> BumperState:
        count, mask = _unpack("<BB", payload, "BUMPERS")
        if count > 8 or mask >> count:
            raise PayloadError(f"BUMPERS: count {count}, mask {mask:#x}")
        return BumperState(tuple(bool(mask >> i & 1) for i in range(count)))


@dataclass(frozen=True)
class Hello:
    """Sent at boot: the PIC wants a SYNC before it acts on commands."""

    version: int

    def pack(self) -> bytes:
        return struct.pack("<H", self.version)

    @staticmethod
    def unpack(payload: bytes) -> Hello:
        (version,) = _unpack("<H", payload, "HELLO")
        return Hello(version)


Payload = (
    Sync
    | Setpoints
    | Velocity
    | Teleop
    | Stop
    | SetPose
    | Heartbeat
    | SpeedLimit
    | Ack
    | Odometry
    | Progress
    | Obstacles
    | BatteryState
    | BumperState
    | Hello
    | Ranges
)

TYPES: dict[int, Any] = {
    SYNC: Sync,
    SETPOINTS: Setpoints,
    VELOCITY: Velocity,
    TELEOP: Teleop,
    STOP: Stop,
    SET_POSE: SetPose,
    HEARTBEAT: Heartbeat,
    SPEED_LIMIT: SpeedLimit,
    ACK: Ack,
    ODOMETRY: Odometry,
    PROGRESS: Progress,
    OBSTACLES: Obstacles,
    BATTERY: BatteryState,
    BUMPERS: BumperState,
    HELLO: Hello,
    RANGES: Ranges,
}
TYPE_OF: dict[Any, int] = {cls: code for code, cls in TYPES.items()}


def decode_payload(frame_type: int, payload: bytes) -> Payload:
    """The message in a CRC-checked frame; PayloadError if it does not fit its type."""
    cls = TYPES.get(frame_type)
    if cls is None:
        raise PayloadError(f"unknown frame type {frame_type:#04x}")
    return cls.unpack(payload)
