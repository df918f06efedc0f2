"""The FGD autoencoder: CLI training on a tiny synthetic folder, the extractor, torch isolation."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from core_model.demo import make_demo_data
from core_model.formats import BvhMotion, read_bvh, read_wav, write_bvh

ROOT = Path(__file__).resolve().parents[2]


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(
        [sys.executable, "-m", "core_model.fgd", *args],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
        timeout=120,
    )


@pytest.fixture(scope="module")
def takes(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("fgd-takes")
    make_demo_data(folder, takes=2, seconds=6.0, seed=7)
    return folder


@pytest.fixture(scope="module")
def ae_dir(takes, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("fgd-ae") / "ae"
    result = run_cli("train", "--data", str(takes), "--out", str(out), "--epochs", "2")
    assert result.returncode == 0, result.stderr
    assert "wrote" in result.stdout
    return out


@pytest.mark.slow
def test_cli_writes_an_ae_folder(ae_dir, takes):
    manifest = json.loads((ae_dir / "autoencoder.json").read_text())
    assert manifest["layout"]["kind"] == "beat141"
    assert len(manifest["layout"]["joints"]) == 47
    sizes = [manifest[key] for key in ("fps", "window", "stride", "feature_dim")]
    assert sizes == [15, 34, 10, 300]
    # 6 s at 15 fps = 90 frames -> (90 - 34) // 10 + 1 = 6 windows per take.
    assert manifest["training"]["windows"] == 12
    assert manifest["training"]["epochs"] == 2
    assert manifest["training"]["static_filter"] == "frozen"
    assert manifest["training"]["dropped_static_windows"] == 0
    assert len(manifest["training"]["loss"]) == 2
    assert all(np.isfinite(manifest["training"]["loss"]))
    with np.load(ae_dir / "normalisation.npz") as stats:
        assert stats["mean"].shape == stats["std"].shape == (141,)
        assert np.all(stats["std"] > 0)


def test_cli_reports_an_empty_folder(tmp_path, capsys):
    from core_model.fgd.__main__ import main

    assert main(["train", "--data", str(tmp_path), "--out", str(tmp_path / "ae")]) == 1
    assert "no .bvh files" in capsys.readouterr().err
    assert not (tmp_path / "ae").exists()


@pytest.mark.slow
def test_extractor_features(ae_dir, takes):
    from core_model.fgd import FeatureExtractor
    from core_model.fgd.data import ChannelLayout, motion_frames, windows

    extractor = FeatureExtractor(ae_dir)
    motion = read_bvh(sorted(takes.glob("*.bvh"))[0])
    features = extractor.motion_features(motion)
    assert features.shape == (6, 300)
    assert np.isfinite(features).all()
    assert features.std(axis=0).max() > 0  # windows differ, so do their features

    frames = motion_frames(motion, ChannelLayout.for_motion(motion))
    assert frames.shape == (90, 141)
    np.testing.assert_allclose(extractor.features(frames), features, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(extractor.features(windows(frames)), features, rtol=1e-6, atol=1e-9)
    # A batch of twice the windows may take another float32 kernel (summation order): equal to
    # float32 precision for features of this size, not bit for bit.
    np.testing.assert_allclose(
        extractor.features([frames, frames])[6:], features, rtol=1e-5, atol=1e-6
    )
    assert extractor.features(frames, stride=1).shape == (57, 300)
    assert extractor.features(frames[:20]).shape == (0, 300)

    with pytest.raises(ValueError, match=r"expected \(T, 141\)"):
        extractor.features(frames[:, :100])
    with pytest.raises(ValueError, match=r"expected \(N, 34, 141\)"):
        extractor.features(np.zeros((3, 30, 141)))
    bad = frames.copy()
    bad[5, 5] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        extractor.features(bad)


@pytest.mark.slow
def test_extractor_refuses_a_missing_or_foreign_motion(ae_dir, tmp_path):
    from core_model.fgd import FeatureExtractor

    with pytest.raises(FileNotFoundError, match="not an AE folder"):
        FeatureExtractor(tmp_path)
    extractor = FeatureExtractor(ae_dir)
    with pytest.raises(ValueError, match="has no joint 'Spine'"):
        extractor.motion_features(small_skeleton_motion(60))


def small_skeleton_motion(n_frames: int, seed: int = 0) -> BvhMotion:
    rng = np.random.default_rng(seed)
    frames = np.cumsum(rng.normal(size=(n_frames, 12)), axis=0)
    return BvhMotion(
        joint_names=["root", "upper", "lower"],
        parents=np.array([-1, 0, 1]),
        offsets=np.array([[0.0, 0, 0], [0, 10, 0], [0, 10, 0]]),
        channels=[
            ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"),
            ("Zrotation", "Xrotation", "Yrotation"),
            ("Xrotation", "Yrotation", "Zrotation"),
        ],
        end_sites=[(2, np.array([0.0, 5, 0]))],
        frames=frames,
        frame_time=1 / 30,
    )


@pytest.mark.slow
def test_non_beat_skeleton_trains_on_all_rotation_channels(tmp_path):
    from core_model.fgd import FeatureExtractor
    from core_model.fgd.train import train_autoencoder

    data = tmp_path / "takes"
    data.mkdir()
    write_bvh(small_skeleton_motion(240, seed=1), data / "a.bvh")
    write_bvh(small_skeleton_motion(200, seed=2), data / "b.bvh")
    summary = train_autoencoder(data, tmp_path / "ae", epochs=3, log=lambda _: None)
    assert summary["layout"]["kind"] == "rotations"
    assert summary["layout"]["joints"] == ["root", "upper", "lower"]
    # 30 fps -> 15 fps: 120 and 100 frames -> 9 + 7 windows; 3 joints x 3 rotations = 9 dims.
    assert summary["training"]["windows"] == 16
    losses = summary["training"]["loss"]
    assert losses[-1] < losses[0]
    extractor = FeatureExtractor(tmp_path / "ae")
    assert extractor.dims == 9
    features = extractor.motion_features(small_skeleton_motion(150, seed=3))
    assert features.shape == (5, 300) and np.isfinite(features).all()  # 75 frames at 15 fps


def static_by_loop(windows, centre_of, threshold=0.02):
    """Whether each window's mean |x - centre| is below the threshold, one window at a time."""
    flags = []
    for window in windows:
        window = np.asarray(window, dtype=np.float64)
        centre = centre_of(window)
        total = 0.0
        for frame in window:
            for value, c in zip(frame, centre, strict=True):
                total += abs(value - c)
        flags.append(total / window.size < threshold)
    return flags


