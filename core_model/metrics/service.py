"""Every metric of one generated take against its ground truth, for model runs and study stimuli.

Pure Python (no Django, no torch unless a feature extractor is passed in). Everything is
computed at the training fps (15) on BEAT's 47 training joints, selected by name.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike

from core_model.formats import BvhMotion
from core_model.metrics.beat_align import beat_align
from core_model.metrics.diversity import l1_diversity
from core_model.metrics.fgd import fgd
from core_model.metrics.motion import TRAIN_FPS, at_fps, joint_positions, srgr_inputs
from core_model.metrics.srgr import BEAT_NORMALIZER, pck, srgr
from core_model.skeleton import BEAT_TRAIN_JOINTS, has_joints

# Motion beats for the default BeatAlign: speed minima of the wrists' positions (hand strokes).
BEAT_ALIGN_JOINTS: tuple[str, ...] = ("RightHand", "LeftHand")


class FeatureSource(Protocol):
    """What the service needs from core_model.fgd.FeatureExtractor."""

    def motion_features(self, motion: BvhMotion) -> np.ndarray:
        """Return (N, D) features of the motion's windows."""
        ...


def take_metrics(
    generated: BvhMotion,
    target: BvhMotion,
    audio: ArrayLike,
    sr: int,
    semantic: ArrayLike,
    *,
    feature_extractor: FeatureSource | None = None,
    joints: Sequence[str] = BEAT_TRAIN_JOINTS,
    beat_joints: Sequence[str] = BEAT_ALIGN_JOINTS,
    fps: float = TRAIN_FPS,
    max_mismatch_s: float = 1.0,
) -> dict[str, float | int | None]:
    """Return a JSON-ready dict of SRGR, PCK, L1 diversity, BeatAlign and FGD for one take.

    ``semantic`` holds the take's fused per-frame semantic scores at ``fps``. The generated
    motion, the target and the labels are cut to their common length, which may differ by at
    most ``max_mismatch_s`` (generation and labels round durations differently). A metric that
    is undefined for the take (no semantic weight, no audio beat, too few FGD windows) is None.
    """
    for name, motion in (("generated", generated), ("target", target)):
        missing = [j for j in [*joints, *beat_joints] if not has_joints(motion.joint_names, [j])]
        if missing:
            raise ValueError(f"{name} motion lacks the joints {missing}")
    labels = np.asarray(semantic, dtype=np.float64).reshape(-1)
    generated, target = at_fps(generated, fps), at_fps(target, fps)
    lengths = {"generated": generated.n_frames, "target": target.n_frames, "semantic": labels.size}
    n = min(lengths.values())
    if max(lengths.values()) - n > max_mismatch_s * fps or n == 0:
        raise ValueError(
            f"lengths at {fps:g} fps differ by more than {max_mismatch_s:g} s: {lengths}"
        )
    generated, target, labels = _cut(generated, n), _cut(target, n), labels[:n]

    pred_rot, target_rot = srgr_inputs(generated, target, variant="beat", joints=joints, fps=None)
    wrists_generated = joint_positions(generated, beat_joints)
    result: dict[str, float | int | None] = {
        "fps": float(fps),
        "frames": int(n),
        "joints": len(joints),
        "srgr": srgr(pred_rot, target_rot, labels, normalize=BEAT_NORMALIZER),
        "srgr_mean": (
            srgr(pred_rot, target_rot, labels, normalize="mean") if labels.mean() > 0 else None
        ),
        "srgr_raw": srgr(pred_rot, target_rot, labels, normalize=None),
        "pck": pck(pred_rot, target_rot),
        "l1_diversity": l1_diversity(pred_rot),
        "l1_diversity_target": l1_diversity(target_rot),
        "beat_align": _number(beat_align(audio, sr, wrists_generated, fps)),
        "beat_align_target": _number(
            beat_align(audio, sr, joint_positions(target, beat_joints), fps)
        ),
        "beat_align_over_audio": _number(
            beat_align(audio, sr, wrists_generated, fps, over="audio")
        ),
        "beat_align_beat2022": None,
        "fgd": None,
    }
    if tuple(joints) == BEAT_TRAIN_JOINTS:
        # The reference's quirky stream is defined on the 141-dim vector only.
        result["beat_align_beat2022"] = _number(
            beat_align(audio, sr, pred_rot.reshape(n, -1), fps, compat="beat2022")
        )
    # What a model run needs to pool srgr_mean over all its test frames (sum of hit share x s
    # over the sum of s, as normalize="mean" defines it for one sequence).
    result["semantic_sum"] = float(labels.sum())
    result["semantic_hit_sum"] = float(result["srgr_raw"]) * n
    if feature_extractor is not None:
        features_generated = feature_extractor.motion_features(generated)
        features_target = feature_extractor.motion_features(target)
        if min(features_generated.shape[0], features_target.shape[0]) >= 2:
            result["fgd"] = fgd(features_generated, features_target)
    return result


def _cut(motion: BvhMotion, n_frames: int) -> BvhMotion:
    if motion.n_frames == n_frames:
        return motion
    return dataclasses.replace(motion, frames=motion.frames[:n_frames])


def _number(value: float) -> float | None:
    return None if math.isnan(value) else float(value)
