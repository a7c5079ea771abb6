"""`just bench local`: the local planner's grid A* and its reaction over the mesh.

1. Grid A* (the Rust example `bench_astar`, release): seeded maze / room /
   random maps of 300 x 300 (the seed's 3 m at 1 cm), 512 x 512 and
   1024 x 1024 in Moving AI format (written to out/bench/movingai, reused),
   plus the Moving AI Lab's maps kept in the repository
   (services/local_planner/tests/data/movingai, or GUIA_MOVINGAI_DIR). Every
   path is checked against the `.scen` optimum; the baseline, on the same
   grids and problems in the same run, is the `pathfinding` crate's A*.
2. Reaction: the real `guia-local-planner` on an isolated Zenoh router,
   following a straight path; an obstacle is published on it and the time
   to the corrected (replacing) setpoints is measured, 1000 trials. The
   baseline is a plain mesh round trip (Python -> Rust `guia-mesh-echo` ->
   Python) in the same run.

Goals: faster than `pathfinding` on every map; 300 x 300 median under 2 ms;
reaction p99 under 10 ms (the seed's 10 ms cycle).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import statistics
import subprocess
import threading
import time
from pathlib import Path
from typing import Any

from guia.base.v1 import base_pb2
from guia.common.v1 import common_pb2
from guia.localizer.v1 import localizer_pb2
from guia.nav.v1 import nav_pb2
from guia_mesh import EVENT, STREAM, Node, keys
from guia_testing.mesh import Mesh, Service
from guia_testing.messages import localized
from guia_testing.paths import MOVINGAI, REPO, resolve_command

GOAL_300_MS = 2.0
GOAL_REACTION_P99_MS = 10.0


def _percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[round((len(ordered) - 1) * q)] if ordered else math.nan


def _astar(problems: int, movingai_every: int) -> dict[str, Any]:
    env = {
        **os.environ,
        "CARGO_TARGET_DIR": os.environ.get("CARGO_TARGET_DIR", str(REPO / "target")),
    }
    subprocess.run(
        [
            "cargo",
            "build",
            "--release",
            "--quiet",
            "-p",
            "guia-local-planner",
            "--example",
            "bench_astar",
        ],
        cwd=REPO,
        check=True,
        env=env,
    )
    exe = Path(env["CARGO_TARGET_DIR"]) / "release" / "examples" / "bench_astar"
    movingai = Path(os.environ.get("GUIA_MOVINGAI_DIR", MOVINGAI))
    if not movingai.is_dir():
        raise FileNotFoundError(
            f"no Moving AI folder at {movingai} (the repository ships it; GUIA_MOVINGAI_DIR overrides it)"
        )
    cmd = [str(exe), "--out-dir", str(REPO / "out/bench/movingai"), "--problems", str(problems)]
    cmd += ["--movingai-dir", str(movingai), "--movingai-every", str(movingai_every)]
    out = subprocess.run(cmd, cwd=REPO, check=True, capture_output=True, text=True)
    return json.loads(out.stdout)


def _print_astar(result: dict[str, Any]) -> None:
    print(
        f"{'map':<20}{'problems':>9}{'ours p50':>10}{'ours p99':>10}{'pf p50':>10}"
        f"{'ours total':>12}{'pf total':>11}{'ratio':>7}{'expanded':>10}"
    )
    for m in result["maps"]:
        print(
            f"{m['map']:<20}{m['problems']:>9}{m['ours_ms_p50']:>10.3f}{m['ours_ms_p99']:>10.3f}"
            f"{m['pathfinding_ms_p50']:>10.3f}{m['ours_ms_total']:>12.1f}{m['pathfinding_ms_total']:>11.1f}"
            f"{m['ratio']:>7.2f}{m['expanded_mean']:>10.0f}"
        )
    print(
        "times in ms; ratio = our total time / pathfinding's on the same problems (< 1: faster);"
        " every path length equals the .scen optimum"
    )


class _Waiter:
    """Remembers when the first message matching a predicate arrived."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.event = threading.Event()
        self.predicate = None
        self.stamp = 0.0

    def arm(self, predicate) -> None:  # type: ignore[no-untyped-def]
        with self.lock:
            self.event.clear()
            self.predicate = predicate

    def feed(self, msg: Any) -> None:
        now = time.perf_counter()
        with self.lock:
            if self.predicate is not None and self.predicate(msg):
                self.predicate = None
                self.stamp = now
                self.event.set()

    def wait(self, timeout_s: float) -> float:
        if not self.event.wait(timeout_s):
            raise RuntimeError(f"no matching message within {timeout_s} s")
        return self.stamp


