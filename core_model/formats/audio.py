"""WAV audio via scipy.io.wavfile: any rate and channel count, PCM 8/16/24/32-bit or float."""

from __future__ import annotations

import math
import os
import struct
import warnings
from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.io import wavfile
from scipy.signal import resample_poly

from .errors import FormatError

# Full-scale divisors: scipy returns 24-bit PCM left-justified in int32, so 2**31 serves both.
_SCALE = {np.dtype(np.int16): 2.0**15, np.dtype(np.int32): 2.0**31}


@dataclass
class Audio:
    """Samples as float32 in [-1, 1], shape (N,) mono or (N, channels), and the rate in Hz."""

    samples: np.ndarray
    sample_rate: int

    def __post_init__(self) -> None:
        self.samples = np.asarray(self.samples, dtype=np.float32)
        self.sample_rate = int(self.sample_rate)
        if self.samples.ndim not in (1, 2):
            raise ValueError(f"samples must be (N,) or (N, channels), got {self.samples.shape}")
        if self.sample_rate <= 0:
            raise ValueError(f"sample_rate must be > 0, got {self.sample_rate}")

    @property
    def duration(self) -> float:
        """Length in seconds."""
        return self.samples.shape[0] / self.sample_rate

    @property
    def n_channels(self) -> int:
        """1 for mono (N,) samples, else the number of columns."""
        return 1 if self.samples.ndim == 1 else int(self.samples.shape[1])


def _to_float32(data: np.ndarray, path: str) -> np.ndarray:
    if data.dtype == np.uint8:
        return ((data.astype(np.float32) - 128.0) / 128.0).astype(np.float32)
    if data.dtype in _SCALE:
        return (data.astype(np.float64) / _SCALE[data.dtype]).astype(np.float32)
    if data.dtype in (np.float32, np.float64):
        if not np.isfinite(data).all():
            raise FormatError(path, "float WAV holds NaN or infinite samples")
        # Float WAVs may exceed full scale; clip to keep the [-1, 1] contract.
        return np.clip(data, -1.0, 1.0).astype(np.float32)
    raise FormatError(path, f"unsupported WAV sample type {data.dtype}")


def _check_format_chunk(path: str) -> None:
    """Refuse, in words, a RIFF "fmt " chunk that declares no channels or samples of no size
    (scipy divides by them and reports "integer division or modulo by zero")."""
    with open(path, "rb") as fh:
        head = fh.read(1 << 16)
    if len(head) < 12 or head[:4] not in (b"RIFF", b"RIFX") or head[8:12] != b"WAVE":
        return  # scipy names what is wrong with the container
    order = "<" if head[:4] == b"RIFF" else ">"
    at = 12
    while at + 8 <= len(head):
        chunk, size = head[at : at + 4], struct.unpack(order + "I", head[at + 4 : at + 8])[0]
        if chunk == b"fmt ":
            if at + 24 > len(head):
                raise FormatError(path, "truncated WAV file: it ends inside the format chunk")
            if size < 16:
                raise FormatError(path, f"the WAV format chunk is {size} bytes, too short")
            channels, rate = struct.unpack(order + "HI", head[at + 10 : at + 16])
            block, bits = struct.unpack(order + "HH", head[at + 20 : at + 24])
            if channels == 0:
                raise FormatError(path, "the WAV header declares 0 audio channels")
            if bits == 0 or block == 0:
                raise FormatError(
                    path, f"the WAV header declares {bits}-bit samples in {block}-byte frames"
                )
            if rate == 0:
                raise FormatError(path, "bad sample rate 0")
            return
        at += 8 + size + (size & 1)


def read_wav(path: str | os.PathLike[str]) -> Audio:
    """Return the samples (float32 in [-1, 1]) and sample rate of a WAV file."""
    path = os.fspath(path)
    if os.path.getsize(path) == 0:
        raise FormatError(path, "empty file")
    _check_format_chunk(path)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", wavfile.WavFileWarning)
            rate, data = wavfile.read(path, mmap=False)
    except ValueError as err:  # scipy's own words for what it does not understand
        raise FormatError(path, f"not a readable WAV file: {err or 'damaged header'}") from None
    except Exception:  # scipy also fails on damaged headers with Python's own errors
        raise FormatError(
            path, "not a readable WAV file: its header is damaged (chunk sizes or fields)"
        ) from None
    for warning in caught:
        if "EOF" in str(warning.message):
            raise FormatError(path, f"truncated WAV file: {warning.message}")
    if rate <= 0:
        raise FormatError(path, f"bad sample rate {rate}")
    samples = _to_float32(data, path)
    if samples.ndim == 2 and samples.shape[1] == 1:
        samples = samples[:, 0]
    return Audio(samples, int(rate))


def audio_to_mono(audio: Audio) -> Audio:
    """Return ``audio`` with its channels averaged (unchanged if already mono)."""
    if audio.samples.ndim == 1:
        return audio
    return Audio(audio.samples.mean(axis=1, dtype=np.float64).astype(np.float32), audio.sample_rate)


def audio_resample(audio: Audio, rate: int = 16000) -> Audio:
    """Return ``audio`` resampled to ``rate`` Hz by polyphase filtering (resample_poly)."""
    rate = int(rate)
    if rate <= 0:
        raise ValueError(f"rate must be > 0, got {rate}")
    if rate == audio.sample_rate:
        return audio
    g = math.gcd(rate, audio.sample_rate)
    out = resample_poly(audio.samples.astype(np.float64), rate // g, audio.sample_rate // g, axis=0)
    # The anti-aliasing filter can overshoot full scale by a hair.
    return Audio(np.clip(out, -1.0, 1.0).astype(np.float32), rate)


def write_wav(
    audio: Audio,
    path: str | os.PathLike[str],
    *,
    subtype: Literal["pcm16", "float32"] = "pcm16",
) -> None:
    """Write ``audio`` as 16-bit PCM or 32-bit float WAV."""
    samples = np.clip(audio.samples, -1.0, 1.0)
    if subtype == "pcm16":
        # Same 2**15 scale as read_wav, so a 16-bit file round-trips exactly.
        data = np.clip(np.round(samples.astype(np.float64) * 2.0**15), -(2**15), 2**15 - 1)
        data = data.astype(np.int16)
    elif subtype == "float32":
        data = samples.astype(np.float32)
    else:
        raise ValueError(f"subtype must be 'pcm16' or 'float32', got {subtype!r}")
    wavfile.write(os.fspath(path), audio.sample_rate, data)
