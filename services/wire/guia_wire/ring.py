"""The robot's range ring, as both ends of the line know it.

A RANGES frame (proto/SERIAL.md) carries one number per sensor, in ring
order: which sensor it is, where it looks, how far and how wide, is
configuration the PIC and the host share, never sent. The defaults live
here, once: the simulator's world (and so the emulated PIC) builds its ring
from them, and the bridge gives them to `sensors/range`; a robot with
another ring passes the same flags to both ends.

Order: the ultrasonic sensors first, evenly spaced from the front
(bearing 0, counter-clockwise), then the infrared ones, offset by half a
step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

ULTRASONIC = "ultrasonic"
INFRARED = "infrared"


@dataclass(frozen=True)
class RingSensor:
    kind: str  # ULTRASONIC or INFRARED
    bearing_rad: float  # robot frame, 0 ahead, counter-clockwise
    max_range_m: float  # from the rim
    beam_width_rad: float


@dataclass(frozen=True)
class RingConfig:
    """The seed's ring: 8 ultrasonic (radio_sensores 200 cm, a wide cone), 8 infrared."""

    ultrasonic_count: int = 8
    ultrasonic_range_m: float = 2.0
    ultrasonic_beam_rad: float = 0.35
    infrared_count: int = 8
    infrared_range_m: float = 0.8
    infrared_beam_rad: float = 0.05

    def sensors(self) -> list[RingSensor]:
        """Every sensor in ring order; ValueError for a range <= 0 or a negative width."""
        if self.ultrasonic_count < 0 or self.infrared_count < 0:
            raise ValueError("sensor counts must be >= 0")
        ring: list[RingSensor] = []
        for i in range(self.ultrasonic_count):
            bearing = 2 * math.pi * i / self.ultrasonic_count
            ring.append(
                RingSensor(ULTRASONIC, bearing, self.ultrasonic_range_m, self.ultrasonic_beam_rad)
            )
        for i in range(self.infrared_count):
            bearing = 2 * math.pi * (i + 0.5) / self.infrared_count
            ring.append(
                RingSensor(INFRARED, bearing, self.infrared_range_m, self.infrared_beam_rad)
            )
        for sensor in ring:
            if sensor.max_range_m <= 0 or sensor.beam_width_rad < 0:
                raise ValueError(f"sensor {sensor.kind}: range must be > 0 and beam width >= 0")
        return ring
