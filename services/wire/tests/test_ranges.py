"""RANGES (0x88): the raw range ring over the line, its codec, the host's assembly, the
ring both ends share, and what a damaged line does to it."""

from __future__ import annotations

import math
import random

import pytest
from guia_wire import protocol as p
from guia_wire.faults import FaultConfig, FaultInjector
from guia_wire.framing import OVERHEAD, Frame, FrameDecoder
from guia_wire.ring import INFRARED, ULTRASONIC, RingConfig


def scan_parts(scan: int, values: list[float | None], per_frame: int) -> list[p.Ranges]:
    starts = list(range(0, len(values), per_frame))
    return [
        p.Ranges(
            scan, i, len(starts), first, 1.5, -2.25, 3.0, tuple(values[first : first + per_frame])
        )
        for i, first in enumerate(starts)
    ]


def test_ranges_round_trip_to_the_millimetre():
    msg = p.Ranges(7, 1, 4, 4, 12.3456, -0.0004, -3.14159, (0.0, 1.2345, None, 65.534))
    back = p.decode_payload(p.RANGES, msg.pack())
    assert isinstance(back, p.Ranges)
    assert (back.scan, back.part, back.parts, back.first) == (7, 1, 4, 4)
    assert (back.x_m, back.y_m, back.yaw_rad) == (12.346, 0.0, -3.142)
    assert back.ranges_m == (0.0, 1.234, None, 65.534)  # 1.2345 rounds to even
    # Longer than a u16 of millimetres allows: the last value that is not "no echo".
    assert p.Ranges(ranges_m=(100.0,)).pack()[-2:] == (0xFFFE).to_bytes(2, "little")
    assert len(msg.pack()) == 17 + 2 * 4  # the header, 2 bytes a sensor


@pytest.mark.parametrize(
    ("payload", "message"),
    [
        (b"\x00" * 16, "RANGES: 16 bytes, shorter than its header"),
        (bytes([0, 0, 1, 0, 2]) + b"\x00" * 12 + b"\x00\x00", "RANGES: 19 bytes for 2 ranges"),
        (bytes([0, 1, 1, 0, 0]) + b"\x00" * 12, "RANGES: part 1 of 1"),
        (bytes([0, 0, 1, 250, 8]) + b"\x00" * 12 + b"\x00" * 16, "sensors 250\\+8"),
        (
            bytes([0, 0, 1, 0, 0]) + b"\x00" * 8 + (4000).to_bytes(4, "little", signed=True),
            "yaw 4000 mrad",
        ),
    ],
)
def test_bad_ranges_payloads_are_refused(payload, message):
    with pytest.raises(p.PayloadError, match=message):
        p.decode_payload(p.RANGES, payload)


def test_the_assembler_gives_whole_scans_and_what_came_of_broken_ones():
    values = [0.5, None, 1.0, 2.0, 0.3, 0.31, None, 0.7, 0.1]
    assembler = p.RangeAssembler()
    got = []
    for part in scan_parts(1, values, 4):
        got += assembler.feed(part)
    [whole] = got
    assert whole.ranges_m == dict(enumerate(values))
    assert (whole.x_m, whole.y_m, whole.yaw_rad) == (1.5, -2.25, 3.0)
    # A part lost: the scan goes out at the next frame that is not one of its parts,
    # with the sensors that came; a duplicate of a given-out part is ignored.
    parts = scan_parts(2, values, 4)
    assert assembler.feed(parts[0]) == [] and assembler.feed(parts[2]) == []
    [broken] = assembler.feed(p.Odometry(0, 0, 0, 1))
    assert sorted(broken.ranges_m) == [0, 1, 2, 3, 8]
    assert assembler.feed(parts[1]) == []
    assert assembler.feed(p.Odometry(0, 0, 0, 2)) == []
    # The next scan starting ends the one before.
    assert assembler.feed(scan_parts(3, values, 4)[0]) == []
    [early] = assembler.feed(scan_parts(4, values, 4)[1])
    assert sorted(early.ranges_m) == [0, 1, 2, 3]


def test_the_ring_is_the_seeds_and_in_ring_order():
    ring = RingConfig().sensors()
    assert [s.kind for s in ring] == [ULTRASONIC] * 8 + [INFRARED] * 8
    assert ring[0].bearing_rad == 0.0 and ring[2].bearing_rad == pytest.approx(math.pi / 2)
    assert ring[8].bearing_rad == pytest.approx(math.pi / 8)
    assert (ring[0].max_range_m, ring[8].max_range_m) == (2.0, 0.8)
    with pytest.raises(ValueError, match="range must be > 0"):
        RingConfig(infrared_range_m=0.0).sensors()


@pytest.mark.parametrize(
    ("faults", "some", "whole"),
    [
        # The fault tests' line: most 34-byte frames lost, a part of a scan in three.
        ((0.05, 0.02, 0.01), 150, 0),
        # A fair line: four scans in ten whole, nearly every one in part.
        ((0.005, 0.002, 0.0), 950, 250),
    ],
)
def test_ranges_survive_a_damaged_line_and_the_bad_ones_are_dropped_and_counted(
    faults, some, whole
):
    """Corrupted, dropped and duplicated bytes: no reading that was not sent, every
    bad frame counted, and the sensors that came given out."""
    rng = random.Random(17)
    injector = FaultInjector(FaultConfig(*faults), random.Random(3))
    decoder, assembler = FrameDecoder(), p.RangeAssembler()
    sent: dict[int, list[float | None]] = {}
    got = []
    for scan in range(1000):
        values = [rng.choice([None, round(rng.uniform(0, 2), 3)]) for _ in range(16)]
        sent[scan % 256] = values
        parts = scan_parts(scan % 256, values, 4)
        wire = b"".join(Frame(0, p.RANGES, part.pack()).encode() for part in parts)
        wire += Frame(0, p.ODOMETRY, p.Odometry(0, 0, 0, scan).pack()).encode()
        for frame in decoder.feed(injector.apply(wire)):
            try:
                msg = p.decode_payload(frame.type, frame.payload)
            except p.PayloadError:
                continue
            for assembled in assembler.feed(msg):
                # Every reading that came is the one sent, to the millimetre.
                values_sent = sent[assembled.scan]
                assert all(values_sent[i] == r for i, r in assembled.ranges_m.items())
                got.append(assembled)
    assert decoder.stats.corrupt > 0 and injector.stats.corrupted > 0
    assert decoder.stats.corrupt >= injector.stats.corrupted // 3  # each hit one frame at most
    assert len(got) > some
    assert sum(len(assembled.ranges_m) == 16 for assembled in got) >= whole


def test_the_link_budget_at_115200_baud():
    """What the PIC sends at its periods with the default ring (16 sensors, 4 a frame)
    and a scan of 8 obstacles, against the 11 520 bytes/s of 115200 baud 8N1."""
    ranges = sum(len(part.pack()) + OVERHEAD for part in scan_parts(0, [1.0] * 16, 4))
    assert ranges == 4 * (17 + 8 + OVERHEAD) == 136
    per_s = 10 * ranges  # RANGES at 0.1 s
    assert per_s == 1360
    odometry = len(p.Odometry(0, 0, 0, 0).pack()) + OVERHEAD
    progress = len(p.Progress(0, 0, 0, False).pack()) + OVERHEAD
    ack = len(p.Ack(0).pack()) + OVERHEAD
    obstacle = len(p.Obstacles(0, 0, 1, (p.Obstacle(0, 0, 0),)).pack()) + OVERHEAD
    total = 20 * (odometry + progress + ack) + 10 * 8 * obstacle + per_s + 20
    assert total < 0.5 * 115200 / 10
