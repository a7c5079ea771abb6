"""The monitor's flags, the same for every base (the simulator, the PIC bridge).

A manifest gives them under the base's params, a polygon as a flat list of
x, y pairs in the robot frame (metres): `safety_stop_zone = [0.3, -0.2, 0.3,
0.2, -0.3, 0.2, -0.3, -0.2]` is the flag `--safety-stop-zone=0.3,-0.2,...`.
An empty list switches that zone off; a zone not given is the default one
for the base's `robot_radius_m` (`monitor.default_zones`).
"""

from __future__ import annotations

import argparse
import math

from .monitor import MonitorParams, default_zones
from .zones import Action, Zone, ZoneError


def _bool(text: str) -> bool:
    value = text.strip().lower()
    if value in ("1", "true", "yes", "on"):
        return True
    if value in ("0", "false", "no", "off"):
        return False
    raise argparse.ArgumentTypeError(f"expected true or false, got {text!r}")


def add_safety_args(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("collision monitor (services/safety)")
    g.add_argument(
        "--safety-monitor",
        type=_bool,
        nargs="?",
        const=True,
        default=True,
        help="cap the motion on the raw range readings (default true)",
    )
    for name, what in (
        ("stop", "stop zone: no motion toward a reading in it"),
        ("slow", "slow zone: at most --safety-slow-speed-m-s toward a reading in it"),
        ("approach", "approach zone: time to contact kept above --safety-approach-time-s"),
    ):
        g.add_argument(
            f"--safety-{name}-zone",
            default=None,
            help=f"{what}; x,y,x,y,... robot frame, m ('' off; default: for the robot radius)",
        )
    g.add_argument("--safety-slow-speed-m-s", type=float, default=0.3, help="slow zone speed cap")
    g.add_argument(
        "--safety-approach-time-s", type=float, default=1.0, help="approach: time to contact kept"
    )
    g.add_argument(
        "--safety-contact-margin-m",
        type=float,
        default=0.02,
        help="approach: the body's disc inflated by this",
    )
    g.add_argument(
        "--safety-scan-timeout-s",
        type=float,
        default=0.5,
        help="no range scan this long: hold the motion (0: never)",
    )
    g.add_argument(
        "--safety-echo-hold-s",
        type=float,
        default=0.25,
        help="an echo outlives later no-echo readings of its sensor this long",
    )
    g.add_argument(
        "--safety-state-period-s",
        type=float,
        default=1.0,
        help="safety/monitor republish period (besides every change)",
    )


def parse_polygon(text: str, name: str) -> tuple[tuple[float, float], ...]:
    parts = [t for t in text.replace(";", ",").replace(" ", ",").split(",") if t]
    try:
        values = [float(t.strip("[]()")) for t in parts if t.strip("[]()")]
    except ValueError as exc:
        raise ZoneError(f"zone '{name}': {exc}") from None
    if len(values) % 2:
        raise ZoneError(f"zone '{name}': {len(values)} numbers, expected x, y pairs")
    return tuple((values[i], values[i + 1]) for i in range(0, len(values), 2))


def monitor_params(args: argparse.Namespace, *, robot_radius_m: float) -> MonitorParams | None:
    """The monitor's parameters, None when it is off; ZoneError/ValueError name the flag."""
    if not args.safety_monitor:
        return None
    defaults = {z.name: z for z in default_zones(robot_radius_m)}
    zones: list[Zone] = []
    for name, action in (
        ("stop", Action.STOP),
        ("slow", Action.SLOW),
        ("approach", Action.APPROACH),
    ):
        flag = f"--safety-{name}-zone"
        text = getattr(args, f"safety_{name}_zone")
        try:
            if text is None:
                polygon = defaults[name].polygon
            elif not text.strip():
                continue  # switched off
            else:
                polygon = parse_polygon(text, name)
            zones.append(
                Zone(
                    name,
                    action,
                    polygon,
                    max_speed_m_s=args.safety_slow_speed_m_s,
                    approach_time_s=args.safety_approach_time_s,
                )
            )
        except ZoneError as exc:
            raise ZoneError(f"{flag}: {exc}") from None
    for name in ("safety_state_period_s",):
        if not (getattr(args, name) > 0 and math.isfinite(getattr(args, name))):
            raise ValueError(f"--{name.replace('_', '-')} must be > 0")
    params = MonitorParams(
        robot_radius_m=robot_radius_m,
        zones=tuple(zones),
        contact_margin_m=args.safety_contact_margin_m,
        scan_timeout_s=args.safety_scan_timeout_s,
        echo_hold_s=args.safety_echo_hold_s,
    )
    params.validate()
    return params
