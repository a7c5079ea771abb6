"""guia-chaos: museum tours with one service SIGKILLed while the robot drives.

    just chaos [--services map,brain,...] [--seeds N] [--visitors N] [--speedup X]
               [--jsonl out/chaos.jsonl]

For each service (its manifest name) and each seed, one museo tour with
visitors (`--kill SERVICE` of the scenario runner: restarts on, the kill at
a seeded moment while the robot drives faster than 0.2 m/s, the world at
real time around it); the base bridge through the emulated PIC. Then a table
per service: time to stop, distance driven blind, time until it is back,
tour completed, collisions, min clearance; and the verdict of issue 18's
bounds. The last line is a JSON object of the figures.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from .manifest import REPO, Overrides
from .runner import ScenarioOptions, run_scenario

# (manifest name, base): the bridge only exists in the emulated-PIC deployment.
SERVICES: dict[str, str] = {
    "map": "simulator",
    "global_planner": "simulator",
    "local_planner": "simulator",
    "brain": "simulator",
    "timer": "simulator",
    "sound": "simulator",
    "base": "emulated-pic",
}
# Issue 18's bounds for a commander killed while the robot drives (sim s, m).
STOP_WITHIN_S = 0.5
BLIND_AT_MOST_M = 0.15
BACK_WITHIN_S = 2.0
# Those it holds for: the ones the base watches.
COMMANDERS = ("local_planner", "brain")


def run_one(
    service: str,
    seed: int,
    *,
    visitors: int,
    speedup: float,
    log_dir: Path,
    line_faults: tuple[float, float] = (0.0, 0.0),
) -> dict:
    d = REPO / "maps" / "museo"
    options = ScenarioOptions(
        overrides=Overrides(
            map=str(d / "map.xml"),
            tour=str(d / "tour.xml"),
            sounds=str(d / "sounds.xml"),
            seed=seed,
            visitors=visitors,
            speedup=speedup,
            settings=[f"localizer.seed={seed}"],
        ),
        timeout_s=900.0,
        keep_logs=log_dir,
        base=SERVICES.get(service, "simulator"),
        kill=service,
        kill_seed=seed,
        line_faults=line_faults,
    )
    result = run_scenario(options)
    r = result.report
    chaos = r.get("chaos", {})
    return {
        "service": service,
        "seed": seed,
        "killed": "stop_s" in chaos,
        "speed_m_s": chaos.get("speed_m_s"),
        "stop_s": chaos.get("stop_s"),
        "blind_m": chaos.get("blind_m"),
        "back_s": chaos.get("back_s"),
        "completed": bool(r.get("completed")),
        "collisions": int(r.get("collisions", 0)),
        "min_clearance_m": r.get("min_clearance_m"),
        "error": result.error,
        "logs": str(result.log_dir),
        "speeds": chaos.get("speeds", []),
    }


def verdict(row: dict) -> list[str]:
    """What a run broke of issue 18's bounds (empty: it held)."""
    broken = []
    if not row["killed"]:
        broken.append("never killed (the robot never drove fast enough, or the run failed)")
        return broken
    if row["collisions"]:
        broken.append(f"{row['collisions']} collisions")
    if row["service"] in COMMANDERS:
        if row["stop_s"] is None or row["stop_s"] > STOP_WITHIN_S:
            broken.append(f"stop {row['stop_s']} s > {STOP_WITHIN_S}")
        if row["blind_m"] is None or row["blind_m"] > BLIND_AT_MOST_M:
            broken.append(f"blind {row['blind_m']} m > {BLIND_AT_MOST_M}")
        if row["back_s"] is None or row["back_s"] > BACK_WITHIN_S:
            broken.append(f"back {row['back_s']} s > {BACK_WITHIN_S}")
        if not row["completed"]:
            broken.append("tour not completed")
    return broken


def _cell(v: Any, fmt: str = "{:.2f}") -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return fmt.format(v)
    return str(v)


