"""`just bench localizer`: the localizer's update time and its pose error.

1. Update time (the Rust example `bench_localizer`, release): one full filter
   update (predict, the 16-beam range update, resampling) at 200, 500 and
   2,000 particles on a museum-sized floor, median and p99; the baseline, in
   the same run, is the same beam model with its expected ranges by
   fixed-step marching on the occupancy grid instead of sphere tracing on
   the distance field.
2. Pose error over a recorded tour: a run of the real simulator on the
   museum floor with visitors, odometry, range scans and true poses
   (`just scenario --trace-localization FILE`), kept in
   services/localizer/tests/data/; replayed through the filter.

Goal: under 1 ms per update at 500 particles in release.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path
from typing import Any

from guia_testing.paths import REPO

GOAL_500_MS = 1.0
TRACE = REPO / "services" / "localizer" / "tests" / "data" / "museo_tour.jsonl"


def run(args: list[str]) -> dict[str, Any]:
    env = {
        **os.environ,
        "CARGO_TARGET_DIR": os.environ.get("CARGO_TARGET_DIR", str(REPO / "target")),
    }
    subprocess.run(
        ["cargo", "build", "--release", "--quiet", "-p", "guia-localizer"]
        + ["--example", "bench_localizer"],
        cwd=REPO, check=True, env=env,
    )  # fmt: skip
    exe = Path(env["CARGO_TARGET_DIR"]) / "release" / "examples" / "bench_localizer"
    cmd = [str(exe), "--json", *args]
    if TRACE.is_file() and "--replay" not in args:
        cmd += ["--replay", str(TRACE)]
    # The example prints its table on stderr (passed through) and one JSON line.
    out = subprocess.run(cmd, cwd=REPO, check=True, stdout=subprocess.PIPE, text=True)
    result: dict[str, Any] = json.loads(out.stdout.strip().splitlines()[-1])
    p50 = result.get("update_ms_p50_500")
    if p50 is not None:
        verdict = "meets" if p50 < GOAL_500_MS else "misses"
        print(f"500 particles: {p50:.3f} ms per update, {verdict} the goal of < {GOAL_500_MS} ms")
    if "pose_error_p95_m" in result:
        print(
            f"recorded tour ({TRACE.name}): pose error p95 {result['pose_error_p95_m']:.3f} m,"
            f" max {result['pose_error_max_m']:.3f} m"
        )
    return result
