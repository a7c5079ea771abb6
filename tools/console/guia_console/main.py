"""guia-console: the remote console (TUI) and its scripting mode.

    guia-console [--connect tcp/HOST:7447]                 the TUI
    guia-console [mesh flags] send guide                   one command, waits for the ack
    guia-console [mesh flags] status [--json]              what the robot reports now
    guia-console [mesh flags] volume 0.6                   the sound service's volume, 0..1

Mesh flags go before the subcommand. Without `--connect` the console joins
the simulated robot of deploy/sim.toml (tcp/127.0.0.1:7447) in client mode.
Exit codes of `send`: 0 accepted, 1 refused, 2 no ack or robot unreachable,
64 bad command words.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from guia.brain.v1 import brain_pb2
from guia.sound.v1.sound_pb2 import SoundVolume
from guia_mesh import EVENT, MeshOptions, add_mesh_args, keys

from guia_console import commands
from guia_console.client import AckTimeout, ConsoleClient, open_node
from guia_console.status import format_lines

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
EXIT_REFUSED, EXIT_UNREACHABLE, EXIT_USAGE = 1, 2, 64


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="guia-console", description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter, epilog=commands.USAGE,
    )  # fmt: skip
    add_mesh_args(parser)
    parser.add_argument("--console-id", help="name of this console (default: host-pid-random)")
    parser.add_argument("--timeout-s", type=float, default=5.0,
                        help="scripting mode: how long to try to reach the robot")  # fmt: skip
    sub = parser.add_subparsers(dest="action")
    tui = sub.add_parser("tui", help="the interactive console (the default)")
    tui.add_argument("--release-s", type=float, default=0.6,
                     help="no key press for this long = key released: stop")  # fmt: skip
    tui.add_argument("--resend-s", type=float, default=0.2,
                     help="resend a held move this often (below teleop_timeout_s)")  # fmt: skip
    send = sub.add_parser("send", help="send one command and wait for its ack")
    send.add_argument("words", nargs=argparse.REMAINDER, help="the command (see below)")
    send.add_argument("--ack-timeout-s", type=float, default=2.0)
    relocalize = sub.add_parser(
        "relocalize", help="global localization (same as `send relocalize`)"
    )
    relocalize.add_argument("--ack-timeout-s", type=float, default=2.0)
    volume = sub.add_parser("volume", help="set the robot's sound volume (0 silent .. 1 full)")
    volume.add_argument("level", type=float, help="0 .. 1")
    status = sub.add_parser("status", help="print the robot's live state")
    status.add_argument("--json", action="store_true", help="one JSON object")
    status.add_argument("--wait-s", type=float, default=1.5,
                        help="listen this long before printing")  # fmt: skip
    return parser


def mesh_options(args: argparse.Namespace) -> MeshOptions:
    """The flags as MeshOptions; a console is a Zenoh client of the robot by default."""
    options = MeshOptions.from_args(args)
    if not options.connect and not options.config:
        options.connect = [DEFAULT_ENDPOINT]
    if options.mode is None and not options.config:
        options.mode = "client"
    return options


def _open_client(args: argparse.Namespace) -> ConsoleClient:
    node = open_node(mesh_options(args), deadline_s=args.timeout_s)
    assert node is not None  # no stop event: it returns a node or raises
    return ConsoleClient(node, console_id=args.console_id)


def run_send(args: argparse.Namespace) -> int:
    words = [w for w in getattr(args, "words", ["relocalize"]) if w != "--"]
    try:
        cmd = commands.parse_command(words)
    except commands.CommandError as exc:
        print(f"guia-console: {exc}", file=sys.stderr)
        return EXIT_USAGE
    try:
        client = _open_client(args)
    except ConnectionError as exc:
        print(f"guia-console: {exc}", file=sys.stderr)
        return EXIT_UNREACHABLE
    try:
        ack = _send_when_heard(client, cmd, args.ack_timeout_s, args.timeout_s)
    except AckTimeout as exc:
        print(f"guia-console: {exc}", file=sys.stderr)
        return EXIT_UNREACHABLE
    finally:
        client.node.close()
    verdict = "accepted" if ack.accepted else f"refused: {ack.reason or '-'}"
    print(f"{commands.describe(cmd)}: {verdict}")
    return 0 if ack.accepted else EXIT_REFUSED


def _send_when_heard(
    client: ConsoleClient, cmd: brain_pb2.Command, ack_timeout_s: float, reach_s: float
) -> brain_pb2.CommandAck:
    """Send once the brain's subscription is matched (a fresh session needs a moment)."""
    deadline = time.monotonic() + reach_s
    while not client.commands_matched() and time.monotonic() < deadline:
        time.sleep(0.02)
    if not client.commands_matched():
        client.refresh_alive(timeout_s=0.5)  # for the error message: who is there
    return client.send(cmd, timeout_s=ack_timeout_s)


def run_volume(args: argparse.Namespace) -> int:
    """Publish the volume once the sound service listens (range checked by it:
    a level outside 0..1 comes back as its `bad_volume` incident)."""
    try:
        node = open_node(mesh_options(args), deadline_s=args.timeout_s)
    except ConnectionError as exc:
        print(f"guia-console: {exc}", file=sys.stderr)
        return EXIT_UNREACHABLE
    assert node is not None
    try:
        pub = node.publisher(keys.SOUND_VOLUME, SoundVolume, EVENT)
        deadline = time.monotonic() + args.timeout_s
        while not pub.matching and time.monotonic() < deadline:
            time.sleep(0.02)
        if not pub.matching:
            print("guia-console: no sound service listens on sound/volume", file=sys.stderr)
            return EXIT_UNREACHABLE
        pub.put(SoundVolume(volume=args.level))
        time.sleep(0.1)  # let the event leave before the session closes
    finally:
        node.close()
    print(f"volume {args.level:g}: sent")
    return 0


def run_status(args: argparse.Namespace) -> int:
    try:
        client = _open_client(args)
    except ConnectionError as exc:
        print(f"guia-console: {exc}", file=sys.stderr)
        return EXIT_UNREACHABLE
    try:
        time.sleep(max(args.wait_s, 0.0))
        client.refresh_alive()
        snap = client.status.to_dict(time.monotonic())
    finally:
        client.node.close()
    if args.json:
        print(json.dumps(snap, sort_keys=True))
        return 0
    for name, line in format_lines(snap).items():
        print(f"{name:10} {line}")
    for item in snap["incidents"][-10:]:
        print(f"incident [{item['severity']}] {item['source']} {item['kind']}: {item['detail']}")
    return 0


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.action in ("send", "relocalize"):
        return run_send(args)
    if args.action == "status":
        return run_status(args)
    if args.action == "volume":
        return run_volume(args)
    from guia_console.tui import run_tui  # Textual only for the TUI

    return run_tui(
        mesh_options(args), console_id=args.console_id,
        release_s=getattr(args, "release_s", 0.6), resend_s=getattr(args, "resend_s", 0.2),
    )  # fmt: skip


if __name__ == "__main__":
    sys.exit(main())
