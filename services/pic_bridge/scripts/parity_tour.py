#!/usr/bin/env python3
"""Run one tour twice, through the simulator's direct keys and through the PIC
bridge + a pty + the emulated PIC with line faults, and compare the reports.

    .venv/bin/python services/pic_bridge/scripts/parity_tour.py \\
        --map maps/museo/map.xml --tour maps/museo/tour.xml --sounds maps/museo/sounds.xml \\
        [--speedup 2] [--corrupt 0.05 --drop 0.02] [--visitors 0] [--out R.json]

Each run is the scenario runner's (`--base simulator` / `--base emulated-pic`),
at the same speedup (the emulated PIC runs on its own sim clock). Exit 0 when
both complete with zero collisions and every goal ends the same way in both.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import guia_scenario.runner as runner
from guia_scenario.manifest import Overrides
from guia_scenario.report import to_json

FIGURES = ("completed", "collisions", "min_clearance_m", "distance_m", "sim_time_s", "wall_time_s")


def run(args: argparse.Namespace, base: str) -> dict:
    overrides = Overrides(
        map=args.map,
        tour=args.tour,
        sounds=args.sounds,
        seed=args.seed,
        visitors=args.visitors,
        speedup=args.speedup,
    )
    options = runner.ScenarioOptions(
        overrides=overrides,
        timeout_s=args.timeout_s,
        base=base,
        line_faults=(args.corrupt, args.drop),
    )
    result = runner.run_scenario(options)
    report = json.loads(to_json(result.report))
    report["log_dir"] = str(result.log_dir)
    if result.error:
        report["error"] = result.error
    return report


def goals(report: dict) -> list[tuple[str, str, float | None]]:
    return [(g["id"], g["status"], g["arrived_s"]) for g in report.get("goals", [])]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--map", required=True)
    parser.add_argument("--tour", required=True)
    parser.add_argument("--sounds")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--visitors", type=int, default=0)
    parser.add_argument("--speedup", type=float, default=2.0)
    parser.add_argument("--corrupt", type=float, default=0.05)
    parser.add_argument("--drop", type=float, default=0.02)
    parser.add_argument("--timeout-s", type=float, default=1500.0)
    parser.add_argument("--out", type=Path, help="write both reports here (JSON)")
    args = parser.parse_args()
    reports = {base: run(args, base) for base in ("simulator", "emulated-pic")}
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(reports, indent=2, sort_keys=True) + "\n")
    sim, pic = reports["simulator"], reports["emulated-pic"]
    print(f"{'':<24}{'simulator':>16}{'emulated-pic':>16}")
    for key in FIGURES:
        print(f"{key:<24}{str(sim.get(key)):>16}{str(pic.get(key)):>16}")
    for (gid, s_status, s_t), (_, p_status, p_t) in zip(goals(sim), goals(pic), strict=False):
        print(f"{gid:<24}{f'{s_status} {s_t}':>16}{f'{p_status} {p_t}':>16}")
    for name, r in reports.items():
        kinds = sorted({i["kind"] for i in r.get("incidents", [])})
        print(f"incidents ({name}): {', '.join(kinds) or '-'}; logs {r['log_dir']}")
    same = [g[:2] for g in goals(sim)] == [g[:2] for g in goals(pic)]
    ok = all(r.get("completed") and r.get("collisions", 1) == 0 for r in (sim, pic)) and same
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
