"""guia-nav2: `export MAP.xml OUT_DIR` writes Nav2's map.yaml + map.pgm;
`import map.yaml OUT.xml` turns an occupancy map into seed-format polygons."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .files import Nav2Error, export_nav2, import_nav2


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="guia-nav2", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    ex = sub.add_parser("export", help="a seed-format map to Nav2's map.yaml + map.pgm")
    ex.add_argument("map", type=Path)
    ex.add_argument("out_dir", type=Path)
    ex.add_argument("--resolution", type=float, default=0.05, help="metres per cell (0.05)")
    im = sub.add_parser("import", help="a Nav2 map.yaml (and its image) to a seed-format map")
    im.add_argument("yaml", type=Path)
    im.add_argument("out", type=Path)
    args = parser.parse_args(argv)
    try:
        if args.command == "export":
            yaml_path, pgm_path = export_nav2(args.map, args.out_dir, args.resolution)
            print(f"guia-nav2: wrote {yaml_path} and {pgm_path}")
        else:
            doc = import_nav2(args.yaml, args.out)
            print(
                f"guia-nav2: wrote {args.out}: {len(doc.obstacles)} obstacles, "
                f"wall band {doc.pared:g} cm, {doc.ancho:g} x {doc.alto:g} cm"
            )
    except Nav2Error as exc:
        print(f"guia-nav2: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
