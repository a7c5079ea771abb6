"""guia-brain: the guide robot's brain (seed "Cerebro")."""

from __future__ import annotations

import argparse
import sys

from guia_mesh import Node, add_mesh_args, parse_bool

from . import progress_file
from .config import add_brain_args, config_from_args
from .core import TRANSITIONS, Brain
from .machine import MachineError, load_machine
from .node import BrainNode
from .presentation_file import PresentationError, load_presentations

# Under the launcher's working directory (the repository), beside its out/logs.
DEFAULT_PROGRESS_FILE = "out/state/brain-{robot_id}.json"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="guia-brain", description=__doc__)
    add_mesh_args(parser)
    add_brain_args(parser)
    parser.add_argument(
        "--query-timeout-s",
        type=float,
        default=3.0,
        help="wall seconds to wait for map/tour, global_planner/plan, map/safety (default 3.0)",
    )
    parser.add_argument(
        "--use-sensors",
        type=parse_bool,
        default=True,
        help="true: the local planner dodges sensed obstacles; false: blind guide (default true)",
    )
    parser.add_argument(
        "--progress-file",
        default=DEFAULT_PROGRESS_FILE,
        help="where the tour's progress is saved for a restarted brain to resume it "
        '("{robot_id}" is filled in; relative to the working directory, the launcher\'s '
        f'is the repository; "" for none; default {DEFAULT_PROGRESS_FILE})',
    )
    return parser


def main(argv: list[str] | None = None) -> None:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        cfg = config_from_args(args)
    except ValueError as err:
        parser.error(str(err))
    try:
        machine = load_machine(cfg.machine, actions=Brain.action_names(), transitions=TRANSITIONS)
        load_presentations(cfg.presentations)
    except (MachineError, PresentationError) as err:
        print(f"guia-brain: {err}", file=sys.stderr)
        sys.exit(2)
    node = Node("brain", args)
    brain = BrainNode(
        node,
        cfg,
        machine=machine,
        query_timeout_s=args.query_timeout_s,
        use_sensors=args.use_sensors,
        progress_path=progress_file.resolve(args.progress_file, robot_id=node.robot_id),
    )
    brain.run()


if __name__ == "__main__":
    main()
