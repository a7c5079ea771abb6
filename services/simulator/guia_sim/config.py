"""The simulator's parameters (flags, SI units) and its optional scenario file.

Every parameter is a flag `--name=value` (the manifest's `[services.base.params]`
entries, underscores as dashes; a boolean alone, `--perfect`, is true).
`build_world` turns them into a `World`.

The defaults are a realistic robot: wheels that slip and are not quite the
nominal ones (the odometry drifts from the truth), range sensors with noise
and missed echoes that do not see glass, beacon ranges with noise.
`--perfect` is the ideal one, whatever the other flags say: no slip, exact
wheels, exact ranges, every echo, glass seen, exact beacon ranges.

Scenario file (TOML, optional `--scenario`): scripted carts and surprises.

    [[cart]]
    path = [[1.0, 1.0], [6.0, 1.0]]   # metres, map frame
    speed_m_s = 0.4
    radius_m = 0.35
    loop = true

    [[surprise]]
    x_m = 3.0
    y_m = 1.0
    radius_m = 0.3
    appear_s = 5.0      # sim time; optional, default 0
    vanish_s = 60.0     # optional, default never
"""

from __future__ import annotations

import argparse
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from guia_mesh import parse_bool
from guia_wire.ring import RingConfig

from .battery import BatteryParams
from .mapfile import load_map
from .robot import Pose, RobotParams
from .scene import StaticScene
from .visitors import RandomMode, VisitorParams
from .world import BeaconParams, SensorParams, World, WorldParams

RING = RingConfig()  # the sensor ring's defaults, shared with the PIC bridge (guia_wire.ring)


@dataclass(frozen=True)
class Param:
    name: str
    type: Any
    default: Any
    help: str


