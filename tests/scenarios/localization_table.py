"""Prints `just localization`'s rows (JSON lines, one per run) as a table."""

from __future__ import annotations

import json
import statistics
import sys


def _f(v: float | None, fmt: str = "6.3f") -> str:
    return format(v, fmt) if v is not None else "   -  "


def main(path: str) -> None:
    try:
        rows = [json.loads(line) for line in open(path, encoding="utf-8")]
    except OSError as err:
        print(f"localization: no results in {path}: {err.strerror}")
        return
    tours = [r for r in rows if r["kidnap"] is None]
    print(f"{'world':12s} {'method':9s} {'seed':>4s} {'done':5s} {'coll':>4s} {'reached':>8s}"
          f" {'p95 m':>7s} {'max m':>7s} {'sim s':>7s}")  # fmt: skip
    for r in sorted(tours, key=lambda r: (r["world"], r["method"], r["seed"])):
        print(
            f"{r['world']:12s} {r['method']:9s} {r['seed']:4d} {str(r['completed']):5s}"
            f" {r['collisions']:4d} {r['reached']:>3d}/{r['goals']:<4d}"
            f" {_f(r['pose_error_p95_m'], '7.3f')} {_f(r['pose_error_max_m'], '7.3f')}"
            f" {r['sim_time_s']:7.1f}"
        )
    for world in sorted({r["world"] for r in tours}):
        for method in ("mcl", "odometry"):
            group = [r for r in tours if r["world"] == world and r["method"] == method]
            if not group:
                continue
            done = sum(r["completed"] and r["collisions"] == 0 for r in group)
            p95 = [r["pose_error_p95_m"] for r in group if r["pose_error_p95_m"] is not None]
            mx = [r["pose_error_max_m"] for r in group if r["pose_error_max_m"] is not None]
            print(
                f"{world:12s} {method:9s}  all: {done}/{len(group)} completed without collision,"
                f" p95 median {_f(statistics.median(p95) if p95 else None)} m,"
                f" worst max {_f(max(mx) if mx else None)} m"
            )
    kidnaps = [r for r in rows if r["kidnap"] is not None]
    if kidnaps:
        print()
        print(f"{'kidnap seed':>11s} {'detected s':>10s} {'found s':>8s} {'moved m':>8s}")
        for r in sorted(kidnaps, key=lambda r: r["seed"]):
            k = r["kidnap"]
            print(
                f"{r['seed']:11d} {_f(k['detected_after_s'], '10.1f')} {_f(k['found_after_s'], '8.1f')}"
                f" {_f(k['moved_while_lost_m'], '8.3f')}"
            )
        ok = sum(
            r["kidnap"]["found_after_s"] is not None and r["kidnap"]["found_after_s"] <= 15.0
            for r in kidnaps
        )
        print(f"found within 15 s: {ok} of {len(kidnaps)}")


if __name__ == "__main__":
    main(sys.argv[1])
