#!/usr/bin/env python3
"""Run one tour twice, through the simulator's direct keys and through the PIC
bridge + a pty + the emulated PIC with line faults, and compare the reports.

    .venv/bin/python services/pic_bridge/scripts/parity_tour.py \\
        --map tests/scenarios/maps/room/map.xml --tour tests/scenarios/maps/room/tour.xml \\
        --sounds tests/scenarios/maps/room/sounds.xml [--corrupt 0.05 --drop 0.02] [--out DIR]

Each run is the scenario runner's (`--base simulator` / `--base emulated-pic`).
Both runs are real time (the PIC is hardware). Exit 0 when both complete with
zero collisions and every goal ends the same way in both.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import guia_scenario.runner as runner
from guia_scenario.manifest import Overrides
from guia_scenario.report import to_json


def run(args: argparse.Namespace, base: str) -> dict:
    overrides = Overrides(
        map=args.map, tour=args.tour, sounds=args.sounds, seed=args.seed, speedup=1.0
    )
    options = runner.ScenarioOptions(
        overrides=overrides,
        timeout_s=args.timeout_s,
        base="emulated-pic" if base == "emulated-pic" else "simulator",
        line_faults=(args.corrupt, args.drop),
    )
    result = runner.run_scenario(options)
    report = json.loads(to_json(result.report))
    report["log_dir"] = str(result.log_dir)
    if result.error:
        report["error"] = result.error
    return report


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--map", required=True)
    parser.add_argument("--tour", required=True)
    parser.add_argument("--sounds")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--corrupt", type=float, default=0.05)
    parser.add_argument("--drop", type=float, default=0.02)
    parser.add_argument("--timeout-s", type=float, default=600.0)
    parser.add_argument("--out", type=Path, help="write both reports here (JSON)")
    args = parser.parse_args()
    reports = {base: run(args, base) for base in ("sim", "emulated-pic")}
    text = json.dumps(reports, indent=2, sort_keys=True)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + "\n")
    print(text)
    sim, pic = reports["sim"], reports["emulated-pic"]
    keys = sorted(set(sim) & set(pic) - {"log_dir"})
    print(f"{'figure':<28}{'sim':>16}{'emulated-pic':>16}")
    for key in keys:
        if isinstance(sim[key], int | float | bool | str):
            print(f"{key:<28}{str(sim[key]):>16}{str(pic[key]):>16}")

    def goals(r: dict) -> list:
        return [(g["id"], g["status"]) for g in r.get("goals", [])]

    print(f"{'goals':<28}{str(goals(sim)):>16}\n{'':<28}{str(goals(pic)):>16}")
    same = goals(sim) == goals(pic)
    ok = all(r.get("completed") and r.get("collisions", 1) == 0 for r in (sim, pic)) and same
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
