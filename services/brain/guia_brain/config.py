"""The brain's parameters (seed Appendix B "cerebro" plus ours), SI units."""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, fields
from pathlib import Path

from .machine import DEFAULT_MACHINE
from .presentation_file import DEFAULT_PRESENTATIONS
from .services import DEFAULT_REQUIRED


@dataclass
class BrainConfig:
    # Seed `tiempo_accion_i` / `tiempo_accion_f`: the action and leave times of a
    # goal whose tour entry gives 0.
    action_time_start_s: float = 0.0
    action_time_end_s: float = 0.0
    goal_margin_m: float = 0.20
    arrival_estimate_error_s: float = 1.0
    # Seed `tiempo_ciclo`: period of the brain's watchdog check while navigating.
    cycle_s: float = 0.5
    battery_low_fraction: float = 0.25
    battery_full_fraction: float = 0.95
    charger_x_m: float = 1.0
    charger_y_m: float = 1.0
    teleop_timeout_s: float = 0.5
    robot_radius_m: float = 0.20
    teleop_min_clearance_m: float = 0.30
    teleop_cone_rad: float = math.radians(60)
    # Sound ids the brain says its state with (maps/*/sounds.xml).
    blocked_sound: str = "paso_por_favor"
    battery_sound: str = "bateria_baja"
    # Said when the localizer loses the robot (empty: none); the incident goes anyway.
    lost_sound: str = ""
    blocked_wait_s: float = 5.0
    max_blocked_attempts: int = 3
    escape_s: float = 1.5
    # Escape moves (back off, or spin when something is behind) at this teleop speed fraction.
    escape_speed_fraction: float = 0.5
    stuck_timeout_s: float = 20.0
    # Progress (Nav2's progress checker, on the remaining path rather than on
    # movement): the leg's remaining path length must fall by progress_min_m
    # within progress_window_s, or the blocked ladder starts.
    progress_min_m: float = 0.5
    progress_window_s: float = 30.0
    # The local planner STOPPED (something inside the robot zone) this long = blocked.
    stopped_grace_s: float = 3.0
    safety_reduce_percent: int = 50
    max_safety_reductions: int = 4
    sound_timeout_s: float = 2.0
    # An alarm the timer service has not sent this long after it was due (the
    # timer restarted and lost it) is handled by the brain itself.
    alarm_grace_s: float = 1.0
    # The services whose liveliness (alive/<name>) the brain watches: in its state
    # while missing, an incident when one goes or comes back; "a|b": either will do.
    required_services: str = DEFAULT_REQUIRED
    # A service gone this many times within the window is reported once, then not
    # again until it has stayed up a whole window.
    service_flap_count: int = 3
    service_flap_window_s: float = 60.0
    # A saved progress (the progress file) older than this (wall time) is not resumed.
    progress_max_age_s: float = 600.0
    # A resumed tour waits at most this long (mesh s) for the map, the global and the
    # local planner to be up, then goes on (or gives up without a tour).
    resume_wait_s: float = 30.0
    machine: str = str(DEFAULT_MACHINE)
    presentations: str = str(DEFAULT_PRESENTATIONS)

    def validate(self) -> None:
        for name in (
            "goal_margin_m",
            "cycle_s",
            "teleop_timeout_s",
            "robot_radius_m",
            "progress_min_m",
            "progress_window_s",
            "alarm_grace_s",
            "service_flap_window_s",
            "progress_max_age_s",
        ):
            if getattr(self, name) <= 0:
                raise ValueError(
                    f"--{name.replace('_', '-')} must be > 0 (got {getattr(self, name)})"
                )
        if not 0 <= self.battery_low_fraction < self.battery_full_fraction <= 1:
            raise ValueError(
                "need 0 <= --battery-low-fraction < --battery-full-fraction <= 1 "
                f"(got {self.battery_low_fraction}, {self.battery_full_fraction})"
            )
        if self.service_flap_count < 1:
            raise ValueError(f"--service-flap-count must be >= 1 (got {self.service_flap_count})")
        if self.resume_wait_s < 0:
            raise ValueError(f"--resume-wait-s must be >= 0 (got {self.resume_wait_s})")
        if self.safety_reduce_percent not in (10, 20, 50, 75):
            raise ValueError(
                "--safety-reduce-percent must be 10, 20, 50 or 75 "
                f"(got {self.safety_reduce_percent})"
            )
        for name in ("machine", "presentations"):
            if not Path(getattr(self, name)).is_file():
                raise ValueError(f"--{name}: no such file: {getattr(self, name)}")


def add_brain_args(parser: argparse.ArgumentParser) -> None:
    defaults = BrainConfig()
    for f in fields(BrainConfig):
        value = getattr(defaults, f.name)
        kind = type(value)
        parser.add_argument(
            "--" + f.name.replace("_", "-"),
            dest=f.name,
            type=kind,
            default=value,
            help=f"default {value}",
        )


def config_from_args(args: argparse.Namespace) -> BrainConfig:
    cfg = BrainConfig(**{f.name: getattr(args, f.name) for f in fields(BrainConfig)})
    cfg.validate()
    return cfg
