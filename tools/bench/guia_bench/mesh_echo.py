"""Python echo for `bench mesh`: `bench/ping` -> `bench/pong`, typed (ours) or raw Zenoh."""

from __future__ import annotations

import argparse
import threading

import zenoh
from guia_mesh import EVENT, Node, add_mesh_args


def main() -> None:
    parser = argparse.ArgumentParser()
    add_mesh_args(parser)
    parser.add_argument("--raw", action="store_true")
    args = parser.parse_args()
    node = Node("py_echo", args)
    if args.raw:
        session = node.session
        pub = session.declare_publisher(
            node.key("bench/pong"), express=True, congestion_control=zenoh.CongestionControl.BLOCK
        )
        session.declare_subscriber(node.key("bench/ping"), lambda s: pub.put(s.payload))
    else:
        from guia.common.v1.common_pb2 import Pose2D

        pong = node.publisher("bench/pong", Pose2D, EVENT)
        node.subscribe("bench/ping", Pose2D, pong.put)
    node.run()
    threading.Event().set()


if __name__ == "__main__":
    main()