def table(rows: list[dict]) -> str:
    head = (
        "| service | seed | speed m/s | stop s | blind m | back s | completed | collisions"
        " | min clearance m | holds |"
    )
    lines = [head, "|" + "---|" * 10]
    for r in rows:
        broken = verdict(r)
        lines.append(
            f"| {r['service']} | {r['seed']} | {_cell(r['speed_m_s'])} | {_cell(r['stop_s'])}"
            f" | {_cell(r['blind_m'], '{:.3f}')} | {_cell(r['back_s'])} | {_cell(r['completed'])}"
            f" | {r['collisions']} | {_cell(r['min_clearance_m'], '{:.3f}')}"
            f" | {'yes' if not broken else '; '.join(broken)} |"
        )
    return "\n".join(lines)


def summary(rows: list[dict]) -> dict[str, Any]:
    """The JSON line: worst figures per service, and the whole verdict."""
    out: dict[str, Any] = {"runs": len(rows), "collisions": sum(r["collisions"] for r in rows)}
    for service in dict.fromkeys(r["service"] for r in rows):
        mine = [r for r in rows if r["service"] == service]
        stops = [r["stop_s"] for r in mine if r["stop_s"] is not None]
        blinds = [r["blind_m"] for r in mine if r["blind_m"] is not None]
        backs = [r["back_s"] for r in mine if r["back_s"] is not None]
        out[service] = {
            "stop_s_max": max(stops) if stops else None,
            "blind_m_max": max(blinds) if blinds else None,
            "back_s_max": max(backs) if backs else None,
            "completed": sum(r["completed"] for r in mine),
            "of": len(mine),
        }
    out["holds"] = all(not verdict(r) for r in rows)
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="guia-chaos", description=__doc__)
    p.add_argument("--services", default=",".join(SERVICES), help="comma-separated manifest names")
    p.add_argument("--seeds", type=int, default=3, help="seeds 1..N per service (default 3)")
    p.add_argument("--visitors", type=int, default=5)
    p.add_argument("--speedup", type=float, default=10.0, help="away from the kill (default 10)")
    p.add_argument(
        "--line-faults",
        default="0,0",
        metavar="CORRUPT,DROP",
        help="the emulated PIC's line faults for the bridge's runs (default 0,0: the crash alone;"
        " the scenario runner's 0.05,0.02 is a line no museo tour with visitors completes on yet)",
    )
    p.add_argument("--jsonl", type=Path, default=REPO / "out" / "chaos.jsonl")
    p.add_argument("--logs", type=Path, default=REPO / "out" / "chaos-logs")
    args = p.parse_args(argv)
    try:
        corrupt, drop = (float(v) for v in args.line_faults.split(","))
    except ValueError:
        p.error(f"--line-faults: {args.line_faults!r} is not CORRUPT,DROP (two fractions)")
    services = [s.strip() for s in args.services.split(",") if s.strip()]
    unknown = [s for s in services if s not in SERVICES]
    if unknown:
        p.error(f"--services: {', '.join(unknown)} not among {', '.join(SERVICES)}")
    args.jsonl.parent.mkdir(parents=True, exist_ok=True)
    rows: list[dict] = []
    total = len(services) * args.seeds
    with args.jsonl.open("w") as out:
        for service in services:
            for seed in range(1, args.seeds + 1):
                start = time.monotonic()
                print(
                    f"chaos {len(rows) + 1}/{total}: {service} killed, seed {seed} ...", flush=True
                )
                row = run_one(
                    service,
                    seed,
                    visitors=args.visitors,
                    speedup=args.speedup,
                    log_dir=args.logs / f"{service}-{seed}",
                    line_faults=(corrupt, drop),
                )
                rows.append(row)
                out.write(json.dumps(row) + "\n")
                out.flush()
                broken = verdict(row)
                print(
                    f"  stop {_cell(row['stop_s'])} s, blind {_cell(row['blind_m'], '{:.3f}')} m,"
                    f" back {_cell(row['back_s'])} s, completed {_cell(row['completed'])},"
                    f" collisions {row['collisions']} ({time.monotonic() - start:.0f} s)"
                    + (f": {'; '.join(broken)}" if broken else ""),
                    flush=True,
                )
    print()
    for service in services:
        print(f"### {service}")
        print(table([r for r in rows if r["service"] == service]))
        print()
    figures = summary(rows)
    print(json.dumps(figures))
    return 0 if figures["holds"] else 1


if __name__ == "__main__":
    sys.exit(main())
