"""NiCd battery model: drains with time and distance, charges at the station."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class BatteryParams:
    initial_fraction: float = 1.0
    drain_per_s: float = 1.0e-4  # idle electronics: about 2.8 h from full
    drain_per_m: float = 5.0e-4  # motors: about 2 km from full
    charge_per_s: float = 1.0e-3  # about 17 min from empty to full
    cells: int = 10  # NiCd cells in series: 1.0 V empty .. 1.4 V full each
    charger_x_m: float = 1.0
    charger_y_m: float = 1.0
    charger_radius_m: float = 0.30

    def validate(self) -> None:
        if not 0.0 <= self.initial_fraction <= 1.0:
            raise ValueError("battery_initial_fraction must be in [0, 1]")
        for name in ("drain_per_s", "drain_per_m", "charge_per_s", "charger_radius_m"):
            if getattr(self, name) < 0:
                raise ValueError(f"battery parameter {name} must be >= 0")


class Battery:
    def __init__(self, params: BatteryParams) -> None:
        params.validate()
        self.params = params
        self.fraction = params.initial_fraction
        self.charging = False
        self.charges = 0  # times the robot started charging

    @property
    def voltage_v(self) -> float:
        return self.params.cells * (1.0 + 0.4 * self.fraction)

    def at_charger(self, x_m: float, y_m: float) -> bool:
        p = self.params
        return math.hypot(x_m - p.charger_x_m, y_m - p.charger_y_m) <= p.charger_radius_m

    def step(self, dt_s: float, distance_m: float, x_m: float, y_m: float) -> bool:
        """Advance; returns True when `charging` changed."""
        p = self.params
        charging = self.at_charger(x_m, y_m)
        changed = charging != self.charging
        if charging and not self.charging:
            self.charges += 1
        self.charging = charging
        if charging:
            self.fraction = min(1.0, self.fraction + p.charge_per_s * dt_s)
        else:
            self.fraction = max(
                0.0, self.fraction - p.drain_per_s * dt_s - p.drain_per_m * distance_m
            )
        return changed
