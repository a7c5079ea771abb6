"""A test's hands on the mesh: publish, query, serve, and expect messages with timeouts."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any, Generic, TypeVar

import zenoh
from google.protobuf.message import Message
from guia_mesh import EVENT, MeshOptions, Node, Qos

M = TypeVar("M", bound=Message)


class Collector(Generic[M]):
    """Every message received on one key since it was declared."""

    def __init__(self) -> None:
        self.messages: list[M] = []
        self.keys: list[str] = []
        self.stamps: list[float] = []
        self._cond = threading.Condition()

    def _add(self, msg: M, key: str) -> None:
        with self._cond:
            self.messages.append(msg)
            self.keys.append(key)
            self.stamps.append(time.monotonic())
            self._cond.notify_all()

    def wait(
        self,
        predicate: Callable[[M], bool] | None = None,
        timeout_s: float = 5.0,
        *,
        after: int = 0,
    ) -> M:
        """The first message (index >= `after`) matching `predicate`; AssertionError on timeout."""
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while True:
                for msg in self.messages[after:]:
                    if predicate is None or predicate(msg):
                        return msg
                left = deadline - time.monotonic()
                if left <= 0:
                    raise AssertionError(
                        f"no matching message within {timeout_s} s "
                        f"({len(self.messages)} received, last: {self.messages[-1:]})"
                    )
                self._cond.wait(left)

    def wait_count(self, n: int, timeout_s: float = 5.0) -> list[M]:
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while len(self.messages) < n:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise AssertionError(
                        f"{len(self.messages)} of {n} messages within {timeout_s} s"
                    )
                self._cond.wait(left)
            return list(self.messages)

    def clear(self) -> None:
        with self._cond:
            self.messages.clear()
            self.keys.clear()
            self.stamps.clear()

    def __len__(self) -> int:
        return len(self.messages)


class Probe:
    """A Node of the test process with helpers that wait instead of sleeping."""

    def __init__(self, options: MeshOptions) -> None:
        self.node = Node("probe", options)
        self._pubs: dict[str, Any] = {}

    def publish(
        self, rel: str, msg: Message, *, qos: Qos = EVENT, wait_matching_s: float = 5.0
    ) -> None:
        """Put `msg` on `rel`, first waiting (bounded) until some subscriber matches."""
        pub = self._pubs.get(rel)
        if pub is None or pub.msg_type is not type(msg):
            pub = self.node.publisher(rel, type(msg), qos)
            self._pubs[rel] = pub
        self._wait_matching(pub._pub, wait_matching_s)
        pub.put(msg)

    def publish_raw(
        self, rel: str, payload: bytes, *, encoding: str | None = None, wait_matching_s: float = 5.0
    ) -> None:
        """Put raw bytes (a malformed message on purpose)."""
        enc = zenoh.Encoding(encoding) if encoding else zenoh.Encoding.APPLICATION_PROTOBUF
        pub = self.node.session.declare_publisher(self.node.key(rel), encoding=enc)
        self._wait_matching(pub, wait_matching_s)
        pub.put(payload)
        pub.undeclare()

    @staticmethod
    def _wait_matching(pub: Any, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while not pub.matching_status.matching and time.monotonic() < deadline:
            time.sleep(0.01)

    def collect(self, rel: str, msg_type: type[M]) -> Collector[M]:
        collector: Collector[M] = Collector()
        self.node.subscribe(rel, msg_type, collector._add, with_key=True)
        return collector

    def expect(
        self,
        rel: str,
        msg_type: type[M],
        predicate: Callable[[M], bool] | None = None,
        *,
        timeout_s: float = 5.0,
    ) -> M:
        """Subscribe and wait for one matching message (for streams already flowing)."""
        return self.collect(rel, msg_type).wait(predicate, timeout_s)

    def query(
        self, rel: str, request: Message, reply_type: type[M], *, timeout_s: float = 5.0
    ) -> M:
        return self.node.query(rel, request, reply_type, timeout_s=timeout_s)

    def query_until(
        self, rel: str, request: Message, reply_type: type[M], *, timeout_s: float = 10.0
    ) -> M:
        """Query until a queryable answers (a service that is still starting)."""
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                return self.node.query(rel, request, reply_type, timeout_s=1.0)
            except Exception:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.05)

    def queryable(
        self,
        rel: str,
        request_type: type[Message],
        reply_type: type[Message],
        handler: Callable[[Any], Any],
    ) -> Any:
        return self.node.queryable(rel, request_type, reply_type, handler)

    def alive(self) -> set[str]:
        """Names of the services whose liveliness token is up now."""
        return self.node.alive()

    def wait_alive(self, name: str, timeout_s: float = 20.0, *, present: bool = True) -> float:
        """Wait until `alive/<name>` is up (or gone); returns the seconds it took."""
        start = time.monotonic()
        while (name in self.alive()) != present:
            if time.monotonic() - start > timeout_s:
                state = "up" if present else "gone"
                raise AssertionError(
                    f"alive/{name} not {state} within {timeout_s} s (alive: {self.alive()})"
                )
            time.sleep(0.05)
        return time.monotonic() - start

    def close(self) -> None:
        self.node.close()