def _obstacles(*discs: tuple[float, float, float]) -> base_pb2.SensedObstacles:
    msg = base_pb2.SensedObstacles(sensor_range_m=2.0, frame="map")
    for x, y, r in discs:
        o = msg.obstacles.add(radius_m=r)
        o.center.x_m, o.center.y_m = x, y
    return msg


def _reaction(trials: int, seed: int) -> dict[str, Any]:
    mesh = Mesh()
    log = REPO / "out" / "bench" / "local_planner.log"
    log.parent.mkdir(parents=True, exist_ok=True)
    planner = Service("guia-local-planner", mesh.args(), log)
    echo = Service("guia-mesh-echo", mesh.args(), log.with_name("mesh_echo.log"))
    node = Node("bench_local", mesh.options())
    try:
        batches = _Waiter()
        statuses: list[nav_pb2.LocalStatus] = []
        node.subscribe(keys.BASE_SETPOINTS, base_pb2.SetpointBatch, batches.feed)
        node.subscribe(keys.LOCAL_PLANNER_STATUS, nav_pb2.LocalStatus, statuses.append)
        pose_pub = node.publisher(keys.LOCALIZER_POSE, localizer_pb2.LocalizedPose, STREAM)
        obst_pub = node.publisher(keys.SENSORS_OBSTACLES, base_pb2.SensedObstacles, STREAM)
        # Clearing goes as an event, so it cannot be dropped or overtaken by the goal.
        clear_pub = node.publisher(keys.SENSORS_OBSTACLES, base_pb2.SensedObstacles, EVENT)
        # So is the move to a trial's lane: it must be in before the goal.
        lane_pub = node.publisher(keys.LOCALIZER_POSE, localizer_pb2.LocalizedPose, EVENT)
        goal_pub = node.publisher(keys.LOCAL_PLANNER_GOAL, nav_pb2.NavGoal, EVENT)
        deadline = time.monotonic() + 30
        while not goal_pub.matching or not obst_pub.matching:
            if time.monotonic() > deadline or not planner.running:
                raise RuntimeError(f"guia-local-planner did not come up; log: {log}")
            time.sleep(0.05)
        pose_pub.put(localized(1.0, 1.0))
        time.sleep(0.2)
        rng = random.Random(seed)
        reactions: list[float] = []
        for trial in range(trials):
            # A fresh straight path each trial, no obstacle: wait for its batch. The
            # planner holds a vanished obstacle for 0.5 s (a sensor dropout must not
            # open the way), so each trial has a lane of its own, 5 m from the last:
            # the earlier trials' obstacles are out of its sensor range.
            lane = 1.0 + 5.0 * trial
            lane_pub.put(localized(1.0, lane))
            clear_pub.put(_obstacles())
            batches.arm(
                lambda b, lane=lane: (
                    b.replace and all(abs(sp.point.y_m - lane) < 1e-9 for sp in b.setpoints)
                )
            )
            goal = nav_pb2.NavGoal(goal_id=trial + 1, use_sensors=True)
            for x in (1.0, 8.0):
                goal.path.waypoints.add(x_m=x, y_m=lane)
            goal.goal.x_m, goal.goal.y_m = 8.0, lane
            goal_pub.put(goal)
            try:
                batches.wait(5.0)
            except RuntimeError as exc:
                raise RuntimeError(
                    f"trial {trial}: no straight batch on y = {lane}: {exc}; log: {log}"
                ) from None
            # Then an obstacle on it, somewhere 0.8-1.6 m ahead.
            x, y = 1.8 + 0.8 * rng.random(), lane + 0.2 * (rng.random() - 0.5)
            batches.arm(lambda b: b.replace)
            sent = time.perf_counter()
            obst_pub.put(_obstacles((x, y, 0.1 + 0.1 * rng.random())))
            try:
                reactions.append((batches.wait(5.0) - sent) * 1e3)
            except RuntimeError as exc:
                raise RuntimeError(
                    f"trial {trial}: obstacle at ({x:.2f}, {y:.2f}): {exc}; log: {log}"
                ) from None
        dodged = sum(1 for s in statuses if s.state == nav_pb2.LOCAL_STATE_DODGING)
        # Baseline: a bare mesh round trip to a Rust process and back.
        pong = _Waiter()
        node.subscribe("bench/pong", common_pb2.Pose2D, pong.feed)
        ping = node.publisher("bench/ping", common_pb2.Pose2D, EVENT)
        while not ping.matching:
            time.sleep(0.05)
        trips: list[float] = []
        for i in range(trials + 100):
            pong.arm(lambda m, i=i: m.stamp_s == float(i))
            sent = time.perf_counter()
            ping.put(common_pb2.Pose2D(x_m=1.0, stamp_s=float(i), frame="map"))
            got = pong.wait(5.0)
            if i >= 100:
                trips.append((got - sent) * 1e3)
    finally:
        node.close()
        planner.stop()
        echo.stop()
        mesh.close()
    return {
        "reaction_ms_p50": statistics.median(reactions),
        "reaction_ms_p99": _percentile(reactions, 0.99),
        "reaction_ms_max": max(reactions),
        "roundtrip_ms_p50": statistics.median(trips),
        "roundtrip_ms_p99": _percentile(trips, 0.99),
        "trials": trials,
        "dodges_reported": dodged,
    }


