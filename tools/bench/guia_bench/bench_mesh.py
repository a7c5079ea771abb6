"""`just bench mesh`: round trips of a pose-sized message through our libraries and raw Zenoh.

Pairs: Rust<->Python (a Python pinger, the Rust echo `guia-mesh-echo`) and
Python<->Python (a Python echo process). Each echo serves both ways at once:
our typed API (protobuf Pose2D, schema-checked) and raw Zenoh with the same
QoS (express, congestion control Block, priority interactive-high), peer to
peer on loopback with multicast off. The pinger alternates the two in blocks
of BLOCK round trips over the same processes and sessions, so both figures
see the same machine from moment to moment (this machine is shared: runs
taken one after the other differed by 30 %). Latency: sequential round
trips, p50/p99. Throughput: a burst of messages echoed back, pongs per
second. Goal: ours within 5 % of raw p50 (issue 20); Rust<->Python p50
under 300 us.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import threading
import time
from typing import Any

from guia.common.v1.common_pb2 import Pose2D
from guia_mesh import EVENT, MeshOptions, Node
from guia_testing.mesh import free_port
from guia_testing.paths import resolve_command

ROUNDS = 4000
WARMUP = 200
BLOCK = 50
BURST = 10000
REPS = 3
GOAL_RATIO = 1.05


def _pose(i: int) -> Pose2D:
    return Pose2D(x_m=1.0 + i, y_m=2.0, yaw_rad=0.5, stamp_s=float(i), frame="map")


class Pinger:
    """Sends pings and waits for each pong, through ours or raw Zenoh."""

    def __init__(self, node: Node, raw: bool) -> None:
        self.got = threading.Semaphore(0)
        self.count = 0
        if raw:
            pub = node.session.declare_publisher(
                node.key("bench/raw/ping"),
                express=True,
                congestion_control=EVENT.congestion_control,
                priority=EVENT.priority,
            )
            self.send = lambda i: pub.put(_pose(i).SerializeToString())
            node.session.declare_subscriber(node.key("bench/raw/pong"), lambda s: self._pong())
            self._pub = pub
        else:
            typed = node.publisher("bench/ping", Pose2D, EVENT)
            self.send = lambda i: typed.put(_pose(i))
            node.subscribe("bench/pong", Pose2D, lambda m: self._pong())
            self._pub = typed._pub

    def _pong(self) -> None:
        self.count += 1
        self.got.release()

    def wait_matched(self, timeout_s: float = 20.0) -> None:
        deadline = time.monotonic() + timeout_s
        while not self._pub.matching_status.matching:  # type: ignore[attr-defined]
            if time.monotonic() > deadline:
                raise RuntimeError("the echo never subscribed")
            time.sleep(0.01)
        # the pong path too: ping until one comes back
        while True:
            self.send(0)
            if self.got.acquire(timeout=0.2):
                break
            if time.monotonic() > deadline:
                raise RuntimeError("no pong from the echo")

    def round_trips_us(self, first: int, n: int) -> list[float]:
        out = []
        for i in range(first, first + n):
            t0 = time.perf_counter()
            self.send(i)
            if not self.got.acquire(timeout=2.0):
                raise RuntimeError(f"pong {i} lost")
            out.append((time.perf_counter() - t0) * 1e6)
        return out

    def throughput(self) -> float:
        start_count = self.count
        t0 = time.perf_counter()
        for i in range(BURST):
            self.send(i)
        for _ in range(BURST):
            if not self.got.acquire(timeout=10.0):
                break
        dt = time.perf_counter() - t0
        return (self.count - start_count) / dt


def _pctl(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(q * len(xs)))]


def measure(pair: str) -> dict[str, dict[str, float]]:
    """One echo process, both ways interleaved: {"raw": figures, "ours": figures}."""
    port = free_port()
    rid = f"bench{port}"
    ping_opts = MeshOptions(
        mode="peer",
        listen=[f"tcp/127.0.0.1:{port}"],
        no_multicast_scouting=True,
        robot_id=rid,
        log_level="warning",
    )
    echo_flags = [
        "--mode",
        "peer",
        "--connect",
        f"tcp/127.0.0.1:{port}",
        "--listen",
        "tcp/127.0.0.1:0",
        "--no-multicast-scouting",
        "--robot-id",
        rid,
        "--log-level",
        "warning",
    ]
    if pair == "rust_python":
        argv = [resolve_command("guia-mesh-echo"), *echo_flags]
    else:
        argv = [sys.executable, "-m", "guia_bench.mesh_echo", *echo_flags]
    with Node("bench_ping", ping_opts) as node:
        echo = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            pingers = {"raw": Pinger(node, raw=True), "ours": Pinger(node, raw=False)}
            for p in pingers.values():
                p.wait_matched()
                p.round_trips_us(0, WARMUP)
            lat: dict[str, list[float]] = {"raw": [], "ours": []}
            for block in range(ROUNDS // BLOCK):
                order = ("raw", "ours") if block % 2 == 0 else ("ours", "raw")
                for via in order:
                    lat[via] += pingers[via].round_trips_us(block * BLOCK, BLOCK)
            rates = {via: p.throughput() for via, p in pingers.items()}
        finally:
            echo.terminate()
            echo.wait(10)
    return {
        via: {"p50": statistics.median(v), "p99": _pctl(v, 0.99), "msgs_per_s": rates[via]}
        for via, v in lat.items()
    }


def run(args: Any = None) -> dict[str, Any]:
    pairs = ("rust_python", "python_python")
    runs: dict[str, list[dict[str, dict[str, float]]]] = {pair: [] for pair in pairs}
    for _ in range(REPS):
        for pair in pairs:
            runs[pair].append(measure(pair))
    print(
        f"{REPS} runs per pair of {ROUNDS} round trips each way, alternating in blocks of"
        f" {BLOCK}, and a {BURST}-message burst; medians over the runs"
    )
    print(f"{'pair':15} {'via':5} {'p50 us':>9} {'p99 us':>9} {'msgs/s':>10} {'p50 ours/raw':>13}")
    results = {
        (pair, via): {
            f: statistics.median(r[via][f] for r in runs[pair])
            for f in ("p50", "p99", "msgs_per_s")
        }
        for pair in pairs
        for via in ("raw", "ours")
    }
    # Each run's ratio is of figures taken side by side; the median of those.
    ratios = {
        pair: statistics.median(r["ours"]["p50"] / r["raw"]["p50"] for r in runs[pair])
        for pair in pairs
    }
    for pair in pairs:
        for via in ("raw", "ours"):
            r = results[(pair, via)]
            ratio = f"{ratios[pair]:.3f}" if via == "ours" else ""
            print(
                f"{pair:15} {via:5} {r['p50']:9.1f} {r['p99']:9.1f} {r['msgs_per_s']:10.0f} {ratio:>13}"
            )
    print(
        f"goal: ours/raw p50 <= {GOAL_RATIO} (worst {max(ratios.values()):.3f}); "
        f"rust<->python p50 < 300 us ({results[('rust_python', 'ours')]['p50']:.0f} us)"
    )
    return {
        "overhead_ratio": round(max(ratios.values()), 3),
        "overhead_ratio_rust_python": round(ratios["rust_python"], 3),
        "overhead_ratio_python_python": round(ratios["python_python"], 3),
        "rust_python_rtt_p50_us": round(results[("rust_python", "ours")]["p50"], 1),
        "rust_python_rtt_p99_us": round(results[("rust_python", "ours")]["p99"], 1),
        "python_python_rtt_p50_us": round(results[("python_python", "ours")]["p50"], 1),
        "msgs_per_s": round(min(results[(p, "ours")]["msgs_per_s"] for p in pairs)),
    }


if __name__ == "__main__":
    print(run())
    sys.exit(0)
