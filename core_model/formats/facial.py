"""BEAT facial blendshape JSON: {"names": [...], "frames": [{"weights": [...], "time": t}, ...]}."""

from __future__ import annotations

import json
import math
import os
import sys
from dataclasses import dataclass

import numpy as np

from .errors import FormatError, decode_utf8


@dataclass
class FacialFrames:
    """Blendshape weights per frame: names (K), weights (T, K) float32, times (T,) seconds."""

    names: list[str]
    weights: np.ndarray
    times: np.ndarray

    def __post_init__(self) -> None:
        self.names = [str(n) for n in self.names]
        self.weights = np.asarray(self.weights, dtype=np.float32).reshape(-1, len(self.names))
        self.times = np.asarray(self.times, dtype=np.float64).reshape(-1)
        if self.times.shape[0] != self.weights.shape[0]:
            raise ValueError(f"{self.weights.shape[0]} weight rows but {self.times.size} times")

    @property
    def n_frames(self) -> int:
        """Number of frames T."""
        return int(self.times.shape[0])

    @property
    def fps(self) -> float:
        """Frame rate estimated from the median time step (60 in BEAT); 0.0 below two frames."""
        if self.times.size < 2:
            return 0.0
        return float(1.0 / np.median(np.diff(self.times)))

    @property
    def duration(self) -> float:
        """Seconds covered: last time - first time + one frame period; 0.0 when empty."""
        if self.times.size == 0:
            return 0.0
        fps = self.fps
        return float(self.times[-1] - self.times[0]) + (1.0 / fps if fps > 0 else 0.0)


def _fail(path: str, reason: str) -> FormatError:
    return FormatError(path, reason)


def _is_number(x: object) -> bool:
    if isinstance(x, bool) or not isinstance(x, int | float):
        return False
    # math.isfinite(10**400) raises OverflowError: an int that large is out of range too.
    return math.isfinite(x) if isinstance(x, float) else abs(x) <= sys.float_info.max


def read_facial(path: str | os.PathLike[str]) -> FacialFrames:
    """Return the blendshape names, weights and times of a BEAT facial JSON file."""
    path = os.fspath(path)
    with open(path, "rb") as fh:
        data = fh.read()
    text = decode_utf8(data, path)
    if not text.strip():
        raise FormatError(path, "empty file")
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as err:
        raise FormatError(
            path, f"invalid JSON: {err.msg} (column {err.colno})", line=err.lineno
        ) from None
    except ValueError as err:  # an integer literal of over 4300 digits
        raise FormatError(path, f"invalid JSON: {err}") from None
    except RecursionError:
        raise FormatError(path, "invalid JSON: nested too deeply") from None
    if not isinstance(doc, dict) or "names" not in doc or "frames" not in doc:
        raise _fail(path, "expected a JSON object with 'names' and 'frames'")
    names, frames = doc["names"], doc["frames"]
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise _fail(path, "'names' must be a list of strings")
    if len(set(names)) != len(names):
        raise _fail(path, "'names' lists a blendshape twice")
    if not isinstance(frames, list):
        raise _fail(path, "'frames' must be a list")
    k = len(names)
    rows: list[list[float]] = []
    times: list[float] = []
    for i, frame in enumerate(frames):
        if not isinstance(frame, dict) or "weights" not in frame or "time" not in frame:
            raise _fail(path, f"frame {i}: expected an object with 'weights' and 'time'")
        weights, time = frame["weights"], frame["time"]
        if not isinstance(weights, list) or len(weights) != k:
            got = len(weights) if isinstance(weights, list) else type(weights).__name__
            raise _fail(path, f"frame {i}: {got} weights, expected {k} (one per name)")
        if not all(_is_number(w) for w in weights):
            raise _fail(path, f"frame {i}: weights must be finite numbers")
        if not _is_number(time):
            raise _fail(path, f"frame {i}: time must be a finite number, got {time!r}")
        if times and time <= times[-1]:
            raise _fail(path, f"frame {i}: time {time} does not increase (previous {times[-1]})")
        rows.append(weights)
        times.append(float(time))
    weights_array = np.array(rows, dtype=np.float32).reshape(len(rows), k)
    return FacialFrames(list(names), weights_array, np.array(times, dtype=np.float64))


def write_facial(facial: FacialFrames, path: str | os.PathLike[str]) -> None:
    """Write ``facial`` as BEAT facial JSON (float32 weights written exactly)."""
    frames = [
        {"weights": w, "time": t}
        for w, t in zip(facial.weights.tolist(), facial.times.tolist(), strict=True)
    ]
    # One dumps and one write: json.dump to a file handle writes many small chunks.
    text = json.dumps({"names": list(facial.names), "frames": frames})
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(text)
