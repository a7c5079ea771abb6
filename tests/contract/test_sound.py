"""guia-sound as a black box: durations first, FIFO, finished on the mesh clock, stop, errors."""

from __future__ import annotations

import time
from pathlib import Path

import miniaudio
import numpy as np
import pytest
from guia.common.v1.common_pb2 import Clock, Incident
from guia.sound.v1.sound_pb2 import (
    SoundDuration,
    SoundFinished,
    SoundRequest,
    SoundStarted,
    SoundStop,
    SoundVolume,
)

SHIPPED = Path(__file__).resolve().parents[2] / "maps" / "sounds"


def tone(path: Path, seconds: float, rate: int = 16000) -> None:
    samples = (np.sin(np.arange(int(seconds * rate)) * 0.2) * 9000).astype(np.int16)
    data = miniaudio.array.array("h", samples.tobytes())
    miniaudio.wav_write_file(
        str(path),
        miniaudio.DecodedSoundFile(str(path), 1, rate, miniaudio.SampleFormat.SIGNED16, data),
    )


@pytest.fixture
def sound_list(tmp_path):
    tone(tmp_path / "uno.wav", 1.0)
    tone(tmp_path / "dos.wav", 0.5)
    (tmp_path / "roto.ogg").write_bytes(b"OggS not really" * 10)
    mp3 = next(SHIPPED.glob("*.mp3"))
    ogg = next(SHIPPED.glob("*.ogg"))
    path = tmp_path / "sonidos.xml"
    path.write_text(
        "<sonidos>\n"
        '  <sonido id="uno" ruta="uno.wav"/>\n'
        '  <sonido id="dos" ruta="dos.wav"/>\n'
        '  <sonido id="roto" ruta="roto.ogg"/>\n'
        f'  <sonido id="voz_mp3" ruta="{mp3}"/>\n'
        f'  <sonido id="voz_ogg" ruta="{ogg}"/>\n'
        "</sonidos>\n"
    )
    return path


def play(probe, request_id: int, sound_id: str) -> None:
    probe.publish(
        "sound/play", SoundRequest(request_id=request_id, sound_id=sound_id, requester="test")
    )


def test_duration_then_fifo_then_finished_in_real_time(service, probe, sound_list):
    service("guia-sound", f"--sounds={sound_list}", "--output=null")
    durations = probe.collect("sound/duration", SoundDuration)
    started = probe.collect("sound/started", SoundStarted)
    finished = probe.collect("sound/finished", SoundFinished)
    t0 = time.monotonic()
    play(probe, 1, "uno")
    play(probe, 2, "dos")
    both = durations.wait_count(2, timeout_s=3)
    assert [(d.request_id, round(d.duration_s, 3)) for d in both] == [(1, 1.0), (2, 0.5)]
    assert durations.stamps[0] - t0 < 0.5  # reported before it plays out
    ends = finished.wait_count(2, timeout_s=5)
    assert [f.request_id for f in ends] == [1, 2] and not any(f.stopped for f in ends)
    assert [s.request_id for s in started.messages] == [1, 2]
    wall = finished.stamps[1] - started.stamps[0]
    assert 1.4 < wall < 2.0  # 1.0 s then 0.5 s, one after the other, never overlapping
    assert started.messages[1].stamp_s >= ends[0].stamp_s


def test_unknown_and_unreadable_report_zero_and_an_incident(service, probe, sound_list):
    service("guia-sound", f"--sounds={sound_list}", "--output=null")
    durations = probe.collect("sound/duration", SoundDuration)
    incidents = probe.collect("incidents", Incident)
    finished = probe.collect("sound/finished", SoundFinished)
    play(probe, 1, "nadie")
    play(probe, 2, "roto")
    play(probe, 3, "dos")
    got = durations.wait_count(3, timeout_s=3)
    assert [(d.request_id, d.duration_s, d.error.code) for d in got] == [
        (1, 0, 601),
        (2, 0, 602),
        (3, 0.5, 0),
    ]
    assert "nadie" in got[0].error.reason and "roto.ogg" in got[1].error.reason
    kinds = [i.kind for i in incidents.wait_count(2, timeout_s=3)]
    assert "sound_missing" in kinds and "sound_unreadable" in kinds
    assert finished.wait(timeout_s=3).request_id == 3  # the queue went on


def test_stop_cuts_and_clears(service, probe, sound_list):
    service("guia-sound", f"--sounds={sound_list}", "--output=null")
    started = probe.collect("sound/started", SoundStarted)
    finished = probe.collect("sound/finished", SoundFinished)
    play(probe, 1, "voz_ogg")
    play(probe, 2, "uno")
    started.wait(timeout_s=3)
    t0 = time.monotonic()
    probe.publish("sound/stop", SoundStop(reason="preempt"))
    ends = finished.wait_count(2, timeout_s=2)
    assert time.monotonic() - t0 < 0.5
    assert [(f.request_id, f.stopped) for f in ends] == [(1, True), (2, True)]
    time.sleep(1.2)
    assert len(started) == 1 and len(finished) == 2


def test_sim_clock_runs_sounds_at_the_simulated_pace(service, probe, sound_list):
    service("guia-sound", f"--sounds={sound_list}", "--output=null", clock="sim")
    probe.publish("clock", Clock(sim_time_s=50.0, rate=20.0, seq=1))
    started = probe.collect("sound/started", SoundStarted)
    finished = probe.collect("sound/finished", SoundFinished)
    durations = probe.collect("sound/duration", SoundDuration)
    play(probe, 7, "voz_mp3")
    length = durations.wait(timeout_s=3).duration_s
    assert length > 1.0
    end = finished.wait(timeout_s=5)
    begin = started.messages[0]
    assert end.stamp_s - begin.stamp_s == pytest.approx(length, abs=0.25)  # sim seconds
    assert finished.stamps[0] - started.stamps[0] < length / 20 + 0.3  # wall seconds


def test_volume_out_of_range_is_an_incident(service, probe, sound_list):
    service("guia-sound", f"--sounds={sound_list}", "--output=null")
    incidents = probe.collect("incidents", Incident)
    probe.publish("sound/volume", SoundVolume(volume=0.3))
    probe.publish("sound/volume", SoundVolume(volume=7.0))
    bad = incidents.wait(lambda i: i.kind == "bad_volume", timeout_s=3)
    assert bad.error.code == 603 and "7.0" in bad.detail
    time.sleep(0.2)
    assert len([i for i in incidents.messages if i.kind == "bad_volume"]) == 1


def test_bad_sound_list_exits_naming_the_line(tmp_path):
    import subprocess
    import sys

    bad = tmp_path / "s.xml"
    bad.write_text('<sonidos>\n<sonido id="a"/>\n</sonidos>\n')
    run = subprocess.run(
        [sys.executable, "-m", "guia_sound.main", f"--sounds={bad}", "--output=null"],
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert run.returncode != 0
    assert f"{bad}:2: <sonido id=\"a\"> without attribute 'ruta'" in run.stderr
