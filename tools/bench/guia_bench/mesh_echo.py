"""Python echo for `bench mesh`, both ways at once (so the two figures come from one
process, interleaved): `bench/ping` -> `bench/pong` typed (ours) and
`bench/raw/ping` -> `bench/raw/pong` with plain Zenoh (the baseline)."""

from __future__ import annotations

import argparse

from guia.common.v1.common_pb2 import Pose2D
from guia_mesh import EVENT, Node, add_mesh_args


def main() -> None:
    parser = argparse.ArgumentParser()
    add_mesh_args(parser)
    args = parser.parse_args()
    node = Node("py_echo", args)
    session = node.session
    raw = session.declare_publisher(
        node.key("bench/raw/pong"),
        express=True,
        congestion_control=EVENT.congestion_control,
        priority=EVENT.priority,
    )
    session.declare_subscriber(node.key("bench/raw/ping"), lambda s: raw.put(s.payload))
    pong = node.publisher("bench/pong", Pose2D, EVENT)
    node.subscribe("bench/ping", Pose2D, pong.put)
    node.run()


if __name__ == "__main__":
    main()