def run(args: list[str]) -> dict[str, Any]:
    parser = argparse.ArgumentParser(prog="just bench local")
    parser.add_argument("--problems", type=int, default=100, help="problems per generated map")
    parser.add_argument(
        "--movingai-every",
        type=int,
        default=5,
        help="time every n-th problem of the Moving AI maps",
    )
    parser.add_argument("--trials", type=int, default=1000, help="reaction trials over the mesh")
    parser.add_argument("--seed", type=int, default=1)
    opts = parser.parse_args(args)
    os.environ.setdefault("GUIA_PROFILE", "release")
    resolve_command("guia-local-planner")  # a clear error when it is not built

    astar = _astar(opts.problems, opts.movingai_every)
    _print_astar(astar)
    maps = astar["maps"]
    ratio_max = max(m["ratio"] for m in maps)
    p50_300 = astar["ours_ms_p50_by_size"].get("300", math.nan)
    print(f"300 x 300 median over all its problems: {p50_300:.3f} ms (goal < {GOAL_300_MS} ms)")
    print(f"slowest ratio against pathfinding: {ratio_max:.2f} (goal < 1 on every map)")

    reaction = _reaction(opts.trials, opts.seed)
    print()
    print(f"{'reaction over the mesh':<34}{'p50 ms':>9}{'p99 ms':>9}{'max ms':>9}")
    print(
        f"{'obstacle -> corrected setpoints':<34}{reaction['reaction_ms_p50']:>9.3f}"
        f"{reaction['reaction_ms_p99']:>9.3f}{reaction['reaction_ms_max']:>9.3f}"
    )
    print(
        f"{'baseline: bare round trip (Rust)':<34}{reaction['roundtrip_ms_p50']:>9.3f}"
        f"{reaction['roundtrip_ms_p99']:>9.3f}"
    )
    ratio = reaction["reaction_ms_p50"] / reaction["roundtrip_ms_p50"]
    print(
        f"{reaction['trials']} trials; reaction p50 = {ratio:.1f} x a bare round trip; "
        f"goal p99 < {GOAL_REACTION_P99_MS} ms"
    )
    return {
        "astar_300_ms_p50": round(p50_300, 4),
        "ratio_vs_pathfinding_max": round(ratio_max, 4),
        "reaction_p99_ms": round(reaction["reaction_ms_p99"], 3),
        "reaction_p50_ms": round(reaction["reaction_ms_p50"], 3),
        "roundtrip_p50_ms": round(reaction["roundtrip_ms_p50"], 3),
        "astar_by_size_ms_p50": astar["ours_ms_p50_by_size"],
        "maps": {m["map"]: {"ours_ms_p50": m["ours_ms_p50"], "ratio": m["ratio"]} for m in maps},
        "goals_met": bool(
            p50_300 < GOAL_300_MS
            and ratio_max < 1.0
            and reaction["reaction_ms_p99"] < GOAL_REACTION_P99_MS
        ),
    }