PARAMS: tuple[Param, ...] = (
    Param("map", str, None, "seed-format map XML (required)"),
    Param("scenario", str, "", "TOML file of scripted carts and surprises"),
    Param("seed", int, 1, "seed of every random draw (same seed + inputs = same run)"),
    Param("speedup", float, 1.0, "sim seconds per wall second (tests run at 10 or more)"),
    Param("paused", parse_bool, False, "start paused (resume or step with sim/control)"),
    Param("dt_s", float, 0.01, "fixed physics step, sim seconds"),
    Param("start_x_m", float, 1.0, "start pose x"),
    Param("start_y_m", float, 1.0, "start pose y"),
    Param("start_yaw_rad", float, 0.0, "start heading"),
    Param("robot_radius_m", float, 0.19, "body radius (the seed's robot: 19 cm)"),
    Param("wheel_base_m", float, 0.32, "distance between the wheels"),
    Param("wheel_radius_m", float, 0.05, "wheel radius"),
    Param("encoder_pulses_per_rev", int, 500, "encoder pulses per motor turn"),
    Param("gear_ratio", float, 50.0, "motor turns per wheel turn"),
    Param("max_speed_m_s", float, 0.5, "linear (and wheel) speed limit"),
    Param("max_accel_m_s2", float, 0.5, "linear acceleration limit"),
    Param(
        "stop_decel_m_s2",
        float,
        1.5,
        "braking on a stop (a stop command, a lease run out, a commander gone)",
    ),
    Param("max_angular_speed_rad_s", float, 1.5, "turn rate limit"),
    Param("max_angular_accel_rad_s2", float, 3.0, "turn acceleration limit"),
    Param("setpoint_tolerance_m", float, 0.05, "last setpoint reached within this"),
    Param("setpoint_pass_m", float, 0.15, "intermediate setpoints passed within this"),
    Param("lookahead_m", float, 0.25, "setpoint following: pursuit point ahead on the path"),
    Param("teleop_speed_m_s", float, 0.3, "teleop linear speed at fraction 1"),
    Param("teleop_turn_rad_s", float, 0.8, "teleop turn rate at fraction 1"),
    Param("teleop_timeout_s", float, 0.5, "a teleop move lasts this, then the base stops"),
    Param("velocity_timeout_s", float, 1.0, "a velocity command lasts this (0: until replaced)"),
    Param(
        "perfect",
        parse_bool,
        False,
        "the ideal robot: no odometry error, exact ranges, every echo, glass seen, exact "
        "beacon ranges (overrides the noise and error parameters)",
    ),
    Param(
        "odometry_noise_m_per_sqrt_m",
        float,
        0.01,
        "wheel slip: std of each wheel's travel error after 1 m (grows with sqrt(distance))",
    ),
    Param(
        "wheel_diameter_ratio_error",
        float,
        0.004,
        "systematic (UMBmark E_d): the right wheel's diameter / the left's - 1; the "
        "odometry assumes equal wheels (0.004: straight by odometry curves left)",
    ),
    Param(
        "wheelbase_error",
        float,
        0.01,
        "systematic (UMBmark E_b): true wheel base / nominal - 1 (turns by odometry "
        "come out short in truth)",
    ),
    Param(
        "set_pose_moves_truth",
        parse_bool,
        False,
        "base/set_pose also places the body (the convention before the localizer: "
        "odometry was the map pose)",
    ),
    Param(
        "sensor_range_m",
        float,
        RING.ultrasonic_range_m,
        "ultrasonic range (seed radio_sensores 200 cm)",
    ),
    Param("ultrasonic_count", int, RING.ultrasonic_count, "ultrasonic sensors in the ring"),
    Param("ultrasonic_beam_rad", float, RING.ultrasonic_beam_rad, "ultrasonic cone width"),
    Param("infrared_count", int, RING.infrared_count, "infrared sensors in the ring"),
    Param("infrared_range_m", float, RING.infrared_range_m, "infrared range"),
    Param("infrared_beam_rad", float, RING.infrared_beam_rad, "infrared beam width"),
    Param("rays_per_beam", int, 3, "rays cast across each beam"),
    Param("range_noise_m", float, 0.02, "Gaussian noise std on each range hit"),
    Param(
        "missed_echo_probability",
        float,
        0.05,
        "chance that a reading which should hit reports no echo",
    ),
    Param("no_beacons", parse_bool, False, "ignore the map's beacons (no sensors/beacons)"),
    Param("beacon_range_m", float, 15.0, "beacons farther than this are not heard"),
    Param("beacon_noise_m", float, 0.15, "Gaussian noise std on each beacon range"),
    Param("beacon_period_s", float, 0.2, "sensors/beacons period while something moves (sim s)"),
    Param("sensor_period_s", float, 0.1, "sensor scan period while something moves (sim s)"),
    Param("pose_period_s", float, 0.1, "base/odom and sim/true_pose period (sim s)"),
    Param("clock_period_s", float, 0.05, "clock message period (wall s)"),
    Param("idle_period_s", float, 1.0, "republish period of unchanged streams (wall s)"),
    Param(
        "pace_lead_s",
        float,
        0.3,
        "never run more than this ahead of the last sensor frame the local planner answered "
        "(sim s; 0 = off): a loaded machine slows the world, not the planner's reactions in it",
    ),
    Param(
        "commanders",
        str,
        "local_planner,brain",
        "services (liveliness names) whose token going away stops the base and holds it "
        "until they are back ('': none); one never seen holds nothing",
    ),
    Param("visitors", int, 0, "visitors on seeded random walks"),
    Param("visitor_radius_m", float, 0.25, "visitor body radius"),
    Param("visitor_speed_m_s", float, 0.5, "visitor walking speed"),
    Param("visitor_dwell_s", float, 8.0, "mean time a visitor stops at an exhibit"),
    Param("visitor_yield_gap_m", float, 0.6, "a visitor this close to the robot makes room"),
    Param("visitor_patience_s", float, 2.0, "after this long next to the robot"),
    Param("visitor_personal_gap_m", float, 0.4, "visitors never step closer to the robot"),
    Param("visitor_hear_m", float, 1.5, "visitors this near the robot's rim hear it ask to pass"),
    Param(
        "yield_sound",
        str,
        "paso_por_favor",
        "the sound (id on sound/started) by which the robot asks to pass: the visitors "
        "within visitor_hear_m step aside ('': they do not listen)",
    ),
    Param("random_obstacle_probability", float, 0.0, "seed mode: chance per period (0: off)"),
    Param("random_obstacle_period_s", float, 1.0, "seed mode: period (seed tiempo 1 s)"),
    Param("random_obstacle_lifetime_s", float, 10.0, "seed mode: how long one stays"),
    Param("random_obstacle_inside_fraction", float, 0.1, "share appearing inside the robot"),
    Param("random_obstacle_surround_fraction", float, 0.05, "share that surround the robot"),
    Param(
        "random_obstacle_min_gap_m",
        float,
        0.05,
        "the others appear at least this far from the robot's rim (the seed: 0.05)",
    ),
    Param("battery_initial_fraction", float, 1.0, "state of charge at start"),
    Param("battery_drain_per_s", float, 1.0e-4, "fraction lost per second"),
    Param("battery_drain_per_m", float, 5.0e-4, "fraction lost per metre driven"),
    Param("battery_charge_per_s", float, 1.0e-3, "fraction gained per second at the charger"),
    Param("charger_x_m", float, 1.0, "charging station x"),
    Param("charger_y_m", float, 1.0, "charging station y"),
    Param("charger_radius_m", float, 0.3, "it charges within this distance of the station"),
)


