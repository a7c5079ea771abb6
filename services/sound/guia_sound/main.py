"""guia-sound: the robot's voice (seed "SalidaSonido")."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from guia_mesh import Node, add_mesh_args

from .player import missing_files
from .service import SoundService
from .sinks import SinkError, open_sink
from .sound_list import SoundListError, load_sound_list


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="guia-sound", description=__doc__)
    add_mesh_args(parser)
    parser.add_argument("--sounds", required=True, help="sound list file (the seed's sonidos.xml)")
    parser.add_argument(
        "--output",
        choices=["auto", "null", "device"],
        default="auto",
        help="auto: the sound card if one opens, else a null sink timed on the mesh clock",
    )
    parser.add_argument("--volume", type=float, default=1.0, help="initial volume in [0, 1]")
    args = parser.parse_args(argv)
    if not 0.0 <= args.volume <= 1.0:
        parser.error(f"--volume {args.volume}: must be in [0, 1]")
    try:
        sounds = load_sound_list(Path(args.sounds))
    except SoundListError as exc:
        sys.exit(f"guia-sound: {exc}")
    node = Node("sound", args)
    try:
        sink = open_sink(args.output, node.clock, sim_clock=node.clock.sim)
    except SinkError as exc:
        node.close()
        sys.exit(f"guia-sound: --output {args.output}: {exc}")
    node.log.info("sound list", file=args.sounds, sounds=len(sounds), output=sink.name)
    service = SoundService(node, sounds, sink, args.volume)
    for sound_id, path, reason in missing_files(sounds):
        # Reported now and again each time it is asked for; the others still play.
        node.incident("sound_unreadable", f"sound '{sound_id}' ({path}): {reason}", code=602)
    node.run(on_stop=service.close)


if __name__ == "__main__":
    main()