def test_static_window_mask_rules():
    from core_model.fgd.data import static_window_mask

    rng = np.random.default_rng(0)
    mean_pose = np.arange(5) * 3.0
    moving = mean_pose + np.cumsum(rng.normal(size=(34, 5)), axis=0)
    frozen_away = np.tile(mean_pose + 10, (34, 1))
    at_mean = mean_pose + 0.001 * rng.normal(size=(34, 5))
    # Near the mean pose on average (0.015) but not frozen: 4 frames step 0.1275 away, so
    # its deviation from its own mean is 2 * (4/34) * (30/34) * 0.1275 = 0.026.
    excursion = np.tile(mean_pose, (34, 1))
    excursion[:4] += 0.1275
    batch = np.stack([moving, frozen_away, at_mean, excursion])

    frozen = static_window_mask(batch, rule="frozen")
    reference = static_window_mask(batch, rule="reference", mean_pose=mean_pose)
    assert frozen.tolist() == static_by_loop(batch, lambda w: w.mean(axis=0))
    assert reference.tolist() == static_by_loop(batch, lambda w: mean_pose)
    assert frozen.tolist() == [False, True, True, False]
    assert reference.tolist() == [False, False, True, True]
    assert not static_window_mask(batch, rule="none").any()
    with pytest.raises(ValueError, match="mean pose"):
        static_window_mask(batch, rule="reference")
    with pytest.raises(ValueError, match="frozen, reference, none"):
        static_window_mask(batch, rule="window")


