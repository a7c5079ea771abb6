"""guia-timer: alarms on the mesh clock (seed "Temporizador")."""

from __future__ import annotations

import argparse

from guia_mesh import Node, add_mesh_args

from .service import TimerService


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="guia-timer", description=__doc__)
    add_mesh_args(parser)
    parser.add_argument(
        "--max-timers", type=int, default=10_000, help="timers kept at once (default 10000)"
    )
    args = parser.parse_args(argv)
    if args.max_timers <= 0:
        parser.error(f"--max-timers must be > 0 (got {args.max_timers})")
    node = Node("timer", args)
    TimerService(node, max_timers=args.max_timers)
    node.run()


if __name__ == "__main__":
    main()
