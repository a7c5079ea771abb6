"""The console's Textual TUI (the seed's Consola Remota and console window, Fig 38).

Keyboard only. Teleop keys move the robot while held (key repeat) and stop
it when released; the command line takes the same words as `guia-console
send`. The mesh is reached from a worker thread; the screen refreshes from a
timer, so nothing of Zenoh runs on Textual's event loop.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import Any

from guia.brain.v1 import brain_pb2
from guia_mesh import MeshOptions
from textual import events, work
from textual.app import App, ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.css.query import NoMatches
from textual.widgets import Header, Input, RichLog, Static

from guia_console import commands
from guia_console.client import ConsoleClient, open_node
from guia_console.status import format_lines
from guia_console.teleop import KEYS, STOP, KeyRepeat

HELP = (
    "teleop (user mode): q w e / a s d / z x c or arrows, s/space stop · "
    "u user · m automatic · g guide · p presentation · o set pose · r relocalize · "
    ": command · ctrl+q quit"
)


LINK_LOST_S = 2.0


@dataclass
class Pending:
    seq: int
    text: str
    sent_s: float
    quiet_if_ok: bool


class ConsoleApp(App[None]):
    """The remote console."""

    CSS = """
    #status { width: 60; border: round $accent; padding: 0 1; }
    #logs { width: 1fr; }
    #incidents { height: 1fr; border: round $warning; }
    #log { height: 1fr; border: round $primary; }
    #bottom { dock: bottom; height: auto; }
    #help { height: auto; color: $text-muted; padding: 0 1; }
    """
    TITLE = "guia console"
    BINDINGS = [Binding("ctrl+q", "quit", "quit", priority=True)]

    def __init__(self, options: MeshOptions, *, console_id: str | None = None,
                 ack_timeout_s: float = 2.0, release_s: float = 0.6, resend_s: float = 0.2,
                 refresh_s: float = 0.1) -> None:  # fmt: skip
        super().__init__()
        self.options = options
        self.console_id = console_id
        self.ack_timeout_s = ack_timeout_s
        self.refresh_s = refresh_s
        self.client: ConsoleClient | None = None
        self.teleop = KeyRepeat(release_s=release_s, resend_s=resend_s)
        self._pending: dict[int, Pending] = {}
        self._intervals: list[Any] = []
        self._last_refusal = ""
        self._stop = threading.Event()
        self._incidents_shown = 0
        self._endpoint = ", ".join(options.connect) or "(scouting)"

    # -- layout ------------------------------------------------------------------
    def compose(self) -> ComposeResult:
        yield Header()
        with Horizontal():
            yield Static("connecting…", id="status")
            with Vertical(id="logs"):
                yield RichLog(id="incidents", max_lines=500, wrap=True, markup=True)
                yield RichLog(id="log", max_lines=500, wrap=True, markup=True)
        with Vertical(id="bottom"):
            yield Static(HELP, id="help")
            yield Input(placeholder="command (e.g. pose 1.0 1.0 90, guide, goto 3 2) — Esc leaves",
                        id="cmd", select_on_focus=False)  # fmt: skip

    def on_mount(self) -> None:
        self.query_one("#incidents", RichLog).border_title = "incidents"
        self.query_one("#log", RichLog).border_title = "commands"
        self.query_one("#status", Static).border_title = "robot"
        self.sub_title = f"connecting to {self._endpoint}"
        self.set_focus(None)
        self.connect()
        self._intervals = [
            self.set_interval(self.refresh_s, self.update_screen),
            self.set_interval(0.05, self.teleop_tick),
            self.set_interval(1.0, self.poll_alive),
        ]

    # -- the mesh (worker threads) -----------------------------------------------------
    @work(thread=True, exclusive=True, group="connect")
    def connect(self) -> None:
        node = open_node(self.options, retry_s=1.0, stop=self._stop)
        if node is None:
            return
        self.client = ConsoleClient(node, console_id=self.console_id)
        self.client.refresh_alive()

    @work(thread=True, exclusive=True, group="alive")
    def poll_alive(self) -> None:
        if self.client is not None and not self._stop.is_set():
            self.client.refresh_alive(timeout_s=0.8)

    def on_unmount(self) -> None:
        for timer in self._intervals:
            timer.stop()
        self._stop.set()
        client, self.client = self.client, None
        if client is not None:
            if self.teleop.moving:
                client.post(commands.teleop(STOP))
            client.node.close()

    # -- sending -------------------------------------------------------------------
    def send(self, cmd: brain_pb2.Command, *, quiet_if_ok: bool = False) -> bool:
        """Post a command; its ack (or its absence) shows in the command log later."""
        if self.client is None:
            self.log_line(f"[red]not connected[/]: {commands.describe(cmd)} not sent")
            return False
        seq = self.client.post(cmd)
        text = commands.describe(cmd)
        self._pending[seq] = Pending(seq, text, time.monotonic(), quiet_if_ok)
        if not quiet_if_ok:
            self.log_line(f"→ {text} (#{seq})")
        return True

    def log_line(self, text: str) -> None:
        try:
            self.query_one("#log", RichLog).write(text)
        except NoMatches:  # closing
            pass

    def _drain_acks(self) -> None:
        if self.client is None:
            return
        now = time.monotonic()
        for seq, pending in list(self._pending.items()):
            ack = self.client.forget_ack(seq)
            if ack is not None:
                del self._pending[seq]
                if not ack.accepted:
                    line = f"[red]✗ {pending.text} refused[/]: {ack.reason or '-'}"
                    if line != self._last_refusal:  # a held key is refused once, not 5 times/s
                        self.log_line(line)
                    self._last_refusal = line
                else:
                    self._last_refusal = ""
                    if not pending.quiet_if_ok:
                        self.log_line(f"[green]✓ {pending.text}[/]")
            elif now - pending.sent_s > self.ack_timeout_s:
                del self._pending[seq]
                self.log_line(f"[yellow]? {pending.text}: no ack within {self.ack_timeout_s} s[/]")

    # -- screen refresh --------------------------------------------------------------
    def update_screen(self) -> None:
        try:
            self._update_screen()
        except NoMatches:  # the widgets are gone: the app is closing
            pass

    def _update_screen(self) -> None:
        self._drain_acks()
        status = self.query_one("#status", Static)
        if self.client is None:
            status.update(f"connecting to {self._endpoint}…")
            return
        snap = self.client.status.to_dict(time.monotonic())
        lines = format_lines(snap)
        age = snap["age_s"]
        # The localizer publishes a pose for every odometry pose (0.1 s): 2 s without any
        # message is a lost link.
        if age is None:
            link = "no data yet"
        elif age < LINK_LOST_S:
            link = "up"
        else:
            link = f"[red]disconnected[/] (nothing for {age:.0f} s; pose is stale)"
        plain_link = "disconnected" if age is not None and age >= LINK_LOST_S else link
        self.sub_title = f"{self._endpoint} · link {plain_link} · {self.client.console_id}"
        teleop = commands.describe(commands.teleop(self.teleop.move)).removeprefix("teleop ")
        rows = [
            ("state", lines["state"]),
            ("goal", lines["goal"]),
            ("pose", lines["pose"]),
            ("localizer", lines["localizer"]),
            ("battery", lines["battery"]),
            ("sound", lines["sound"]),
            ("planner", lines["local"]),
            ("safety", lines["safety"]),
            ("teleop", teleop),
            ("link", link),
            ("alive", lines["alive"]),
        ]
        status.update("\n".join(f"[b]{label:<10}[/]{text}" for label, text in rows))
        incidents = snap["incidents"]
        log = self.query_one("#incidents", RichLog)
        # The status keeps the last N; show those not shown yet.
        total = snap["incidents_seen"]
        for item in incidents[
            len(incidents) - min(total - self._incidents_shown, len(incidents)) :
        ]:
            color = {"error": "red", "warning": "yellow"}.get(item["severity"], "white")
            where = f"[{item['source']}] {item['kind']}: {item['detail']}"
            log.write(f"[{color}]{item['severity']}[/] {where}")
        self._incidents_shown = total

    def teleop_tick(self) -> None:
        move = self.teleop.tick(time.monotonic())
        if move is not None:
            self.send(commands.teleop(move), quiet_if_ok=True)

    # -- keys ------------------------------------------------------------------
    def on_key(self, event: events.Key) -> None:
        if isinstance(self.focused, Input):
            if event.key == "escape":
                self.set_focus(None)
                event.stop()
            return
        key = event.key
        if key in KEYS:
            move = self.teleop.press(KEYS[key], time.monotonic())
            if move is not None:
                self.send(commands.teleop(move), quiet_if_ok=True)
            event.stop()
            return
        words = {
            "u": ["user"],
            "m": ["auto"],
            "g": ["guide"],
            "p": ["presentation"],
            "r": ["relocalize"],
        }.get(key)
        if words is not None:
            self.send(commands.parse_command(words))
            event.stop()
        elif key in ("o", "colon"):
            field = self.query_one("#cmd", Input)
            field.value = "pose " if key == "o" else ""
            field.cursor_position = len(field.value)
            self.set_focus(field)
            event.stop()

    def on_input_submitted(self, event: Input.Submitted) -> None:
        text = event.value.strip()
        event.input.value = ""
        self.set_focus(None)
        if not text:
            return
        try:
            cmd = commands.parse_command(text.split())
        except commands.CommandError as exc:
            self.log_line(f"[red]{str(exc).splitlines()[0]}[/]")
            return
        self.send(cmd)


def run_tui(options: MeshOptions, **kwargs: Any) -> int:
    ConsoleApp(options, **kwargs).run()
    return 0
