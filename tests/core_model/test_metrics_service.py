"""The per-take metrics service: values on a demo take, length handling, JSON output, errors."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from core_model.demo import make_demo_data
from core_model.formats import read_bvh, read_wav
from core_model.metrics import beat_align, l1_diversity, pck, srgr
from core_model.metrics.motion import joint_positions, srgr_inputs
from core_model.metrics.service import take_metrics
from core_model.skeleton import BEAT_TRAIN_JOINTS, rotation_channel_indices


@pytest.fixture(scope="module")
def take(tmp_path_factory):
    folder = tmp_path_factory.mktemp("service-take")
    make_demo_data(folder, takes=1, seconds=6.0, seed=5)
    bvh = next(folder.glob("*.bvh"))
    audio = read_wav(bvh.with_suffix(".wav"))
    motion = read_bvh(bvh)
    n = -(-motion.n_frames // 8)
    semantic = np.where(np.arange(n) % 30 < 10, 0.8, 0.1)
    return motion, audio.samples, audio.sample_rate, semantic


def perturbed(motion, joints=("RightArm", "LeftHand"), degrees=3.0, seed=0):
    rng = np.random.default_rng(seed)
    frames = motion.frames.copy()
    columns = rotation_channel_indices(motion, list(joints))
    frames[:, columns] += rng.normal(0, degrees, (motion.n_frames, columns.size))
    return dataclasses.replace(motion, frames=frames)


def test_ground_truth_against_itself(take):
    motion, samples, sr, semantic = take
    result = take_metrics(motion, motion, samples, sr, semantic)
    assert result["fps"] == 15.0 and result["frames"] == semantic.size and result["joints"] == 47
    assert result["pck"] == 1.0
    assert result["srgr_mean"] == pytest.approx(1.0)
    assert result["srgr_raw"] == pytest.approx(semantic.mean())
    assert result["srgr"] == pytest.approx(semantic.mean() / 0.165)
    assert result["l1_diversity"] == result["l1_diversity_target"] > 0
    assert result["beat_align"] == result["beat_align_target"]
    assert 0.0 < result["beat_align"] <= 1.0
    assert 0.0 < result["beat_align_over_audio"] <= 1.0
    # A 6 s take ends before the reference's 10 s start: no beat2022 BeatAlign.
    assert result["beat_align_beat2022"] is None
    assert result["fgd"] is None  # no feature extractor given


def test_values_match_the_metric_functions(take):
    motion, samples, sr, semantic = take
    generated = perturbed(motion)
    result = take_metrics(generated, motion, samples, sr, semantic)
    pred, target = srgr_inputs(generated, motion)
    assert result["srgr"] == srgr(pred, target, semantic)
    assert result["srgr_mean"] == srgr(pred, target, semantic, normalize="mean")
    assert result["pck"] == pck(pred, target)
    assert 0.9 < result["pck"] < 1.0  # 2 of 47 joints jittered
    assert result["l1_diversity"] == l1_diversity(pred)
    low = dataclasses.replace(generated, frames=generated.frames[::8], frame_time=1 / 15)
    wrists = joint_positions(low, ["RightHand", "LeftHand"])
    # The default averages over motion beats (AIST++'s definition); the alternative over audio.
    assert result["beat_align"] == beat_align(samples, sr, wrists, 15, over="motion")
    assert result["beat_align_over_audio"] == beat_align(samples, sr, wrists, 15, over="audio")
    assert result["beat_align"] != result["beat_align_over_audio"]
    target_wrists = joint_positions(
        dataclasses.replace(motion, frames=motion.frames[::8], frame_time=1 / 15),
        ["RightHand", "LeftHand"],
    )
    assert result["beat_align_target"] == beat_align(samples, sr, target_wrists, 15, over="motion")
    assert json.loads(json.dumps(result)) == result
    assert all(v is None or type(v) in (int, float) for v in result.values())


def test_beat2022_is_reported_for_long_enough_takes(tmp_path):
    make_demo_data(tmp_path, takes=1, seconds=14.0, seed=9)
    bvh = next(tmp_path.glob("*.bvh"))
    motion, audio = read_bvh(bvh), read_wav(bvh.with_suffix(".wav"))
    n = -(-motion.n_frames // 8)
    result = take_metrics(motion, motion, audio.samples, audio.sample_rate, np.full(n, 0.2))
    pred, _ = srgr_inputs(motion, motion)
    expected = beat_align(
        audio.samples, audio.sample_rate, pred.reshape(n, -1), 15, compat="beat2022"
    )
    assert result["beat_align_beat2022"] == pytest.approx(expected)
    assert 0.0 <= result["beat_align_beat2022"] <= 1.0


def test_lengths_are_cut_to_the_common_part_within_a_second(take):
    motion, samples, sr, semantic = take
    result = take_metrics(motion, motion, samples, sr, semantic[:-5])
    assert result["frames"] == semantic.size - 5
    short = dataclasses.replace(motion, frames=motion.frames[: 8 * 80])
    assert take_metrics(short, motion, samples, sr, semantic)["frames"] == 80
    with pytest.raises(ValueError, match="differ by more than 1 s"):
        take_metrics(motion, motion, samples, sr, semantic[:-20])


def test_stereo_48k_audio_and_zero_labels(take):
    motion, samples, sr, semantic = take
    from scipy.signal import resample_poly

    stereo = np.stack([resample_poly(samples, 3, 1)] * 2, axis=1)
    result = take_metrics(motion, perturbed(motion), stereo, 48000, np.zeros_like(semantic))
    assert result["srgr_mean"] is None  # undefined without semantic weight
    assert result["srgr"] == 0.0
    assert result["beat_align"] is not None
    assert result["beat_align_over_audio"] is not None


def test_silent_audio_gives_no_beat_align_in_either_direction(take):
    motion, samples, sr, semantic = take
    result = take_metrics(motion, perturbed(motion), np.zeros_like(samples), sr, semantic)
    assert result["beat_align"] is None
    assert result["beat_align_over_audio"] is None
    assert result["beat_align_target"] is None


def test_a_frozen_generated_pose_scores_zero_not_none(take):
    motion, samples, sr, semantic = take
    frozen = dataclasses.replace(motion, frames=np.repeat(motion.frames[:1], motion.n_frames, 0))
    result = take_metrics(frozen, motion, samples, sr, semantic)
    assert result["beat_align"] == 0.0
    assert result["beat_align_over_audio"] == 0.0
    assert result["beat_align_target"] > 0.0


def test_missing_joints_are_refused(take):
    motion, samples, sr, semantic = take
    names = list(motion.joint_names)
    names[names.index("LeftHand")] = "LeftWrist"
    renamed = dataclasses.replace(motion, joint_names=names)
    with pytest.raises(ValueError, match=r"generated motion lacks the joints \['LeftHand'"):
        take_metrics(renamed, motion, samples, sr, semantic)
    assert BEAT_TRAIN_JOINTS[0] == "Spine"