@pytest.mark.parametrize(("rule", "dropped"), [("frozen", 4), ("reference", 2), ("none", 0)])
def test_training_windows_drop_by_the_rule_with_the_training_mean(rule, dropped):
    from core_model.fgd.data import windows
    from core_model.fgd.train import training_windows

    rng = np.random.default_rng(1)
    mean_pose = np.arange(6) * 3.0
    walk = np.cumsum(rng.normal(size=(50, 6)), axis=0)
    # Each take averages to mean_pose, so the training frames' mean pose is mean_pose.
    moving = np.concatenate([mean_pose + walk, mean_pose - walk])  # 7 moving windows
    frozen_away = np.concatenate([np.tile(mean_pose + 5, (40, 1)), np.tile(mean_pose - 5, (40, 1))])
    at_mean = np.tile(mean_pose, (50, 1))  # 2 windows, frozen and on the mean pose
    poses = [p.astype(np.float32) for p in (moving, frozen_away, at_mean)]

    normalisation, data, count = training_windows(poses, static_filter=rule)
    all_frames = np.concatenate(poses).astype(np.float64)
    np.testing.assert_allclose(normalisation.mean, mean_pose, atol=1e-5)
    kept = []
    centre_of = {
        "frozen": lambda w: w.mean(axis=0),
        "reference": lambda w: all_frames.mean(axis=0),
        "none": lambda w: np.full(6, np.inf),
    }[rule]
    for pose in poses:
        raw = windows(pose)
        kept += [
            w for w, static in zip(raw, static_by_loop(raw, centre_of), strict=True) if not static
        ]
    assert count == dropped == 14 - len(kept)
    np.testing.assert_allclose(data, normalisation.apply(np.stack(kept)), rtol=1e-6)


def test_cli_static_filter_is_recorded(tmp_path, capsys):
    from core_model.fgd.__main__ import main

    data = tmp_path / "takes"
    data.mkdir()
    write_bvh(small_skeleton_motion(240, seed=1), data / "a.bvh")
    still = small_skeleton_motion(200, seed=2)
    write_bvh(dataclasses.replace(still, frames=np.tile(still.frames[0], (200, 1))), data / "b.bvh")
    for rule, dropped in (("frozen", 7), ("reference", 0)):
        out = tmp_path / rule
        args = ["train", "--data", str(data), "--out", str(out), "--epochs", "1"]
        assert main([*args, "--static-filter", rule]) == 0
        training = json.loads((out / "autoencoder.json").read_text())["training"]
        assert training["static_filter"] == rule
        assert training["dropped_static_windows"] == dropped
        assert training["windows"] == 16 - dropped  # 9 + 7 windows at 15 fps
    assert "7 static windows dropped (frozen filter)" in capsys.readouterr().out


@pytest.mark.slow
def test_metrics_and_fgd_do_not_import_torch():
    code = (
        "import sys\n"
        "import core_model.metrics, core_model.metrics.service, core_model.metrics.motion\n"
        "import core_model.fgd, core_model.fgd.data\n"
        "assert 'torch' not in sys.modules, 'torch was imported'\n"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert result.returncode == 0, result.stderr


@pytest.mark.slow
def test_service_reports_fgd_with_an_extractor(ae_dir, takes):
    from core_model.fgd import FeatureExtractor
    from core_model.metrics.service import take_metrics

    extractor = FeatureExtractor(ae_dir)
    bvh = sorted(takes.glob("*.bvh"))
    target = read_bvh(bvh[0])
    audio = read_wav(bvh[0].with_suffix(".wav"))
    semantic = np.full(90, 0.3)
    same = take_metrics(
        target, target, audio.samples, audio.sample_rate, semantic, feature_extractor=extractor
    )
    assert same["fgd"] == pytest.approx(0.0, abs=1e-6)

    other = read_bvh(bvh[1])
    other = dataclasses.replace(other, frames=other.frames[: target.n_frames])
    different = take_metrics(
        other, target, audio.samples, audio.sample_rate, semantic, feature_extractor=extractor
    )
    assert different["fgd"] > 1e-3
    assert json.loads(json.dumps(different)) == different
