"""guia-sim: the simulated base and world on the mesh (stands in for the PIC bridge)."""

from __future__ import annotations

import argparse
import sys

from guia_mesh import Node, add_mesh_args
from guia_safety.params import add_safety_args, monitor_params

from .config import add_sim_args, build_world
from .mapfile import MapError
from .service import SimService


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="guia-sim", description=__doc__)
    add_mesh_args(parser)
    add_sim_args(parser)
    add_safety_args(parser)
    args = parser.parse_args(argv)
    try:
        safety = monitor_params(args, robot_radius_m=args.robot_radius_m)
        world = build_world(args)
    except (MapError, ValueError) as exc:
        print(f"guia-sim: {exc}", file=sys.stderr)
        return 2
    # The simulator is the clock's source: it never follows `clock` itself.
    args.clock = "wall"
    node = Node("simulator", args)
    service = SimService(
        node,
        world,
        speedup=args.speedup,
        paused=args.paused,
        pose_period_s=args.pose_period_s,
        sensor_period_s=args.sensor_period_s,
        beacon_period_s=args.beacon_period_s,
        clock_period_s=args.clock_period_s,
        idle_period_s=args.idle_period_s,
        pace_lead_s=args.pace_lead_s,
        yield_sound=args.yield_sound,
        safety=safety,
        safety_state_period_s=args.safety_state_period_s,
        commanders=tuple(n.strip() for n in args.commanders.split(",") if n.strip()),
    )
    service.start()
    node.log.info(
        "simulating",
        map=args.map,
        seed=args.seed,
        speedup=args.speedup,
        visitors=args.visitors,
        sensors=len(world.sensors.specs),
        beacons=len(world.beacons),
        perfect=args.perfect,
    )
    node.run(on_stop=service.close)
    return 0


if __name__ == "__main__":
    sys.exit(main())