def add_sim_args(parser: argparse.ArgumentParser) -> None:
    for p in PARAMS:
        flag = "--" + p.name.replace("_", "-")
        unit = f" (default {p.default})" if p.default not in (None, "") else ""
        help_text = p.help + unit
        if p.type is parse_bool:
            # Alone (`--perfect`) it is true; `--perfect=false` as a manifest writes it.
            parser.add_argument(
                flag,
                dest=p.name,
                type=p.type,
                default=p.default,
                help=help_text,
                nargs="?",
                const=True,
            )
            continue
        parser.add_argument(
            flag,
            dest=p.name,
            type=p.type,
            default=p.default,
            help=help_text,
            required=p.default is None,
        )


def world_params(args: argparse.Namespace) -> WorldParams:
    a = args
    names = ("speedup", "dt_s", "sensor_period_s", "pose_period_s", "clock_period_s")
    for name in (*names, "beacon_period_s", "beacon_range_m"):
        value = getattr(a, name, 1.0)
        if not (value > 0 and math.isfinite(value)):
            raise ValueError(f"--{name.replace('_', '-')} must be a finite number > 0, got {value}")
    perfect = getattr(a, "perfect", False)
    return WorldParams(
        dt_s=a.dt_s,
        seed=a.seed,
        start=Pose(a.start_x_m, a.start_y_m, a.start_yaw_rad),
        robot=RobotParams(
            radius_m=a.robot_radius_m,
            wheel_base_m=a.wheel_base_m,
            wheel_radius_m=a.wheel_radius_m,
            encoder_pulses_per_rev=a.encoder_pulses_per_rev,
            gear_ratio=a.gear_ratio,
            max_speed_m_s=a.max_speed_m_s,
            max_accel_m_s2=a.max_accel_m_s2,
            stop_decel_m_s2=a.stop_decel_m_s2,
            max_angular_speed_rad_s=a.max_angular_speed_rad_s,
            max_angular_accel_rad_s2=a.max_angular_accel_rad_s2,
            setpoint_tolerance_m=a.setpoint_tolerance_m,
            setpoint_pass_m=a.setpoint_pass_m,
            lookahead_m=a.lookahead_m,
            teleop_speed_m_s=a.teleop_speed_m_s,
            teleop_turn_rad_s=a.teleop_turn_rad_s,
            teleop_timeout_s=a.teleop_timeout_s,
            velocity_timeout_s=a.velocity_timeout_s,
            odometry_noise_m_per_sqrt_m=0.0 if perfect else a.odometry_noise_m_per_sqrt_m,
            wheel_diameter_ratio_error=0.0 if perfect else a.wheel_diameter_ratio_error,
            wheelbase_error=0.0 if perfect else a.wheelbase_error,
        ),
        battery=BatteryParams(
            initial_fraction=a.battery_initial_fraction,
            drain_per_s=a.battery_drain_per_s,
            drain_per_m=a.battery_drain_per_m,
            charge_per_s=a.battery_charge_per_s,
            charger_x_m=a.charger_x_m,
            charger_y_m=a.charger_y_m,
            charger_radius_m=a.charger_radius_m,
        ),
        sensors=SensorParams(
            ultrasonic_count=a.ultrasonic_count,
            ultrasonic_range_m=a.sensor_range_m,
            ultrasonic_beam_rad=a.ultrasonic_beam_rad,
            infrared_count=a.infrared_count,
            infrared_range_m=a.infrared_range_m,
            infrared_beam_rad=a.infrared_beam_rad,
            rays_per_beam=a.rays_per_beam,
            noise_m=0.0 if perfect else a.range_noise_m,
            missed_echo_probability=0.0 if perfect else a.missed_echo_probability,
            see_glass=perfect,
        ),
        beacons=BeaconParams(
            enabled=not a.no_beacons,
            range_m=a.beacon_range_m,
            noise_m=0.0 if perfect else a.beacon_noise_m,
        ),
        visitors=a.visitors,
        visitor=VisitorParams(
            radius_m=a.visitor_radius_m,
            speed_m_s=a.visitor_speed_m_s,
            dwell_s=a.visitor_dwell_s,
            yield_gap_m=a.visitor_yield_gap_m,
            patience_s=a.visitor_patience_s,
            personal_gap_m=a.visitor_personal_gap_m,
            hear_m=a.visitor_hear_m,
        ),
        random_mode=RandomMode(
            probability=a.random_obstacle_probability,
            period_s=a.random_obstacle_period_s,
            lifetime_s=a.random_obstacle_lifetime_s,
            inside_fraction=a.random_obstacle_inside_fraction,
            surround_fraction=a.random_obstacle_surround_fraction,
            min_gap_m=a.random_obstacle_min_gap_m,
            range_m=a.sensor_range_m,
        ),
        set_pose_moves_truth=a.set_pose_moves_truth,
    )


