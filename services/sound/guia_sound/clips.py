"""Reading sound files with a real decoder (miniaudio: WAV, OGG Vorbis, MP3, FLAC).

The duration comes from the decoder's frame count, so it is the length that
will actually play. A clip is decoded whole before it plays: the seed found
small streaming buffers cost CPU (chapter 3 §1.2.8), memory is cheap now.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import miniaudio
import numpy as np


class ClipError(ValueError):
    """A sound file that cannot be read or decoded; the message names it."""


@dataclass(frozen=True)
class ClipInfo:
    path: Path
    duration_s: float
    sample_rate: int
    channels: int
    file_format: str


@dataclass(frozen=True)
class Clip:
    """Decoded samples, int16, shape (frames, channels)."""

    info: ClipInfo
    samples: np.ndarray


def _describe(path: Path, exc: Exception) -> ClipError:
    if isinstance(exc, FileNotFoundError):
        return ClipError(f"{path}: no such file")
    if isinstance(exc, OSError):
        return ClipError(f"{path}: cannot read: {exc.strerror or exc}")
    return ClipError(f"{path}: not a decodable WAV, OGG, MP3 or FLAC file ({exc})")


def probe(path: Path) -> ClipInfo:
    """Duration and format of `path` without playing it; raises ClipError."""
    try:
        info = miniaudio.get_file_info(str(path))
    except (OSError, miniaudio.MiniaudioError) as exc:
        raise _describe(path, exc) from None
    if info.sample_rate <= 0 or info.nchannels <= 0 or info.num_frames <= 0:
        raise ClipError(f"{path}: decoder found no audio frames")
    return ClipInfo(
        path=path,
        duration_s=info.num_frames / info.sample_rate,
        sample_rate=info.sample_rate,
        channels=info.nchannels,
        file_format=info.file_format.name.lower(),
    )


def decode(info: ClipInfo) -> Clip:
    """Decode the whole file at its own rate and channel count; raises ClipError."""
    try:
        decoded = miniaudio.decode_file(
            str(info.path),
            output_format=miniaudio.SampleFormat.SIGNED16,
            nchannels=info.channels,
            sample_rate=info.sample_rate,
        )
    except (OSError, miniaudio.MiniaudioError) as exc:
        raise _describe(info.path, exc) from None
    samples = np.frombuffer(decoded.samples, dtype=np.int16).reshape(-1, info.channels)
    if samples.shape[0] == 0:
        raise ClipError(f"{info.path}: decoder produced no frames")
    return Clip(info=info, samples=samples)
