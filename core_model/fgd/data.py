"""The FGD autoencoder's data: BVH takes -> 15 fps rotation frames -> normalised 34-frame windows.

No torch here, so the metrics service and scripts can prepare inputs without loading it.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from core_model.formats import BvhMotion, read_bvh
from core_model.metrics.motion import TRAIN_FPS, at_fps
from core_model.skeleton import BEAT_TRAIN_JOINTS, has_joints

WINDOW = 34
STRIDE = 10
FEATURE_DIM = 300
# The reference's threshold on the mean absolute deviation of a training window (degrees).
STATIC_WINDOW_DEG = 0.02
# Which training windows count as static (docs/camn.md, "Static windows"):
#   frozen    - mean |x - the window's own mean| < threshold: the window barely moves (default);
#   reference - mean |x - the dataset's mean pose| < threshold: the reference code's rule;
#   none      - keep every window.
STATIC_FILTERS: tuple[str, ...] = ("frozen", "reference", "none")
DEFAULT_STATIC_FILTER = "frozen"


@dataclass(frozen=True)
class ChannelLayout:
    """Which rotation channels form the AE input: BEAT's 141 training dims or all rotations."""

    kind: str  # "beat141" or "rotations"
    joints: tuple[str, ...]
    channels: tuple[tuple[str, ...], ...]  # each joint's rotation channel names, file order

    @property
    def dims(self) -> int:
        """Return the number of input dims per frame."""
        return sum(len(c) for c in self.channels)

    @classmethod
    def for_motion(cls, motion: BvhMotion) -> ChannelLayout:
        """Return the BEAT 141-dim layout when the joint names match, else every rotation."""
        if has_joints(motion.joint_names, BEAT_TRAIN_JOINTS):
            joints = tuple(BEAT_TRAIN_JOINTS)
            kind = "beat141"
        else:
            joints = tuple(
                name
                for name, ch in zip(motion.joint_names, motion.channels, strict=True)
                if _rotations(ch)
            )
            kind = "rotations"
        channels = tuple(_rotations(motion.channels[motion.joint_index(j)]) for j in joints)
        return cls(kind=kind, joints=joints, channels=channels)

    def columns(self, motion: BvhMotion, *, source: str = "motion") -> np.ndarray:
        """Return the frame columns of this layout in ``motion``, or raise ValueError naming it."""
        columns = []
        for joint, wanted in zip(self.joints, self.channels, strict=True):
            try:
                index = motion.joint_index(joint)
            except KeyError:
                raise ValueError(f"{source}: has no joint {joint!r} of the AE's layout") from None
            names = motion.channels[index]
            if _rotations(names) != wanted:
                raise ValueError(
                    f"{source}: joint {joint!r} has rotation channels {_rotations(names)}, "
                    f"the AE was trained on {wanted}"
                )
            start = int(motion.channel_start[index])
            columns += [start + i for i, c in enumerate(names) if c.lower().endswith("rotation")]
        return np.array(columns, dtype=np.int64)

    def to_json(self) -> dict[str, object]:
        """Return the layout as a JSON-serialisable dict."""
        return {
            "kind": self.kind,
            "joints": list(self.joints),
            "channels": [list(c) for c in self.channels],
        }

    @classmethod
    def from_json(cls, data: dict[str, object]) -> ChannelLayout:
        """Return the layout saved by :meth:`to_json`."""
        return cls(
            kind=str(data["kind"]),
            joints=tuple(data["joints"]),  # type: ignore[arg-type]
            channels=tuple(tuple(c) for c in data["channels"]),  # type: ignore[union-attr]
        )


def motion_frames(
    motion: BvhMotion, layout: ChannelLayout, *, source: str = "motion"
) -> np.ndarray:
    """Return ``motion`` at 15 fps as (T, D) float32 rotation frames in ``layout``'s order."""
    columns = layout.columns(motion, source=source)
    return at_fps(motion, TRAIN_FPS).frames[:, columns].astype(np.float32)


def load_takes(folder: str | Path) -> tuple[list[np.ndarray], ChannelLayout, list[str]]:
    """Return every BVH take of ``folder`` (recursively) as 15 fps frames, their layout and names."""
    paths = sorted(Path(folder).rglob("*.bvh"))
    if not paths:
        raise ValueError(f"{folder}: no .bvh files found")
    layout = None
    takes = []
    for path in paths:
        motion = read_bvh(path)
        if layout is None:
            layout = ChannelLayout.for_motion(motion)
        takes.append(motion_frames(motion, layout, source=str(path)))
    assert layout is not None
    return takes, layout, [p.stem for p in paths]


def windows(frames: np.ndarray, window: int = WINDOW, stride: int = STRIDE) -> np.ndarray:
    """Return the (N, window, D) windows of a (T, D) sequence, N = floor((T - window) / stride) + 1."""
    if frames.ndim != 2:
        raise ValueError(f"frames has shape {frames.shape}; expected (T, D)")
    if frames.shape[0] < window:
        return np.zeros((0, window, frames.shape[1]), dtype=frames.dtype)
    view = np.lib.stride_tricks.sliding_window_view(frames, window, axis=0)[::stride]
    return np.ascontiguousarray(view.transpose(0, 2, 1))


def static_window_mask(
    batch: np.ndarray,
    *,
    rule: str = DEFAULT_STATIC_FILTER,
    mean_pose: np.ndarray | None = None,
    threshold: float = STATIC_WINDOW_DEG,
) -> np.ndarray:
    """Return the (N,) mask of the (N, window, D) raw-degree windows that ``rule`` drops.

    ``mean_pose`` (D,) is the dataset's mean pose, which the ``reference`` rule needs.
    """
    if rule not in STATIC_FILTERS:
        raise ValueError(f"static filter must be one of {', '.join(STATIC_FILTERS)}, got {rule!r}")
    if rule == "none":
        return np.zeros(batch.shape[0], dtype=bool)
    if rule == "frozen":
        centre = batch.mean(axis=1, keepdims=True)
    elif mean_pose is None:
        raise ValueError("the reference static filter needs the dataset's mean pose")
    else:
        centre = np.asarray(mean_pose, dtype=np.float64)
    return np.abs(batch - centre).mean(axis=(1, 2)) < threshold


def write_json(path: Path, data: dict[str, object]) -> None:
    """Write ``data`` as indented JSON."""
    path.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")


def _rotations(channels: Sequence[str]) -> tuple[str, ...]:
    return tuple(c for c in channels if c.lower().endswith("rotation"))
