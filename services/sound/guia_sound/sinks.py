"""Where decoded sound goes: the sound card (miniaudio) or a null sink.

A sink plays one clip at a time and calls `done()` once when it ends by
itself (never after `stop()`). The null sink keeps real timing on the mesh
clock, so an accelerated simulation hears "finished" at the simulated time.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Generator
from typing import Protocol

import miniaudio
import numpy as np

from .clips import Clip

# Every backend that drives a real card (miniaudio picks the first that works).
REAL_BACKENDS = [
    b for b in miniaudio.Backend if b not in (miniaudio.Backend.NULL, miniaudio.Backend.CUSTOM)
]


class SinkError(RuntimeError):
    """The output cannot be opened."""


class Playback(Protocol):
    def stop(self) -> None: ...


class Sink(Protocol):
    name: str

    def play(
        self, clip: Clip, volume: Callable[[], float], done: Callable[[], None]
    ) -> Playback: ...


class _ClockLike(Protocol):
    def call_later(self, dt_s: float, fn: Callable[[], None]) -> object: ...


class _NullPlayback:
    def __init__(self, clock: _ClockLike, duration_s: float, done: Callable[[], None]) -> None:
        self._lock = threading.Lock()
        self._stopped = False
        self._done = done
        self._timer = clock.call_later(duration_s, self._finish)

    def _finish(self) -> None:
        with self._lock:
            if self._stopped:
                return
            self._stopped = True
        self._done()

    def stop(self) -> None:
        with self._lock:
            self._stopped = True
        cancel = getattr(self._timer, "cancel", None)
        if cancel is not None:
            cancel()


class NullSink:
    """No sound card: the clip "plays" for its duration on the mesh clock."""

    name = "null"

    def __init__(self, clock: _ClockLike) -> None:
        self._clock = clock

    def play(self, clip: Clip, volume: Callable[[], float], done: Callable[[], None]) -> Playback:
        return _NullPlayback(self._clock, clip.info.duration_s, done)


def _frames(
    clip: Clip, volume: Callable[[], float], ended: Callable[[], None]
) -> Generator[np.ndarray, int, None]:
    """miniaudio's callback generator: `send(n)` asks for n frames."""
    samples = clip.samples
    position = 0
    wanted = yield np.zeros((0, samples.shape[1]), dtype=np.int16)
    while position < samples.shape[0]:
        chunk = samples[position : position + wanted]
        position += chunk.shape[0]
        gain = volume()
        if gain < 1.0:
            chunk = (chunk.astype(np.float32) * gain).astype(np.int16)
        wanted = yield chunk
    ended()


class _DevicePlayback:
    def __init__(self, device: miniaudio.PlaybackDevice, done: Callable[[], None]) -> None:
        self._device = device
        self._done = done
        self._lock = threading.Lock()
        self._closed = False

    def ended(self) -> None:
        # Called on the audio thread: closing the device there would deadlock.
        threading.Thread(target=self._finish, name="guia-sound-end", daemon=True).start()

    def _finish(self) -> None:
        if self._close():
            self._done()

    def _close(self) -> bool:
        with self._lock:
            if self._closed:
                return False
            self._closed = True
        self._device.close()
        return True

    def stop(self) -> None:
        self._close()


class DeviceSink:
    """A miniaudio playback device per clip, at the clip's own rate."""

    def __init__(
        self, backends: list[miniaudio.Backend] | None = None, buffer_ms: int = 200
    ) -> None:
        self._backends = backends if backends is not None else REAL_BACKENDS
        self._buffer_ms = buffer_ms
        self.name = "device"
        probe_device = self._open(1, 16000)
        self.name = f"device:{probe_device.backend}"
        probe_device.close()

    def _open(self, channels: int, sample_rate: int) -> miniaudio.PlaybackDevice:
        try:
            return miniaudio.PlaybackDevice(
                output_format=miniaudio.SampleFormat.SIGNED16,
                nchannels=channels,
                sample_rate=sample_rate,
                buffersize_msec=self._buffer_ms,
                backends=self._backends,
                app_name="guia-sound",
            )
        except miniaudio.MiniaudioError as exc:
            raise SinkError(f"no playback device ({exc})") from None

    def play(self, clip: Clip, volume: Callable[[], float], done: Callable[[], None]) -> Playback:
        device = self._open(clip.info.channels, clip.info.sample_rate)
        playback = _DevicePlayback(device, done)
        generator = _frames(clip, volume, playback.ended)
        next(generator)
        device.start(generator)
        return playback


class _PacedPlayback:
    def __init__(self, device: Playback, timer: _NullPlayback) -> None:
        self._device, self._timer = device, timer

    def stop(self) -> None:
        self._timer.stop()
        self._device.stop()


class ClockPacedSink:
    """The card, with "finished" on the mesh clock (for `--clock sim`).

    At speedup 1 the two agree; faster, the clip is cut when its simulated
    duration is over, so the brain's timing matches a run with the null sink.
    """

    def __init__(self, device: Sink, clock: _ClockLike) -> None:
        self._device = device
        self._clock = clock
        self.name = f"{device.name}+clock"

    def play(self, clip: Clip, volume: Callable[[], float], done: Callable[[], None]) -> Playback:
        device = self._device.play(clip, volume, lambda: None)

        def finish() -> None:
            device.stop()
            done()

        return _PacedPlayback(device, _NullPlayback(self._clock, clip.info.duration_s, finish))


def open_sink(output: str, clock: _ClockLike, *, sim_clock: bool = False) -> Sink:
    """`auto`: the sound card if one opens, else null; `device`: the card or SinkError.

    With `sim_clock` a card's clips end on the mesh clock (ClockPacedSink).
    """
    if output == "null":
        return NullSink(clock)
    if output not in ("auto", "device"):
        raise SinkError(f"--output {output!r}: expected auto, null or device")
    try:
        device = DeviceSink()
    except SinkError:
        if output == "device":
            raise
        return NullSink(clock)
    return ClockPacedSink(device, clock) if sim_clock else device
