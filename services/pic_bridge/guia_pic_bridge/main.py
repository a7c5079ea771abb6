"""guia-pic-bridge: the robot's base and sensors over the PIC's serial line (seed "Pic_Com")."""

from __future__ import annotations

import argparse
import time

from guia_mesh import Node, add_mesh_args
from guia_safety.params import add_safety_args, monitor_params
from guia_wire.ring import RingConfig

from .serial_port import LinkConfig
from .service import BridgeService


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="guia-pic-bridge", description=__doc__)
    add_mesh_args(parser)
    parser.add_argument("--port", required=True, help="serial device (e.g. /dev/ttyUSB0)")
    parser.add_argument("--baud", type=int, default=115200, help="line speed, bits/s")
    parser.add_argument(
        "--watchdog-s",
        type=float,
        default=0.5,
        help="no fresh velocity/teleop command for this long: stop (0: off)",
    )
    parser.add_argument(
        "--setpoint-watchdog-s",
        type=float,
        default=0.0,
        help="no fresh setpoint batch for this long: stop (0: off)",
    )
    parser.add_argument(
        "--resend-s", type=float, default=0.1, help="resend time before the round trip is measured"
    )
    parser.add_argument(
        "--give-up-s", type=float, default=2.0, help="unacknowledged this long: resync, report"
    )
    parser.add_argument(
        "--link-timeout-s", type=float, default=0.5, help="no valid frame this long: link lost"
    )
    parser.add_argument(
        "--heartbeat-s",
        type=float,
        default=0.05,
        help="heartbeat period when idle (the PIC stops after 0.5 s without a valid frame)",
    )
    parser.add_argument(
        "--reconnect-s", type=float, default=0.5, help="retry period of a vanished port"
    )
    parser.add_argument(
        "--open-wait-s",
        type=float,
        default=5.0,
        help="at start, wait this long (wall s) for a port not there yet before reporting it",
    )
    # The PIC's range ring, as its firmware has it (guia_wire.ring; the simulator's
    # flags of the same names): RANGES frames carry only the numbers.
    ring = RingConfig()
    parser.add_argument(
        "--sensor-range-m",
        type=float,
        default=ring.ultrasonic_range_m,
        help="ultrasonic range (reported on sensors/obstacles and sensors/range)",
    )
    parser.add_argument(
        "--ultrasonic-count", type=int, default=ring.ultrasonic_count, help="ultrasonic sensors"
    )
    parser.add_argument(
        "--ultrasonic-beam-rad",
        type=float,
        default=ring.ultrasonic_beam_rad,
        help="ultrasonic cone width",
    )
    parser.add_argument(
        "--infrared-count", type=int, default=ring.infrared_count, help="infrared sensors"
    )
    parser.add_argument(
        "--infrared-range-m", type=float, default=ring.infrared_range_m, help="infrared range"
    )
    parser.add_argument(
        "--infrared-beam-rad",
        type=float,
        default=ring.infrared_beam_rad,
        help="infrared beam width",
    )
    parser.add_argument(
        "--commanders",
        default="local_planner,brain",
        help="services (liveliness names) whose token going away stops the base and holds it "
        "until they are back ('': none); one never seen holds nothing",
    )
    parser.add_argument(
        "--robot-radius-m",
        type=float,
        default=0.19,
        help="the base's radius: the ring is on its rim (the collision monitor's footprint)",
    )
    add_safety_args(parser)
    args = parser.parse_args(argv)  # fmt: skip
    try:
        safety = monitor_params(args, robot_radius_m=args.robot_radius_m)
    except ValueError as exc:
        parser.error(str(exc))
    for name in ("watchdog_s", "setpoint_watchdog_s", "open_wait_s"):
        if getattr(args, name) < 0:
            parser.error(f"--{name.replace('_', '-')} must be >= 0")
    for name in ("resend_s", "give_up_s", "link_timeout_s", "heartbeat_s", "reconnect_s"):
        if not getattr(args, name) > 0:
            parser.error(f"--{name.replace('_', '-')} must be > 0")
    try:
        sensors = RingConfig(
            ultrasonic_count=args.ultrasonic_count,
            ultrasonic_range_m=args.sensor_range_m,
            ultrasonic_beam_rad=args.ultrasonic_beam_rad,
            infrared_count=args.infrared_count,
            infrared_range_m=args.infrared_range_m,
            infrared_beam_rad=args.infrared_beam_rad,
        ).sensors()
    except ValueError as exc:
        parser.error(str(exc))
    node = Node("pic_bridge", args)
    config = LinkConfig(
        port=args.port,
        baud=args.baud,
        resend_s=args.resend_s,
        give_up_s=args.give_up_s,
        heartbeat_s=args.heartbeat_s,
        link_timeout_s=args.link_timeout_s,
        reconnect_s=args.reconnect_s,
        open_wait_s=args.open_wait_s,
    )
    service = BridgeService(
        node,
        config,
        watchdog_s=args.watchdog_s,
        setpoint_watchdog_s=args.setpoint_watchdog_s,
        sensor_range_m=args.sensor_range_m,
        ring=sensors,
        safety=safety,
        safety_state_period_s=args.safety_state_period_s,
        commanders=tuple(n.strip() for n in args.commanders.split(",") if n.strip()),
        # On the mesh's sim clock (a simulation, the PIC emulated), the line's
        # timeouts and pacing are sim seconds, so a run faster than real time
        # keeps them; on the robot (wall clock), monotonic seconds.
        clock=node.clock.now if node.clock.sim else time.monotonic,
    )
    service.start()
    node.run(on_stop=service.close)


if __name__ == "__main__":
    main()
