"""A service's presence on the mesh: session, typed pub/sub/query, liveliness, clock, log."""

from __future__ import annotations

import argparse
import atexit
import json
import os
import signal
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

import zenoh
from google.protobuf.message import DecodeError, Message

from . import keys
from .args import MeshOptions
from .clock import Clock
from .log import Log

M = TypeVar("M", bound=Message)
R = TypeVar("R", bound=Message)


#: The environment variable naming the directory where each node writes
#: `<name>.<pid>.json`, the list of what it declared, once ready and at close.
DECLARED_KEYS_ENV = "GUIA_DECLARED_KEYS"


@dataclass(frozen=True)
class Declared:
    """One thing a node declared on the mesh (or asked): what `GUIA_DECLARED_KEYS` reports."""

    kind: str  # publisher | subscriber | queryable | query | liveliness | watch (of alive/*)
    key: str  # relative: base/odom, alive/brain
    type: str = ""  # the message's full name (a query's or queryable's request)
    reply: str = ""  # a query's or queryable's reply


class MeshError(Exception):
    """A mesh operation failed: no reply, a timeout, an error reply, a bad key."""


@dataclass(frozen=True)
class Qos:
    """A QoS class of proto/KEYS.md."""

    name: str
    congestion_control: zenoh.CongestionControl
    priority: zenoh.Priority
    keep_last: bool


EVENT = Qos("event", zenoh.CongestionControl.BLOCK, zenoh.Priority.INTERACTIVE_HIGH, False)
STREAM = Qos("stream", zenoh.CongestionControl.DROP, zenoh.Priority.DATA, True)


def encoding_for(msg_type: type[Message]) -> zenoh.Encoding:
    return zenoh.Encoding.APPLICATION_PROTOBUF.with_schema(msg_type.DESCRIPTOR.full_name)


def decode(msg_type: type[M], payload: bytes, encoding: str | None) -> M:
    """Decode `payload` as `msg_type`; raise ValueError naming what is wrong."""
    name = msg_type.DESCRIPTOR.full_name
    if encoding:
        base, _, schema = encoding.partition(";")
        if base not in ("application/protobuf", "zenoh/bytes"):
            raise ValueError(f"encoding {encoding!r} is not protobuf (expected {name})")
        if schema and schema != name:
            raise ValueError(f"message is a {schema}, expected {name}")
    msg = msg_type()
    try:
        msg.ParseFromString(payload)
    except DecodeError as exc:
        raise ValueError(f"bytes do not decode as {name}: {exc}") from exc
    return msg


class Publisher:
    """Puts messages of one type on one key with one QoS."""

    def __init__(self, node: Node, key: str, msg_type: type[Message], qos: Qos) -> None:
        self.key = key
        self.msg_type = msg_type
        self.qos = qos
        self._pub = node.session.declare_publisher(
            key,
            encoding=encoding_for(msg_type),
            congestion_control=qos.congestion_control,
            priority=qos.priority,
            express=True,
        )

    def put(self, msg: Message) -> None:
        if not isinstance(msg, self.msg_type):
            raise TypeError(
                f"{self.key} carries {self.msg_type.DESCRIPTOR.full_name}, got {type(msg).__name__}"
            )
        self._pub.put(msg.SerializeToString())

    @property
    def matching(self) -> bool:
        """True while some subscriber on the mesh matches this key."""
        return bool(self._pub.matching_status.matching)  # type: ignore[attr-defined]

    def undeclare(self) -> None:
        self._pub.undeclare()


class _Latest:
    """Keep-last delivery: a worker runs the callback on the newest sample only."""

    def __init__(self, callback: Callable[[Any], None], log: Log, key: str) -> None:
        self._callback = callback
        self._log = log
        self._key = key
        self._cond = threading.Condition()
        self._pending: Any = None
        self._has = False
        self._closed = False
        self._thread = threading.Thread(target=self._run, name=f"latest:{key}", daemon=True)
        self._thread.start()

    def offer(self, msg: Any) -> None:
        with self._cond:
            self._pending = msg
            self._has = True
            self._cond.notify()

    def _run(self) -> None:
        while True:
            with self._cond:
                while not self._has and not self._closed:
                    self._cond.wait()
                if self._closed:
                    return
                msg, self._has = self._pending, False
            _call(self._callback, msg, self._log, self._key)

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify()


