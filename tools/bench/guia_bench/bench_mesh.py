"""`just bench mesh`: round trips of a pose-sized message through our libraries and raw Zenoh.

Pairs: Rust<->Python (a Python pinger, the Rust echo `guia-mesh-echo`) and
Python<->Python (a Python echo process). Each pair runs through our typed
API (protobuf Pose2D, schema-checked) and through raw Zenoh with the same
QoS (express, congestion control Block), peer to peer on loopback with
multicast off. Latency: sequential round trips, p50/p99. Throughput: a burst
of messages echoed back, pongs per second. Goal: ours within 10 % of raw
p50; Rust<->Python p50 under 300 us.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import threading
import time
from typing import Any

import zenoh
from guia.common.v1.common_pb2 import Pose2D
from guia_mesh import EVENT, MeshOptions, Node
from guia_testing.mesh import free_port
from guia_testing.paths import resolve_command

ROUNDS = 2000
WARMUP = 200
BURST = 10000
# The machine is shared: raw and ours alternate, and each figure is the
# median over the repetitions.
REPS = 5


def _pose(i: int) -> Pose2D:
    return Pose2D(x_m=1.0 + i, y_m=2.0, yaw_rad=0.5, stamp_s=float(i), frame="map")


class Pinger:
    """Sends pings and waits for each pong, through ours or raw Zenoh."""

    def __init__(self, node: Node, raw: bool) -> None:
        self.got = threading.Semaphore(0)
        self.count = 0
        if raw:
            pub = node.session.declare_publisher(
                node.key("bench/ping"),
                express=True,
                congestion_control=zenoh.CongestionControl.BLOCK,
            )
            self.send = lambda i: pub.put(_pose(i).SerializeToString())
            node.session.declare_subscriber(node.key("bench/pong"), lambda s: self._pong())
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

    def latencies_us(self) -> list[float]:
        out = []
        for i in range(WARMUP + ROUNDS):
            t0 = time.perf_counter()
            self.send(i)
            if not self.got.acquire(timeout=2.0):
                raise RuntimeError(f"pong {i} lost")
            if i >= WARMUP:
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


def measure(pair: str, raw: bool) -> dict[str, float]:
    port = free_port()
    rid = f"bench{port}"
    ping_opts = MeshOptions(
        mode="peer", listen=[f"tcp/127.0.0.1:{port}"], no_multicast_scouting=True, robot_id=rid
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
    if raw:
        echo_flags.append("--raw")
    if pair == "rust_python":
        argv = [resolve_command("guia-mesh-echo"), *echo_flags]
    else:
        argv = [sys.executable, "-m", "guia_bench.mesh_echo", *echo_flags]
    with Node("bench_ping", MeshOptions(**{**ping_opts.__dict__, "log_level": "warning"})) as node:
        echo = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            pinger = Pinger(node, raw)
            pinger.wait_matched()
            lat = pinger.latencies_us()
            rate = pinger.throughput()
        finally:
            echo.terminate()
            echo.wait(10)
    return {"p50": statistics.median(lat), "p99": _pctl(lat, 0.99), "msgs_per_s": rate}


def run(args: Any = None) -> dict[str, Any]:
    runs: dict[tuple[str, str], list[dict[str, float]]] = {}
    for rep in range(REPS):
        for pair in ("rust_python", "python_python"):
            for via in ("raw", "ours") if rep % 2 == 0 else ("ours", "raw"):
                runs.setdefault((pair, via), []).append(measure(pair, via == "raw"))
    results = {
        k: {f: statistics.median(r[f] for r in v) for f in ("p50", "p99", "msgs_per_s")}
        for k, v in runs.items()
    }
    print(
        f"{REPS} alternating repetitions of {ROUNDS} round trips and a {BURST}-message burst; medians"
    )
    print(f"{'pair':15} {'via':5} {'p50 us':>9} {'p99 us':>9} {'msgs/s':>10} {'p50 ours/raw':>13}")
    # The ratio pairs runs taken next to each other, then takes the median.
    ratios = {
        pair: statistics.median(
            o["p50"] / r["p50"]
            for o, r in zip(runs[(pair, "ours")], runs[(pair, "raw")], strict=True)
        )
        for pair in ("rust_python", "python_python")
    }
    for pair in ("rust_python", "python_python"):
        raw, ours = results[(pair, "raw")], results[(pair, "ours")]
        for via, r in (("raw", raw), ("ours", ours)):
            ratio = f"{ratios[pair]:.3f}" if via == "ours" else ""
            print(
                f"{pair:15} {via:5} {r['p50']:9.1f} {r['p99']:9.1f} {r['msgs_per_s']:10.0f} {ratio:>13}"
            )
    print(
        f"goal: ours/raw p50 <= 1.10 (worst {max(ratios.values()):.3f}); "
        f"rust<->python p50 < 300 us ({results[('rust_python', 'ours')]['p50']:.0f} us)"
    )
    return {
        "overhead_ratio": round(max(ratios.values()), 3),
        "rust_python_rtt_p50_us": round(results[("rust_python", "ours")]["p50"], 1),
        "rust_python_rtt_p99_us": round(results[("rust_python", "ours")]["p99"], 1),
        "python_python_rtt_p50_us": round(results[("python_python", "ours")]["p50"], 1),
        "msgs_per_s": round(
            min(results[(p, "ours")]["msgs_per_s"] for p in ("rust_python", "python_python"))
        ),
    }


if __name__ == "__main__":
    print(run())
    sys.exit(0)
