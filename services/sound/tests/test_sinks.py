"""The miniaudio device path, on miniaudio's null backend (real pace, no card)."""

import threading
import time

import miniaudio
import numpy as np
import pytest
from guia_sound.clips import Clip, ClipInfo
from guia_sound.sinks import DeviceSink, SinkError, _frames, open_sink


def tone(seconds: float, rate: int = 16000) -> Clip:
    samples = np.full((int(seconds * rate), 1), 10000, dtype=np.int16)
    return Clip(
        ClipInfo(path=None, duration_s=seconds, sample_rate=rate, channels=1, file_format="wav"),
        samples,
    )


def test_frames_follow_the_volume_live():
    volume = [1.0]
    ended = threading.Event()
    gen = _frames(tone(0.01), lambda: volume[0], ended.set)
    next(gen)
    first = gen.send(40)
    volume[0] = 0.5
    second = gen.send(40)
    assert first.shape == (40, 1) and int(first[0, 0]) == 10000
    assert int(second[0, 0]) == 5000
    with pytest.raises(StopIteration):
        while True:
            gen.send(1000)
    assert ended.is_set()


def test_device_sink_plays_at_real_pace_and_stop_suppresses_done():
    sink = DeviceSink(backends=[miniaudio.Backend.NULL], buffer_ms=20)
    assert sink.name.startswith("device:")
    done = threading.Event()
    t0 = time.monotonic()
    sink.play(tone(0.5), lambda: 1.0, done.set)
    assert done.wait(3.0)
    elapsed = time.monotonic() - t0
    assert 0.45 < elapsed < 1.0

    stopped = threading.Event()
    playback = sink.play(tone(0.5), lambda: 1.0, stopped.set)
    time.sleep(0.1)
    playback.stop()
    time.sleep(0.7)
    assert not stopped.is_set()


def test_clock_paced_device_ends_on_the_sim_clock():
    from guia_mesh.clock import Clock
    from guia_sound.sinks import ClockPacedSink

    clock = Clock(sim=True)
    clock.update(0.0, 10.0, False)  # 10x: a 2 s clip ends after 0.2 s of wall time
    sink = ClockPacedSink(DeviceSink(backends=[miniaudio.Backend.NULL], buffer_ms=20), clock)
    done = threading.Event()
    t0 = time.monotonic()
    sink.play(tone(2.0), lambda: 1.0, done.set)
    assert done.wait(2.0)
    assert 0.15 < time.monotonic() - t0 < 0.6
    clock.close()


def test_output_choice():
    assert open_sink("null", clock=None).name == "null"
    with pytest.raises(SinkError, match="expected auto, null or device"):
        open_sink("speaker", clock=None)
