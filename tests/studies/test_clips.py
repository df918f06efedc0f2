"""Clip building (pure NumPy): windows, baselines, playback data, labels, metrics."""

from __future__ import annotations

import json

import numpy as np
import pytest

from core_model import clips
from core_model.formats import Audio, read_bvh
from core_model.playback import playback_data


@pytest.fixture(scope="module")
def motion(demo_source):
    return read_bvh(next(demo_source.glob("*.bvh")))


def test_window_cuts_frames_by_time(motion):
    window = clips.motion_window(motion, 1.0, 2.5)
    assert window.n_frames == 180
    np.testing.assert_array_equal(window.frames, motion.frames[120:300])
    with pytest.raises(clips.ClipError):
        clips.motion_window(motion, 1.0, 1.001)


@pytest.mark.parametrize(
    ("start", "end"), [(-0.1, 1.0), (0.0, 6.5), (1.0, 1.2), (2.0, 1.0), (float("nan"), 1.0)]
)
def test_bad_windows_are_refused(start, end):
    with pytest.raises(clips.ClipError):
        clips.window_check(start, end, 6.0)


def test_segment_key_names_take_and_window_in_milliseconds():
    assert clips.segment_key("2_scott_0_1_1", 1.0, 3.25) == "2_scott_0_1_1@1000-3250"


def test_noise_touches_rotations_only_and_is_seeded(motion):
    window = clips.motion_window(motion, 0.0, 1.0)
    noisy = clips.noisy_motion(window, sigma=5.0, seed=1)
    diff = noisy.frames - window.frames
    hips = motion.channels[0]
    positions = [i for i, name in enumerate(hips) if name.endswith("position")]
    assert np.all(diff[:, positions] == 0)
    rotations = np.delete(diff, positions, axis=1)
    assert rotations.std() == pytest.approx(5.0, rel=0.05)
    again = clips.noisy_motion(window, sigma=5.0, seed=1)
    np.testing.assert_array_equal(again.frames, noisy.frames)
    with pytest.raises(clips.ClipError):
        clips.noisy_motion(window, sigma=0.0, seed=1)


def test_mean_pose_holds_the_take_mean(motion):
    window = clips.motion_window(motion, 2.0, 3.0)
    still = clips.mean_pose_motion(window, motion)
    np.testing.assert_allclose(still.frames, np.tile(motion.frames.mean(axis=0), (120, 1)))


def test_motion_fit_resamples_to_the_target_length(motion):
    fitted = clips.motion_fit(clips.motion_window(motion, 0, 2), 16, 8.0)
    assert fitted.n_frames == 16 and fitted.fps == 8.0
    np.testing.assert_array_equal(fitted.frames[1], motion.frames[15])


def test_playback_data_is_30_fps_float32(motion):
    window = clips.motion_window(motion, 0.0, 2.0)
    positions, skeleton = playback_data(window, 2.0)
    meta = json.loads(skeleton)
    assert meta["fps"] == 30 and meta["frame_count"] == 60
    data = np.frombuffer(positions, dtype="<f4").reshape(60, len(meta["joint_names"]), 3)
    assert np.isfinite(data).all()
    assert meta["bounds"]["min"][1] < meta["bounds"]["max"][1]


def test_audio_and_label_windows():
    audio = Audio(np.stack([np.arange(16000.0), np.zeros(16000)], axis=1) / 16000, 8000)
    cut = clips.audio_window(audio, 0.5, 1.0)
    assert cut.samples.shape == (4000,) and cut.samples[0] == pytest.approx(4000 / 32000)
    scores = np.arange(30, dtype=float)
    np.testing.assert_array_equal(clips.semantic_window(scores, 1.0, 2.0), np.arange(15, 30))
    padded = clips.semantic_window(scores, 1.5, 2.5)
    assert padded.shape == (15,) and padded[-1] == 0.0


def test_metrics_of_an_unreadable_skeleton_say_why(motion):
    window = clips.motion_window(motion, 0.0, 1.0)
    other = window.__class__(
        joint_names=["Root"],
        parents=[-1],
        offsets=[[0, 0, 0]],
        channels=[("Xrotation", "Yrotation", "Zrotation")],
        end_sites=[],
        frames=np.zeros((120, 3)),
        frame_time=window.frame_time,
    )
    result = clips.clip_metrics(other, other, Audio(np.zeros(16000), 16000), np.zeros(15))
    assert set(result) == {"error"} and "joints" in result["error"]
