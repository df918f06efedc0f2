"""Generation: windows chained by seed poses, long takes that keep moving, BVH on the take's skeleton."""

from __future__ import annotations

import json
import re
import shutil
import subprocess

import numpy as np
import pytest
import torch

from core_model.camn.config import TINY
from core_model.camn.generate import (
    TrainedModel,
    generate_motion,
    motion_as_bvh,
    resample_angles,
    rest_pose,
    untrained,
    window_plan,
)
from core_model.camn.takes import TakeArrays, load_take
from core_model.camn.vocabulary import SpeakerMap, Vocabulary
from core_model.demo import make_demo_data
from core_model.formats import read_bvh
from core_model.normalisation import Normalisation
from core_model.skeleton import BEAT_TRAIN_JOINTS, rotation_channel_indices

from .conftest import ROOT

BVH_LOADER = ROOT / "node_modules" / "three" / "examples" / "jsm" / "loaders" / "BVHLoader.js"
# three.js's BVHLoader, an independent reader, parses the file and counts its keyframes.
THREE_CHECK = """
import fs from 'fs';
import { BVHLoader } from '%s';
const result = new BVHLoader().parse(fs.readFileSync(process.argv[2], 'utf8'));
console.log(JSON.stringify({bones: result.skeleton.bones.length,
  tracks: result.clip.tracks.length, keys: result.clip.tracks[1].times.length}));
"""