def _call(callback: Callable[[Any], None], msg: Any, log: Log, key: str) -> None:
    try:
        callback(msg)
    except Exception as exc:  # a handler's bug is logged, the service goes on
        log.error("handler failed", key=key, error=f"{type(exc).__name__}: {exc}")


class Node:
    """One service on the mesh.

    >>> # node = Node("brain", args); node.publisher("brain/state", BrainState, EVENT)
    """

    def __init__(self, name: str, args: argparse.Namespace | MeshOptions) -> None:
        self.name = name
        self.options = MeshOptions.from_args(args)
        self.robot_id = self.options.robot_id
        self.log = Log(name, self.options.log_level)
        self.clock = Clock(sim=self.options.clock == "sim")
        self.malformed = 0
        self._closers: list[Callable[[], None]] = []
        self._stop = threading.Event()
        self._wake_fd: int | None = None  # written to by stop() while run() sleeps
        self._declared: list[Declared] = []
        self._declared_lock = threading.Lock()
        self.session = zenoh.open(self.options.zenoh_config())
        atexit.register(self.close)  # an unclosed session would hang the interpreter's exit
        if self.clock.sim:
            from guia.common.v1.common_pb2 import Clock as ClockMsg

            self.subscribe(
                keys.CLOCK,
                ClockMsg,
                lambda c: self.clock.update(c.sim_time_s, c.rate, c.paused, c.seq),
                qos=EVENT,
            )
        from guia.common.v1.common_pb2 import Incident

        # Declared now, not at the first incident: a publisher declared just before
        # its first put can lose it while the router's subscriber list is on its way
        # (Zenoh's writer-side filtering), and a first incident is often a last word.
        self._incident_pub = self.publisher(keys.INCIDENTS, Incident, EVENT)
        self._incident_seq = 0
        self._token: Any = None
        self.log.info("on the mesh", robot_id=self.robot_id, clock=self.options.clock)

    def ready(self) -> None:
        """Declare the liveliness token `alive/<name>`: the service is fully declared.

        `run()` calls it; a service with a loop of its own calls it once its
        publishers, subscribers and queryables exist, so that whoever waits for
        the token can rely on them.
        """
        if self._token is None:
            rel = f"{keys.ALIVE}/{self.name}"
            self._record("liveliness", rel)
            self._token = self.session.liveliness().declare_token(self.key(rel))
            self.write_declared()

    def key(self, rel: str) -> str:
        """The absolute key of `rel`: guia/<robot_id>/<rel>."""
        if not rel or rel.startswith("/") or rel.endswith("/"):
            raise MeshError(f"bad relative key {rel!r}")
        return f"guia/{self.robot_id}/{rel}"

    # -- what was declared ------------------------------------------------------
    def _record(self, kind: str, rel: str, msg_type: Any = None, reply_type: Any = None) -> None:
        entry = Declared(
            kind,
            rel,
            msg_type.DESCRIPTOR.full_name if msg_type is not None else "",
            reply_type.DESCRIPTOR.full_name if reply_type is not None else "",
        )
        with self._declared_lock:
            if entry not in self._declared:
                self._declared.append(entry)

    @property
    def declared(self) -> list[Declared]:
        """What this node declared so far (and the keys it asked or may ask)."""
        with self._declared_lock:
            return list(self._declared)

    def asks(self, rel: str, request_type: type[Message], reply_type: type[Message]) -> None:
        """Declare up front that this node may `query(rel, ...)` (on some code path only).

        Nothing goes on the wire; the declaration is only reported
        (`GUIA_DECLARED_KEYS`). `query` records its key too, when it asks.
        """
        self._record("query", rel, request_type, reply_type)

    def write_declared(self) -> None:
        """Write `declared` to `$GUIA_DECLARED_KEYS/<name>.<pid>.json` when the variable is set."""
        out = os.environ.get(DECLARED_KEYS_ENV)
        if not out:
            return
        doc = {"node": self.name, "declared": [vars(d) for d in self.declared]}
        path = os.path.join(out, f"{self.name}.{os.getpid()}.json")
        try:
            with open(path, "w") as f:
                json.dump(doc, f)
        except OSError as exc:
            self.log.warning("could not write the declared keys", path=path, error=str(exc))

    # -- pub/sub -------------------------------------------------------------
    def publisher(self, rel: str, msg_type: type[Message], qos: Qos) -> Publisher:
        pub = Publisher(self, self.key(rel), msg_type, qos)
        self._record("publisher", rel, msg_type)
        return pub

    def subscribe(
        self,
        rel: str,
        msg_type: type[M],
        callback: Callable[[M], None],
        *,
        qos: Qos = EVENT,
        with_key: bool = False,
    ) -> Any:
        """Call `callback(msg)` (or `callback(msg, key)` with `with_key`) for each valid sample.

        `rel` may hold wildcards (`alive/*`). With `qos=STREAM` only the newest
        sample is handed over when the callback is slower than the stream.
        Malformed samples are logged with their key and dropped.
        """
        key = self.key(rel)
        self._record("subscriber", rel, msg_type)
        latest: _Latest | None = None
        deliver: Callable[[Any], None]
        if with_key:
            deliver = lambda pair: callback(*pair)  # noqa: E731
        else:
            deliver = callback  # type: ignore[assignment]
        if qos.keep_last:
            latest = _Latest(deliver, self.log, key)

        expected = encoding_for(msg_type)
        parse = msg_type.FromString
        log = self.log

        def on_sample(sample: zenoh.Sample) -> None:
            # Hot path: the expected encoding compares equal without string work.
            try:
                if sample.encoding == expected:
                    msg = parse(sample.payload.to_bytes())
                else:
                    msg = decode(msg_type, sample.payload.to_bytes(), str(sample.encoding))
            except (ValueError, DecodeError) as exc:
                self.malformed += 1
                log.warning("dropped malformed message", key=str(sample.key_expr), error=str(exc))
                return
            item = (msg, str(sample.key_expr)) if with_key else msg
            if latest is not None:
                latest.offer(item)
                return
            try:
                deliver(item)  # type: ignore[arg-type]
            except Exception as exc:  # a handler's bug is logged, the service goes on
                log.error(
                    "handler failed", key=str(sample.key_expr), error=f"{type(exc).__name__}: {exc}"
                )

        sub = self.session.declare_subscriber(key, on_sample)
        self._closers.append(sub.undeclare)
        if latest is not None:
            self._closers.append(latest.close)
        return sub

    # -- queries ---------------------------------------------------------------
    def queryable(
        self,
        rel: str,
        request_type: type[M],
        reply_type: type[R],
        handler: Callable[[M], R],
    ) -> Any:
        """Serve `rel`: `handler(request) -> reply`. A bad request gets an error reply."""
        key = self.key(rel)
        self._record("queryable", rel, request_type, reply_type)
        encoding = encoding_for(reply_type)

        def on_query(query: zenoh.Query) -> None:
            payload = query.payload.to_bytes() if query.payload is not None else b""
            enc = str(query.encoding) if query.payload is not None else None
            try:
                request = decode(request_type, payload, enc)
            except ValueError as exc:
                self.malformed += 1
                self.log.warning("dropped malformed query", key=key, error=str(exc))
                query.reply_err(f"malformed request on {key}: {exc}")
                return
            try:
                reply = handler(request)
            except Exception as exc:
                self.log.error(
                    "query handler failed", key=key, error=f"{type(exc).__name__}: {exc}"
                )
                query.reply_err(f"{self.name} failed on {key}: {exc}")
                return
            query.reply(key, reply.SerializeToString(), encoding=encoding)

        q = self.session.declare_queryable(key, on_query)
        self._closers.append(q.undeclare)
        return q

    def query(
        self, rel: str, request: Message, reply_type: type[R], *, timeout_s: float = 2.0
    ) -> R:
        """Ask `rel` and return the first valid reply; MeshError when there is none."""
        key = self.key(rel)
        self._record("query", rel, type(request), reply_type)
        replies = self.session.get(
            key,
            payload=request.SerializeToString(),
            encoding=encoding_for(type(request)),
            timeout=timeout_s,
            congestion_control=zenoh.CongestionControl.BLOCK,
            priority=zenoh.Priority.INTERACTIVE_HIGH,
        )
        errors: list[str] = []
        for reply in replies:
            if reply.ok is not None:
                try:
                    return decode(reply_type, reply.ok.payload.to_bytes(), str(reply.ok.encoding))
                except ValueError as exc:
                    errors.append(str(exc))
            elif reply.err is not None:
                errors.append(reply.err.payload.to_string())
        if errors:
            raise MeshError(f"{key}: " + "; ".join(errors))
        raise MeshError(f"no reply from {key} within {timeout_s} s")

    def alive(self, timeout_s: float = 1.0) -> set[str]:
        """Names of the services whose liveliness token (`alive/<name>`) is up now."""
        prefix = self.key(keys.ALIVE) + "/"
        names = set()
        for reply in self.session.liveliness().get(self.key(f"{keys.ALIVE}/*"), timeout=timeout_s):
            if reply.ok is not None:
                names.add(str(reply.ok.key_expr).removeprefix(prefix))
        return names

    def watch_alive(self, callback: Callable[[str, bool], None]) -> Any:
        """Call `callback(name, up)` as services' tokens (`alive/<name>`) come and go.

        The tokens already up come first (history). A SIGKILLed service's token
        goes when its session's connection closes: at once, not after a timeout.
        """
        prefix = self.key(keys.ALIVE) + "/"
        self._record("watch", f"{keys.ALIVE}/*")
        log = self.log

        def on_token(sample: zenoh.Sample) -> None:
            name = str(sample.key_expr).removeprefix(prefix)
            try:
                callback(name, sample.kind == zenoh.SampleKind.PUT)
            except Exception as exc:  # a handler's bug is logged, the service goes on
                log.error("liveliness handler failed", name=name, error=repr(exc))

        sub = self.session.liveliness().declare_subscriber(prefix + "*", on_token, history=True)
        self._closers.append(sub.undeclare)
        return sub

    # -- incidents -------------------------------------------------------------

    def incident(
        self, kind: str, detail: str, *, severity: int = 2, where: Any = None, code: int = 0
    ) -> None:
        """Publish an incident on `incidents` (severity: common.v1.Severity value)."""
        from guia.common.v1.common_pb2 import Incident

        self._incident_seq += 1
        msg = Incident(
            kind=kind,
            detail=detail,
            source=self.name,
            stamp_s=self.clock.now(),
            severity=severity,
            seq=self._incident_seq,
        )  # type: ignore[arg-type]
        if where is not None:
            msg.where.x_m, msg.where.y_m = where
        if code:
            msg.error.code, msg.error.reason = code, detail
        self.log.warning("incident", kind=kind, detail=detail)
        self._incident_pub.put(msg)

    # -- lifetime --------------------------------------------------------------
    def run(self, on_stop: Callable[[], None] | None = None) -> None:
        """Block until SIGINT or SIGTERM (or `stop()`), then close."""
        main = threading.current_thread() is threading.main_thread()
        if main:
            for sig in (signal.SIGINT, signal.SIGTERM):
                signal.signal(sig, lambda *_: self._stop.set())
        self.ready()
        if main:
            self._sleep_until_stopped()
        else:
            self._stop.wait()
        self.log.info("stopping")
        if on_stop is not None:
            on_stop()
        self.close()

    def _sleep_until_stopped(self) -> None:
        """Sleep on a pipe that any signal and `stop()` write to: no polling.

        The kernel may hand SIGTERM to one of Zenoh's threads, and Python runs the
        handler only when the main thread next runs bytecode, which a main thread
        in an untimed `Event.wait` never does (the service went on until the
        launcher's SIGKILL). With the wakeup fd the signal writes a byte here
        from whichever thread it lands on; the read returns and the handler runs.
        """
        r, w = os.pipe()  # left open: a late stop() must never write to a reused fd
        os.set_blocking(w, False)
        old = signal.set_wakeup_fd(w, warn_on_full_buffer=False)
        self._wake_fd = w
        try:
            while not self._stop.is_set():
                os.read(r, 64)
        finally:
            signal.set_wakeup_fd(old)

    def stop(self) -> None:
        self._stop.set()
        if self._wake_fd is not None:
            try:
                os.write(self._wake_fd, b"\0")
            except OSError:  # full: a wake-up is already waiting
                pass

    @property
    def stopping(self) -> bool:
        return self._stop.is_set()

    def close(self) -> None:
        if self.session.is_closed():
            return
        self.write_declared()
        self.stop()
        self.clock.close()
        for close in reversed(self._closers):
            try:
                close()
            except Exception:  # already gone with the session
                pass
        self._closers.clear()
        try:
            if self._token is not None:
                self._token.undeclare()
            self.session.close()
        except Exception:
            pass

    def __enter__(self) -> Node:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
