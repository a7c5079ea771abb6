"""The console on the mesh: subscriptions that feed `RobotStatus`, commands with acks.

Thin adapter over `guia_mesh.Node`. `Connection` keeps trying to open the
session until the robot's endpoint answers (the console may start before the
robot, or across a wifi that comes and goes); once open, Zenoh itself
re-establishes a lost link.
"""

from __future__ import annotations

import os
import socket
import threading
import time
import uuid
from collections.abc import Callable

from guia.base.v1 import base_pb2, safety_pb2
from guia.brain.v1 import brain_pb2
from guia.common.v1 import common_pb2
from guia.localizer.v1 import localizer_pb2
from guia.nav.v1 import nav_pb2
from guia.sound.v1 import sound_pb2
from guia_mesh import EVENT, STREAM, MeshOptions, Node, keys

from guia_console.status import RobotStatus


class AckTimeout(TimeoutError):
    """The brain did not acknowledge a command in time."""


def default_console_id() -> str:
    """Unique per console process: host, pid and a random suffix (seq restarts at 1)."""
    return f"console-{socket.gethostname()}-{os.getpid()}-{uuid.uuid4().hex[:4]}"


class ConsoleClient:
    """One console's view of the robot and its command channel to the brain."""

    def __init__(
        self,
        node: Node,
        *,
        console_id: str | None = None,
        on_change: Callable[[str], None] | None = None,
        now_s: Callable[[], float] = time.monotonic,
    ) -> None:
        self.node = node
        self.console_id = console_id or default_console_id()
        self.status = RobotStatus()
        self._now_s = now_s
        self._on_change = on_change or (lambda _key: None)
        self._seq = 0
        self._acks: dict[int, brain_pb2.CommandAck] = {}
        self._cond = threading.Condition()
        self._commands = node.publisher(keys.BRAIN_COMMAND, brain_pb2.Command, EVENT)
        s = self.status
        self._feed(keys.LOCALIZER_POSE, localizer_pb2.LocalizedPose, s.on_localized_pose, STREAM)
        self._feed(keys.LOCALIZER_STATE, localizer_pb2.LocalizerState, s.on_localizer_state, EVENT)
        self._feed(keys.BRAIN_STATE, brain_pb2.BrainState, s.on_brain_state, EVENT)
        self._feed(keys.BASE_BATTERY, base_pb2.Battery, s.on_battery, STREAM)
        self._feed(keys.INCIDENTS, common_pb2.Incident, s.on_incident, EVENT)
        self._feed(keys.SOUND_STARTED, sound_pb2.SoundStarted, s.on_sound_started, EVENT)
        self._feed(keys.SOUND_FINISHED, sound_pb2.SoundFinished, s.on_sound_finished, EVENT)
        self._feed(keys.LOCAL_PLANNER_STATUS, nav_pb2.LocalStatus, s.on_local_status, EVENT)
        self._feed(keys.SAFETY_MONITOR, safety_pb2.SafetyMonitorState, s.on_safety, EVENT)
        node.subscribe(keys.BRAIN_COMMAND_ACK, brain_pb2.CommandAck, self._on_ack, qos=EVENT)

    def _feed(self, key: str, msg_type: type, update: Callable, qos: object) -> None:
        def on_msg(msg: object) -> None:
            update(msg, self._now_s())
            self._on_change(key)

        self.node.subscribe(key, msg_type, on_msg, qos=qos)  # type: ignore[arg-type]

    def _on_ack(self, ack: brain_pb2.CommandAck) -> None:
        if ack.console_id != self.console_id:
            return  # another console's
        with self._cond:
            self._acks[ack.seq] = ack
            self._cond.notify_all()
        self._on_change(keys.BRAIN_COMMAND_ACK)

    # -- commands --------------------------------------------------------------
    def post(self, cmd: brain_pb2.Command) -> int:
        """Send a command without waiting; returns its seq (see `wait_ack`)."""
        with self._cond:
            self._seq += 1
            seq = self._seq
        out = brain_pb2.Command()
        out.CopyFrom(cmd)
        out.console_id = self.console_id
        out.seq = seq
        out.stamp_s = self.node.clock.now()
        if out.WhichOneof("command") == "teleop" and not out.teleop.source:
            out.teleop.source = self.console_id
        self._commands.put(out)
        return seq

    def wait_ack(self, seq: int, timeout_s: float) -> brain_pb2.CommandAck:
        """The brain's ack of `seq`; AckTimeout when none arrives within `timeout_s`."""
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while seq not in self._acks:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise AckTimeout(
                        f"no ack from the brain for command {seq} within {timeout_s} s "
                        f"(is the brain running? alive: {', '.join(self.status.alive) or 'nobody'})"
                    )
                self._cond.wait(left)
            return self._acks.pop(seq)

    def commands_matched(self) -> bool:
        """True when some subscriber (the brain) listens on `brain/command`."""
        return self._commands.matching

    def send(self, cmd: brain_pb2.Command, *, timeout_s: float = 2.0) -> brain_pb2.CommandAck:
        """Send and wait for the brain's ack."""
        return self.wait_ack(self.post(cmd), timeout_s)

    def forget_ack(self, seq: int) -> brain_pb2.CommandAck | None:
        """Take the ack of `seq` if it has arrived (for commands posted without waiting)."""
        with self._cond:
            return self._acks.pop(seq, None)

    # -- presence --------------------------------------------------------------
    def refresh_alive(self, timeout_s: float = 1.0) -> list[str]:
        """The services whose `alive/<name>` token is up; stored in the status too."""
        prefix = self.node.key(keys.ALIVE) + "/"
        names = []
        for reply in self.node.session.liveliness().get(
            self.node.key(f"{keys.ALIVE}/*"), timeout=timeout_s
        ):
            if reply.ok is not None:
                names.append(str(reply.ok.key_expr).removeprefix(prefix))
        self.status.set_alive(names)
        return sorted(names)


def open_node(
    options: MeshOptions,
    *,
    name: str = "console",
    retry_s: float = 1.0,
    deadline_s: float | None = None,
    stop: threading.Event | None = None,
) -> Node | None:
    """Open a Node, retrying every `retry_s` while the endpoint refuses.

    Returns None when `deadline_s` (seconds from now) passes or `stop` is set.
    """  # fmt: skip
    end = None if deadline_s is None else time.monotonic() + deadline_s
    last_error = ""
    while True:
        try:
            return Node(name, options)
        except Exception as exc:  # zenoh: "Unable to connect to any of [...]"
            last_error = str(exc)
        if end is not None and time.monotonic() >= end:
            raise ConnectionError(
                f"cannot reach the robot at {', '.join(options.connect) or '(scouting)'} "
                f"within {deadline_s} s: {last_error}"
            )
        if stop is not None and stop.wait(retry_s):
            return None
        if stop is None:
            time.sleep(retry_s)
