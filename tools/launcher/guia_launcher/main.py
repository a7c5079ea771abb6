"""`guia-launch MANIFEST [--host robot|laptop|all]`: run what a host of a manifest runs.

Opens the host's router (when the manifest gives one), starts the services
with their parameters and the host's Zenoh config, prints their status and
liveliness, restarts crashed ones with back-off, and stops everything on
Ctrl-C or SIGTERM.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from pathlib import Path

import zenoh

from .manifest import ManifestError, load
from .supervisor import Launcher


def open_router(endpoint: str, zenoh_config: Path | None) -> zenoh.Session:
    conf = zenoh.Config.from_file(str(zenoh_config)) if zenoh_config else zenoh.Config()
    conf.insert_json5("mode", '"router"')
    conf.insert_json5("listen/endpoints", f'["{endpoint}"]')
    conf.insert_json5("connect/endpoints", "[]")
    conf.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(conf)


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="guia-launch", description=__doc__)
    p.add_argument("manifest", type=Path, help="deploy/sim.toml, deploy/robot.toml, ...")
    p.add_argument("--host", default="all", help="which host's services to run (default all)")
    p.add_argument("--log-dir", type=Path, help="service logs (default out/logs)")
    p.add_argument(
        "--state-file", type=Path, help="JSON status of every service, rewritten on change"
    )
    p.add_argument("--list", action="store_true", help="print what would run, and exit")
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        manifest = load(args.manifest, resolve=not args.list)
        specs = manifest.for_host(args.host)
    except ManifestError as exc:
        print(f"guia-launch: {exc}", file=sys.stderr)
        return 2
    if args.list:
        for s in specs:
            print(
                f"{s.name:16} host={s.host:8} impl={s.impl:16} {' '.join(s.argv(manifest.mesh_flags(s.host)))}"
            )
        return 0
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    hosts = {s.host for s in specs} if args.host == "all" else {args.host}
    routers = []
    for name in sorted(hosts):
        host = manifest.hosts[name]
        if host.router:
            routers.append(open_router(host.router, host.zenoh))
            print(f"launcher: router for host {name} on {host.router}")
    try:
        launcher = Launcher(
            manifest, host=args.host, log_dir=args.log_dir, state_file=args.state_file
        )
    except ManifestError as exc:
        print(f"guia-launch: {exc}", file=sys.stderr)
        return 2
    watch = routers[0] if routers else None
    if watch is not None:
        prefix = f"guia/{manifest.robot_id}/alive/"

        def on_alive(sample: zenoh.Sample) -> None:
            name = str(sample.key_expr).removeprefix(prefix)
            state = "up" if sample.kind == zenoh.SampleKind.PUT else "gone"
            print(f"launcher: alive/{name} {state}", flush=True)

        watch.liveliness().declare_subscriber(f"{prefix}*", on_alive)
    launcher.start()
    for spec in launcher.manual:
        command = " ".join(spec.argv(manifest.mesh_flags(spec.host)))
        print(f"launcher: {spec.name} is run by hand on {spec.host}: {command}", flush=True)
    start = time.monotonic()
    print(
        f"launcher: {len(specs)} services for host {args.host}; Ctrl-C stops them all", flush=True
    )
    stop.wait()
    print(f"launcher: stopping after {time.monotonic() - start:.1f} s", flush=True)
    launcher.stop()
    for r in routers:
        r.close()
    print("launcher: all stopped", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
