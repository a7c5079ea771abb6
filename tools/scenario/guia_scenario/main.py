"""guia-scenario: run a simulated tour headless and write a JSON report.

    just scenario --map M --tour T [--sounds S] [--seed N] [--visitors N]
        [--random-obstacles P] [--speedup X] [--battery F] [--start X,Y,YAW]
        [--timeout-s S] [--report R.json] [--record R.rrd]
        [--base emulated-pic [--line-faults CORRUPT,DROP]]
        [--perfect] [--localizer mcl|odometry] [--kidnap-after-goal K [--kidnap-m M]]
        [--kill SERVICE]  (chaos: that service SIGKILLed while the robot drives)
    just scenario --hall SEED ...        (a random hall with rotated cases instead of a map)

Exit status 0 when the tour completed with no collision, 1 otherwise, 2 on
bad input.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from .halls import generate as generate_hall_files
from .manifest import REPO, Overrides, ScenarioError
from .narrate import Narrator, summary
from .report import passed, to_json
from .runner import ScenarioOptions, run_scenario


def _start(text: str) -> tuple[float, float, float]:
    parts = text.split(",")
    try:
        if len(parts) != 3:
            raise ValueError
        x, y, yaw = (float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected X,Y,YAW in metres and radians, got {text!r}"
        ) from None
    return (x, y, yaw)


def _fraction(text: str) -> float:
    v = float(text)
    if not 0.0 <= v <= 1.0:
        raise argparse.ArgumentTypeError(f"expected a fraction in [0, 1], got {text}")
    return v


def _faults(text: str) -> tuple[float, float]:
    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        corrupt, drop = (float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected CORRUPT,DROP (fractions of bytes), got {text!r}"
        ) from None
    for name, v in (("CORRUPT", corrupt), ("DROP", drop)):
        if not 0.0 <= v <= 1.0:
            raise argparse.ArgumentTypeError(f"{name} must be a fraction in [0, 1], got {v}")
    return (corrupt, drop)


def _positive(text: str) -> float:
    v = float(text)
    if not v > 0:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text}")
    return v


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="guia-scenario",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--map", help="seed-format map (default: deploy/sim.toml's)")
    p.add_argument(
        "--hall",
        type=int,
        metavar="SEED",
        help="a random hall with rotated cases and a 10-stop tour (guia_scenario.halls), "
        "written to out/halls/SEED; instead of --map, --tour and --sounds",
    )
    p.add_argument("--tour", help="tour file (default: deploy/sim.toml's)")
    p.add_argument("--sounds", help="sound list (default: deploy/sim.toml's)")
    p.add_argument("--seed", type=int, help="simulator seed (default 1)")
    p.add_argument("--visitors", type=int, help="visitors walking about (default 0)")
    p.add_argument(
        "--random-obstacles",
        type=_fraction,
        metavar="P",
        help="the seed's random obstacles: probability per period",
    )
    p.add_argument("--speedup", type=_positive, help="sim seconds per wall second (default 1)")
    p.add_argument("--battery", type=_fraction, metavar="F", help="initial state of charge")
    p.add_argument(
        "--start",
        type=_start,
        metavar="X,Y,YAW",
        help="start pose (default: the tour's first goal, yaw 0)",
    )
    p.add_argument(
        "--timeout-s",
        type=_positive,
        default=600.0,
        help="give up after this much sim time (default 600)",
    )
    p.add_argument("--report", type=Path, metavar="R.json", help="also write the report here")
    p.add_argument("--record", metavar="R.rrd", help="run the viewer and record to this file")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="SERVICE.PARAM=VALUE",
        help="any manifest parameter, e.g. base.battery_drain_per_m=0.01",
    )
    p.add_argument(
        "--takeover-after-s",
        type=_positive,
        metavar="S",
        help="take control (user mode) S sim seconds after the guide starts",
    )
    p.add_argument("--keep-logs", type=Path, metavar="DIR", help="service logs go here")
    p.add_argument(
        "--base",
        choices=["simulator", "emulated-pic"],
        default="simulator",
        help="the base: the simulator's keys, or the PIC bridge over a pty to an emulated PIC",
    )
    p.add_argument(
        "--line-faults",
        type=_faults,
        metavar="CORRUPT,DROP",
        help="with --base emulated-pic: fractions of the line's bytes corrupted and dropped, "
        "both ways (default 0.05,0.02; 0,0 for a clean line)",
    )
    p.add_argument(
        "--perfect",
        action="store_true",
        help="the old perfect world: no wheel slip or error, no range noise or missed echoes,"
        " glass seen (default: the realistic robot of services/simulator/README.md)",
    )
    p.add_argument(
        "--localizer",
        choices=["mcl", "odometry"],
        help="mcl: localization against the map (default); odometry: the seed's way",
    )
    p.add_argument(
        "--kidnap-after-goal",
        type=int,
        metavar="K",
        help="once the tour's goal K (0-based) is reached, carry the stopped robot away"
        " (the report's `kidnap`: when the localizer noticed, when it found itself)",
    )
    p.add_argument(
        "--kidnap-m", type=_positive, default=5.0, help="how far it is carried (default 5 m)"
    )
    p.add_argument(
        "--kill",
        metavar="SERVICE",
        help="chaos: SIGKILL this service (its manifest name: map, global_planner, local_planner,"
        " brain, timer, sound, base, ...) once while the robot drives faster than 0.2 m/s, with"
        " restarts on; the report's `chaos` says how the robot took it",
    )
    p.add_argument(
        "--trace-localization",
        type=Path,
        metavar="FILE",
        help="write the odometry, range scans and true poses here, one JSON object a line"
        " (for `just bench localizer`)",
    )
    p.add_argument(
        "--demo",
        action="store_true",
        help="the museum floor with 5 visitors, real time, recorded to out/demo.rrd, told as it"
        " goes; with a display the live viewer opens",
    )
    p.add_argument("--fast", action="store_true", help="with --demo: at 10x (or --speedup)")
    p.add_argument(
        "--no-viewer", action="store_true", help="with --demo: do not open the live viewer"
    )
    p.add_argument(
        "--narrate",
        action="store_true",
        help="tell the run as it goes (events, a progress line) and end with a summary table;"
        " the JSON report only goes to --report",
    )
    return p


def _has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def main(argv: list[str] | None = None) -> None:
    cli = parser()
    args = cli.parse_args(argv)
    if args.line_faults is not None and args.base != "emulated-pic":
        cli.error("--line-faults needs --base emulated-pic (the simulator has no serial line)")
    if args.hall is not None:
        if args.map or args.tour or args.sounds:
            cli.error("--hall makes its own map, tour and sounds: leave out --map/--tour/--sounds")
        hall_dir = REPO / "out" / "halls" / str(args.hall)
        generate_hall_files(args.hall, hall_dir)
        args.map, args.tour, args.sounds = (
            str(hall_dir / f) for f in ("map.xml", "tour.xml", "sounds.xml")
        )
    if (args.fast or args.no_viewer) and not args.demo:
        cli.error("--fast and --no-viewer go with --demo")
    if args.demo:
        args.visitors = 5 if args.visitors is None else args.visitors
        args.speedup = args.speedup or (10.0 if args.fast else 1.0)
        args.record = args.record or str(REPO / "out" / "demo.rrd")
        args.timeout_s = max(args.timeout_s, 1800.0)
        args.keep_logs = args.keep_logs or REPO / "out" / "demo-logs"
        args.report = args.report or REPO / "out" / "demo.json"
        args.narrate = True
        if _has_display() and not args.no_viewer:
            args.set.append("viewer.spawn=true")
    if args.perfect:
        args.set[:0] = ["base.perfect=true", "localizer.see_glass=true"]
    if args.localizer:
        args.set.insert(0, f'localizer.method="{args.localizer}"')
    if args.record:
        Path(args.record).resolve().parent.mkdir(parents=True, exist_ok=True)
        args.record = str(Path(args.record).resolve())
    overrides = Overrides(
        map=args.map,
        tour=args.tour,
        sounds=args.sounds,
        seed=args.seed,
        visitors=args.visitors,
        random_obstacles=args.random_obstacles,
        speedup=args.speedup,
        battery=args.battery,
        start=args.start,
        record=args.record,
        settings=args.set,
    )
    options = ScenarioOptions(
        overrides=overrides,
        timeout_s=args.timeout_s,
        takeover_after_s=args.takeover_after_s,
        keep_logs=args.keep_logs,
        base=args.base,
        narrator=Narrator() if args.narrate else None,
        kidnap_after_goal=args.kidnap_after_goal,
        kidnap_m=args.kidnap_m,
        kidnap_seed=args.seed if args.seed is not None else 1,
        trace_localization=args.trace_localization,
        kill=args.kill,
        kill_seed=args.seed if args.seed is not None else 1,
    )
    if args.line_faults is not None:
        options.line_faults = args.line_faults
    try:
        result = run_scenario(options)
    except ScenarioError as err:
        print(f"guia-scenario: {err}", file=sys.stderr)
        sys.exit(2)
    text = to_json(result.report)
    if args.report:
        args.report.parent.mkdir(parents=True, exist_ok=True)
        args.report.write_text(text + "\n")
    if args.narrate:
        print()
        print(summary(result.report))
        if args.report:
            print(f"report: {args.report}")
    else:
        print(text)
    if result.error:
        print(f"guia-scenario: {result.error} (logs: {result.log_dir})", file=sys.stderr)
    if args.record:
        print(f"recording: {args.record} (open it: .venv/bin/rerun {args.record})")
    sys.exit(0 if passed(result.report) else 1)


if __name__ == "__main__":
    main()
