"""`just bench idle`: CPU of every deploy/sim service, idle, over 10 s.

The whole of deploy/sim runs under the launcher (its own router port and
robot id); once every liveliness token is up and Zenoh's start-up threads
have retired (11 s), the CPU time of each service (all threads, and any child it spawned)
is read from /proc (per thread, in ns) before and after 10 s. Baseline, same run: one bare
Python node on the mesh, idle, over the same 10 s. Goal: all services
together under 1 % of one core.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
import uuid
from collections import Counter
from pathlib import Path
from typing import Any

from guia_launcher import Launcher, load
from guia_launcher.main import open_router
from guia_mesh import MeshOptions
from guia_testing.mesh import free_port
from guia_testing.probe import Probe

from .procstat import descendants, sample, used_s

REPO = Path(__file__).resolve().parents[3]
WINDOW_S = 10.0
SETTLE_S = 11.0


def run(args: Any = None) -> dict[str, Any]:
    manifest = load(REPO / "deploy" / "sim.toml")
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    manifest.robot_id = f"idle{uuid.uuid4().hex[:6]}"
    tmp = Path(tempfile.mkdtemp(prefix="guia-idle-"))
    zconf = tmp / "zenoh.json5"
    # deploy/sim's own Zenoh config, on this run's router port.
    sim_conf = (REPO / "deploy" / "zenoh" / "sim.json5").read_text()
    zconf.write_text(sim_conf.replace("tcp/127.0.0.1:7447", endpoint))
    for host in manifest.hosts.values():
        host.zenoh = zconf
    router = open_router(endpoint, None)
    launcher = Launcher(manifest, log_dir=tmp / "logs", echo=None)
    probe = Probe(
        MeshOptions(
            mode="peer",
            connect=[endpoint],
            listen=["tcp/127.0.0.1:0"],
            no_multicast_scouting=True,
            robot_id=manifest.robot_id,
            log_level="warning",
        )
    )
    baseline = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "guia_bench.mesh_echo",
            "--mode",
            "peer",
            "--connect",
            endpoint,
            "--listen",
            "tcp/127.0.0.1:0",
            "--no-multicast-scouting",
            "--robot-id",
            manifest.robot_id,
            "--log-level",
            "warning",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        launcher.start()
        names = [c.spec.name for c in launcher.children]
        expected = {c.spec.impl for c in launcher.children}  # node names are implementation names
        deadline = time.monotonic() + 60
        seen: set[str] = set()  # a liveliness query may come back short on a loaded machine
        while not expected <= seen and time.monotonic() < deadline:
            seen |= probe.alive()
            time.sleep(0.2)
        missing = expected - seen
        if missing:
            print(f"warning: not alive after 60 s: {sorted(missing)} (see {tmp / 'logs'})")
        # Zenoh's start-up threads (connecting to the peers) retire after 10 s idle:
        # let them go first, or their exit hides the time they used in the window.
        print(f"all up; settling {SETTLE_S:.0f} s, then measuring {WINDOW_S:.0f} s", flush=True)
        time.sleep(SETTLE_S)
        pids = {c.spec.name: c.proc.pid for c in launcher.children if c.proc is not None}
        trees = {name: descendants([pid]) for name, pid in pids.items()}
        counts: Counter[str] = Counter()  # what still flows on the mesh while idle
        prefix = probe.node.key("x")[:-1]
        sniffer = probe.node.session.declare_subscriber(
            probe.node.key("**"), lambda s: counts.update([str(s.key_expr).removeprefix(prefix)])
        )
        before = {name: sample(tree) for name, tree in trees.items()}
        base_before = sample([baseline.pid])
        t0 = time.monotonic()
        time.sleep(WINDOW_S)
        dt = time.monotonic() - t0
        after = {name: sample(tree) for name, tree in trees.items()}
        base_after = sample([baseline.pid])
        sniffer.undeclare()
        crashed = launcher.crashed()
    finally:
        launcher.stop()
        baseline.terminate()
        try:
            baseline.wait(10)
        except subprocess.TimeoutExpired:  # a loaded machine: do not let it outlive the bench
            baseline.kill()
            baseline.wait(10)
        probe.close()
        router.close()
    used = {n: used_s(before[n], after[n]) for n in names if n in before}
    per = {n: 100.0 * sum(threads.values()) / dt for n, threads in used.items()}
    base = 100.0 * sum(used_s(base_before, base_after).values()) / dt
    total = sum(per.values())
    exited = Counter(
        f"{n}/{before[n].names[k]}" for n in used for k in before[n].threads - after[n].threads
    )
    print(f"{'service':16} {'% of a core':>12} {'x bare node':>12}")
    for name, pct in per.items():
        ratio = f"{pct / base:.1f}" if base > 0 else "-"
        print(f"{name:16} {pct:12.3f} {ratio:>12}")
    print(f"{'bare node':16} {base:12.3f} {'1.0':>12}")
    busiest = sorted(
        ((100.0 * cpu / dt, n, after[n].names[k]) for n, threads in used.items()
         for k, cpu in threads.items()),
        reverse=True,
    )  # fmt: skip
    busy = ", ".join(f"{n}/{t} {pct:.3f}" for pct, n, t in busiest[:8])
    print(f"busiest threads (% of a core): {busy}")
    flows = ", ".join(f"{key} {n / dt:.1f}" for key, n in counts.most_common())
    print(f"messages/s on the mesh while idle: {flows or 'none'}")
    if exited:
        print(f"note: threads exited inside the window, their time not counted: {dict(exited)}")
    print(
        f"{'total':16} {total:12.3f}   (goal < 1 %; window {dt:.1f} s; crashed: {crashed or 'none'})"
    )
    if missing or crashed:
        print(
            f"INCOMPLETE: not every service ran (missing {sorted(missing)}, crashed {crashed}); logs in {tmp / 'logs'}"
        )
        return {"cpu_percent_of_core": None, "incomplete": sorted(set(missing) | set(crashed))}
    return {"cpu_percent_of_core": round(total, 3)}