def synthetic_take(n_frames: int, stem: str = "2_scott_0_10_10") -> TakeArrays:
    return TakeArrays(
        stem=stem,
        pose=np.zeros((n_frames, 141), dtype=np.float32),
        audio=np.zeros(n_frames * 16000 // 15, dtype=np.float32),
        facial=np.zeros((n_frames, 51), dtype=np.float32),
        word_index=np.full(n_frames, -1, dtype=np.int32),
        words=[],
        sem=np.zeros(n_frames, dtype=np.float32),
        emo=np.zeros(n_frames, dtype=np.int64),
        rotation_channels=[],
    )


class Recorder(torch.nn.Module):
    """Returns k + 1 everywhere on its k-th call and records the seeds it was given."""

    def __init__(self) -> None:
        super().__init__()
        self.seeds: list[torch.Tensor] = []

    def forward(self, seed, **inputs):
        assert inputs["audio"].shape == (1, 36266)
        self.seeds.append(seed.clone())
        return torch.full((1, seed.shape[1], 141), float(len(self.seeds)))


def test_window_plan_covers_the_take_with_seed_overlaps():
    assert window_plan(150, 34, 4) == [0, 30, 60, 90, 116]
    assert window_plan(154, 34, 4) == [0, 30, 60, 90, 120]
    assert window_plan(20, 34, 4) == [0]
    for n in (34, 35, 63, 64, 65, 1800):
        starts = window_plan(n, 34, 4)
        assert starts[0] == 0 and starts[-1] + 34 == n
        assert all(b - a <= 30 for a, b in zip(starts, starts[1:], strict=False))


def test_windows_are_seeded_with_the_last_generated_frames_and_cross_faded():
    recorder = Recorder()
    identity = Normalisation(np.zeros(141), np.ones(141))
    trained = TrainedModel(
        recorder,
        TINY,
        Vocabulary(["<pad>", "<sos>", "<eos>", "<unk>"]),
        identity,
        SpeakerMap(),
        None,
        None,
        torch.device("cpu"),
    )
    take = synthetic_take(150)
    take.pose[:4] = 7.0  # the first window's seed is the take's own first poses
    out = generate_motion(trained, take)
    assert len(recorder.seeds) == 5
    for seed in recorder.seeds:
        assert seed[0, :4, 141].eq(1).all() and seed[0, 4:].eq(0).all()
    assert recorder.seeds[0][0, :4, :141].eq(7).all()
    # Windows 1-3 start 30 frames on: seeded with the previous window's last 4 frames (k),
    # which then fade into the new window's output (k + 1) by 1/5 .. 4/5.
    for k in (1, 2, 3):
        assert recorder.seeds[k][0, :4, :141].eq(k).all()
        fade = np.arange(1, 5) / 5
        np.testing.assert_allclose(out[30 * k : 30 * k + 4, 0], (1 - fade) * k + fade * (k + 1))
        # ... up to where the next window (or, for k = 3, the end-aligned last one) begins.
        assert (out[30 * k + 4 : min(30 * k + 30, 116), 0] == k + 1).all()
    # The last window is aligned to the end: 8 frames of overlap, faded over 8.
    assert recorder.seeds[4][0, :4, :141].eq(4).all()
    fade = np.arange(1, 9) / 9
    np.testing.assert_allclose(out[116:124, 0], (1 - fade) * 4 + fade * 5)
    assert (out[124:, 0] == 5).all() and out.shape == (150, 141)


@pytest.mark.slow
def test_a_two_minute_take_keeps_moving_to_the_end(tmp_path):
    """Chained windows keep moving (the reference is reported to freeze after ~30 s, issue #63)."""
    make_demo_data(tmp_path, takes=1, seconds=120.0, seed=3, raters=1)
    stem = next(tmp_path.glob("*.bvh")).stem
    take = load_take(tmp_path, stem)
    assert take.n_frames == 1800
    trained = untrained(TINY, Normalisation.fit([take.pose]), seed=0)
    motion = generate_motion(trained, take)
    assert motion.shape == (1800, 141) and np.isfinite(motion).all()
    last = motion[-450:].reshape(450, 47, 3)
    early = motion[450:900].reshape(450, 47, 3)
    per_joint = last.std(axis=0).max(axis=1)  # degrees, largest axis of each joint
    assert per_joint.min() > 1e-4
    assert np.median(per_joint) > 2e-3
    assert np.median(per_joint) > 0.25 * np.median(early.std(axis=0).max(axis=1))
    # Not frozen: every frame of the last 30 s differs from the one before.
    assert (np.abs(np.diff(motion[-450:], axis=0)).max(axis=1) > 0).all()


@pytest.mark.slow
def test_cli_generates_a_bvh_on_the_takes_skeleton(tiny_run, beat_folder, tmp_path, capsys):
    from core_model.camn.__main__ import main

    stem = "6_carla_0_86_86"
    out = tmp_path / "out.bvh"
    assert (
        main(
            [
                "generate",
                "--run",
                str(tiny_run),
                "--take",
                stem,
                "--data",
                str(beat_folder),
                "--out",
                str(out),
            ]
        )
        == 0
    )
    assert "120 frames at 15 fps" in capsys.readouterr().out
    take = read_bvh(beat_folder / f"{stem}.bvh")
    generated = read_bvh(out)
    assert generated.joint_names == take.joint_names
    assert generated.channels == take.channels
    np.testing.assert_array_equal(generated.parents, take.parents)
    np.testing.assert_allclose(generated.offsets, take.offsets)
    assert len(generated.end_sites) == len(take.end_sites)
    assert generated.n_frames == 120 and generated.fps == pytest.approx(15.0)
    columns = rotation_channel_indices(generated, BEAT_TRAIN_JOINTS)
    others = np.setdiff1d(np.arange(generated.n_channels), columns)
    assert np.isfinite(generated.frames).all()
    assert generated.frames[:, columns].std(axis=0).max() > 0
    # The other channels hold the take's mean pose, in every frame.
    np.testing.assert_allclose(
        generated.frames[:, others], np.tile(rest_pose(take)[others], (120, 1)), atol=1e-5
    )

    # Plain standard BVH: HIERARCHY, ROOT, balanced braces, MOTION, Frames, Frame Time, rows.
    text = out.read_text()
    header, motion = text.split("MOTION\n")
    assert header.startswith("HIERARCHY\nROOT Hips\n")
    assert header.count("{") == header.count("}") == len(take.joint_names) + len(take.end_sites)
    assert re.match(r"Frames: 120\nFrame Time: 0\.0666", motion)
    rows = motion.strip().split("\n")[2:]
    assert len(rows) == 120 and all(len(r.split()) == 228 for r in rows)

    if shutil.which("node") and BVH_LOADER.is_file():
        script = tmp_path / "check.mjs"
        script.write_text(THREE_CHECK % BVH_LOADER.as_posix())
        result = subprocess.run(
            ["node", str(script), str(out)], capture_output=True, text=True, timeout=60
        )
        assert result.returncode == 0, result.stderr
        parsed = json.loads(result.stdout)
        n_bones = len(take.joint_names) + len(take.end_sites)
        assert parsed == {"bones": n_bones, "tracks": 2 * len(take.joint_names), "keys": 120}

    # By path, at the take's own frame rate.
    at_take_rate = tmp_path / "120fps.bvh"
    assert (
        main(
            [
                "generate",
                "--run",
                str(tiny_run),
                "--take",
                str(beat_folder / f"{stem}.bvh"),
                "--out",
                str(at_take_rate),
                "--fps",
                "take",
            ]
        )
        == 0
    )
    resampled = read_bvh(at_take_rate)
    assert resampled.fps == pytest.approx(120.0) and resampled.n_frames == 119 * 8 + 1
    np.testing.assert_allclose(resampled.frames[::8], generated.frames, atol=1e-4)

    assert (
        main(
            [
                "generate",
                "--run",
                str(tiny_run),
                "--take",
                "no_such_take",
                "--data",
                str(beat_folder),
                "--out",
                str(out),
            ]
        )
        == 1
    )


def test_angles_are_resampled_and_averaged_across_the_wrap():
    frames = np.array([[170.0], [-170.0]])
    np.testing.assert_allclose(resample_angles(frames, 15, 30), [[170.0], [180.0], [190.0]])
    skeleton = read_bvh_like(np.array([[0, 0, 0, 179.0, 0, 0], [0, 0, 0, -179.0, 0, 0]]))
    assert abs(rest_pose(skeleton)[3]) == pytest.approx(180.0)


def read_bvh_like(frames: np.ndarray):
    from core_model.formats import BvhMotion

    return BvhMotion(
        joint_names=["root"],
        parents=np.array([-1]),
        offsets=np.zeros((1, 3)),
        channels=[("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")],
        end_sites=[(0, np.array([0.0, 1.0, 0.0]))],
        frames=frames,
        frame_time=1 / 15,
    )


def test_motion_as_bvh_fills_the_training_joints(beat_folder):
    take = read_bvh(sorted(beat_folder.glob("*.bvh"))[0])
    angles = np.full((10, 141), 12.5)
    motion = motion_as_bvh(take, angles)
    columns = rotation_channel_indices(motion, BEAT_TRAIN_JOINTS)
    assert (motion.frames[:, columns] == 12.5).all() and motion.n_frames == 10