def _number(table: dict, key: str, where: str, default: float | None = None) -> float:
    if key not in table:
        if default is None:
            raise ValueError(f"{where}: missing '{key}'")
        return default
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{where}: '{key}' must be a number, got {value!r}")
    return float(value)


def load_scenario(path: str | Path, world: World) -> None:
    """Add the carts and surprises of a scenario file to `world`."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ValueError(f"{path}: cannot read scenario: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: malformed TOML: {exc}") from None
    unknown = set(data) - {"cart", "surprise"}
    if unknown:
        raise ValueError(f"{path}: unknown section(s) {sorted(unknown)} (expected cart, surprise)")
    for i, cart in enumerate(data.get("cart", [])):
        where = f"{path}: cart {i + 1}"
        path_points = cart.get("path")
        if not isinstance(path_points, list) or len(path_points) < 2:
            raise ValueError(f"{where}: 'path' must be a list of at least 2 [x, y] points")
        points = []
        for k, point in enumerate(path_points):
            if not (isinstance(point, list) and len(point) == 2):
                raise ValueError(f"{where}: path point {k + 1} must be [x_m, y_m]")
            points.append(
                (_number({"x": point[0]}, "x", where), _number({"y": point[1]}, "y", where))
            )
        radius = _number(cart, "radius_m", where, 0.35)
        loop = bool(cart.get("loop", True))
        legs = list(zip(points, points[1:] + (points[:1] if loop else []), strict=False))
        for k, (a, b) in enumerate(legs):
            if not world.scene.path_clear(a, b, radius):
                raise ValueError(
                    f"{where}: leg {k + 1} from ({a[0]:g}, {a[1]:g}) to ({b[0]:g}, {b[1]:g}) "
                    "runs into the map's walls or obstacles"
                )
        world.crowd.add_cart(
            points, speed_m_s=_number(cart, "speed_m_s", where, 0.4), radius_m=radius, loop=loop
        )
    for i, surprise in enumerate(data.get("surprise", [])):
        where = f"{path}: surprise {i + 1}"
        world.crowd.add_surprise(
            _number(surprise, "x_m", where),
            _number(surprise, "y_m", where),
            radius_m=_number(surprise, "radius_m", where, 0.3),
            appear_s=_number(surprise, "appear_s", where, 0.0),
            vanish_s=_number(surprise, "vanish_s", where, math.inf),
        )


def build_world(args: argparse.Namespace) -> World:
    """Map, parameters and scenario into a ready world; ValueError/MapError say what is wrong."""
    world = World(StaticScene(load_map(args.map)), world_params(args))
    if args.scenario:
        load_scenario(args.scenario, world)
    return world
