"""CaMN's data: per-frame alignment, BEAT's label rule, splits, statistics, the take cache."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from core_model.camn import takes as camn_takes
from core_model.camn.config import TINY
from core_model.camn.data import CamnData
from core_model.camn.splits import beat_split, split_takes
from core_model.camn.takes import TakeArrays, label_time_offset, load_take
from core_model.camn.vocabulary import PAD, UNK, SpeakerMap, Vocabulary, load_word_vectors
from core_model.camn.windows import WindowSet
from core_model.formats import (
    normalize_word,
    read_bvh,
    read_emo,
    read_sem,
    read_textgrid,
    read_wav,
)
from core_model.skeleton import BEAT_TRAIN_JOINTS, rotation_channel_indices

from .conftest import ROOT

TRAIN = ["2_scott_0_70_70", "4_lawrence_0_47_47"]
VAL = ["6_carla_0_86_86"]


def first_row(rows, t, default):
    """BEAT's loader, literally: the first row with start <= t <= end."""
    for start, end, value in rows:
        if start <= t <= end:
            return value
    return default


def copy_take(source, stem, target, new_stem=None, *, skip=()):
    """Copy take ``stem`` (media, sem, emo) into ``target``, optionally renamed."""
    new_stem = new_stem or stem
    (target / "sem").mkdir(parents=True, exist_ok=True)
    (target / "emo").mkdir(parents=True, exist_ok=True)
    for suffix in (".bvh", ".wav", ".TextGrid", ".json"):
        if suffix not in skip:
            shutil.copy(source / f"{stem}{suffix}", target / f"{new_stem}{suffix}")
    shutil.copy(source / "sem" / f"{stem}.txt", target / "sem" / f"{new_stem}.txt")
    shutil.copy(source / "emo" / f"{stem}.csv", target / "emo" / f"{new_stem}.csv")


@pytest.fixture(scope="module")
def data(beat_folder, tmp_path_factory) -> CamnData:
    return CamnData.build(beat_folder, cache_dir=tmp_path_factory.mktemp("cache"))


def test_split_of_the_demo_folder(data):
    assert data.split.train == TRAIN and data.split.val == VAL and data.split.test == []
    assert set(data.split.rule.values()) == {"beat"}


def test_take_shapes_and_alignment(data, beat_folder):
    config = TINY
    for stem, take in data.takes.items():
        # 8 s at 15 fps; audio exactly 120 frames' worth at 16 kHz.
        assert take.n_frames == 120
        assert take.pose.shape == (120, 141) and take.pose.dtype == np.float32
        assert take.audio.shape == (120 * 16000 // 15,)
        assert take.facial.shape == (120, 51)
        assert take.sem.shape == take.emo.shape == take.word_index.shape == (120,)
        assert take.notes == []
        motion = read_bvh(beat_folder / f"{stem}.bvh")
        columns = rotation_channel_indices(motion, BEAT_TRAIN_JOINTS)
        np.testing.assert_array_equal(take.pose, motion.frames[::8, columns].astype(np.float32))
        np.testing.assert_array_equal(take.audio, read_wav(beat_folder / f"{stem}.wav").samples)

    windows = data.windows("train", config, drop_static=False)
    assert len(windows) == 2 * ((120 - 34) // 10 + 1)
    stats = data.normalisation
    for i in range(len(windows)):
        k, start = windows.index[i]
        take = windows.takes[k]
        item = windows[i]
        assert item["audio"].shape == (36266,) and config.audio_samples == 36266
        offset = (start // 10) * 10 * 16000 // 15  # floor(i * 10 * 16000 / 15) for window i
        np.testing.assert_array_equal(item["audio"], take.audio[offset : offset + 36266])
        np.testing.assert_allclose(
            item["pose"],
            (take.pose[start : start + 34] - stats.mean) / stats.std,
            rtol=1e-5,
            atol=1e-5,
        )
        assert item["facial"].shape == (34, 51) and item["words"].shape == (34,)
        np.testing.assert_array_equal(item["sem"], take.sem[start : start + 34])
        assert int(item["speaker"]) == int(take.stem.split("_")[0]) - 1
    # The last window of each take ends exactly at the end of its audio.
    k, start = windows.index[8]
    assert start == 80 and (start * 16000 // 15) + 36266 <= windows.takes[k].audio.shape[0]


def test_facial_is_resampled_to_15_fps(data, beat_folder):
    from core_model.formats import read_facial

    stem = TRAIN[0]
    facial = read_facial(beat_folder / f"{stem}.json")
    # At 60 fps every 4th frame falls exactly on t = i / 15.
    np.testing.assert_allclose(data.takes[stem].facial, facial.weights[::4][:120], atol=1e-6)


def test_labels_per_frame_follow_beats_first_row_rule(data, beat_folder):
    for stem, take in data.takes.items():
        sem_rows = [
            (r.start, r.end, r.score) for r in read_sem(beat_folder / "sem" / f"{stem}.txt")
        ]
        emo_rows = [
            (r.start, r.end, r.class_id) for r in read_emo(beat_folder / "emo" / f"{stem}.csv")
        ]
        words = read_textgrid(beat_folder / f"{stem}.TextGrid")
        word_rows = [(w.start, w.end, normalize_word(w.text)) for w in words]
        for i in range(take.n_frames):
            t = i / 15
            assert take.sem[i] == np.float32(first_row(sem_rows, t, 0.0))
            assert take.emo[i] == first_row(emo_rows, t, 0)
            word = first_row(word_rows, t, None)
            assert (take.words[take.word_index[i]] if take.word_index[i] >= 0 else None) == word
    assert any(take.sem.max() > 0 for take in data.takes.values())
    assert data.takes["6_carla_0_86_86"].emo.max() == 3  # sequence 86 is a sadness take


def test_first_row_wins_on_overlaps_and_shared_edges(beat_folder, tmp_path):
    stem = TRAIN[0]
    copy_take(beat_folder, stem, tmp_path)
    (tmp_path / "sem" / f"{stem}.txt").write_text(
        "05_iconic_l\t0.0\t1.0\t1.0\t0.5\n"
        "08_metaphoric_l\t1.0\t2.0\t1.0\t0.8\n"
        "02_deictic_l 1.5 3.0 1.5 0.2 spaces instead of tabs\n"
    )
    take = load_take(tmp_path, stem)
    assert take.sem[15] == np.float32(0.5)  # t = 1.0: on both rows' edges, the first wins
    assert take.sem[16] == np.float32(0.8)
    assert take.sem[30] == np.float32(0.8)  # t = 2.0, inside rows 2 and 3
    assert take.sem[31] == np.float32(0.2)
    assert take.sem[46] == np.float32(0.0)  # t = 3.067: no row


def test_b_halves_read_labels_30_s_later(beat_folder, tmp_path):
    copy_take(beat_folder, TRAIN[0], tmp_path, "5_stewart_0_65_b")
    (tmp_path / "sem" / "5_stewart_0_65_b.txt").write_text("06_iconic_m\t30.0\t30.5\t0.5\t0.6\n")
    (tmp_path / "emo" / "5_stewart_0_65_b.csv").write_text(
        "00_neutral,0,30,30,0\n01_happiness,30,60,30,1\n"
    )
    take = load_take(tmp_path, "5_stewart_0_65_b")
    assert label_time_offset("5_stewart_0_65_b") == 30.0
    assert label_time_offset("5_stewart_1_1_b") == 300.0
    assert label_time_offset("5_stewart_0_65_a") == label_time_offset(TRAIN[0]) == 0.0
    np.testing.assert_array_equal(take.sem[:8], np.full(8, 0.6, dtype=np.float32))
    assert take.sem[8] == 0
    # t = 30.0 is on both emotion rows: the first (neutral) wins; then happiness.
    assert take.emo[0] == 0 and (take.emo[1:] == 1).all()


def test_frame_arrays_win_over_txt_and_csv(beat_folder, tmp_path):
    stem = TRAIN[0]
    copy_take(beat_folder, stem, tmp_path)
    sem = np.linspace(0, 1, 120, dtype=np.float32)
    emo = (np.arange(120) % 8).astype(np.int8)
    np.save(tmp_path / f"{stem}.sem.npy", sem)
    np.save(tmp_path / f"{stem}.emo.npy", emo)
    take = load_take(tmp_path, stem)
    np.testing.assert_array_equal(take.sem, sem)
    np.testing.assert_array_equal(take.emo, emo.astype(np.int64))
    # Exported at another rate: the txt/csv are used, and the take says why.
    (tmp_path / "manifest.json").write_text(json.dumps({"fps": 30}))
    take = load_take(tmp_path, stem)
    from_files = load_take(beat_folder, stem)
    np.testing.assert_array_equal(take.sem, from_files.sem)
    np.testing.assert_array_equal(take.emo, from_files.emo)
    assert any("30 fps" in note for note in take.notes)


def test_missing_files_are_zero_filled_and_noted(beat_folder, tmp_path):
    stem = TRAIN[0]
    copy_take(beat_folder, stem, tmp_path, skip=(".json", ".TextGrid"))
    take = load_take(tmp_path, stem)
    assert take.n_frames == 120
    assert not take.facial.any()
    assert (take.word_index == -1).all()
    assert any("face zero-filled" in note for note in take.notes)
    assert any("TextGrid" in note for note in take.notes)


def test_vocabulary_comes_from_the_training_split(data):
    vocabulary = data.vocabulary
    assert vocabulary.words[:4] == ["<pad>", "<sos>", "<eos>", "<unk>"]
    train_words = set().union(*(data.takes[s].words for s in TRAIN))
    assert set(vocabulary.words[4:]) == train_words
    val = data.takes[VAL[0]]
    val_ids = vocabulary.frame_ids(val)
    unseen = [w for w in val.words if w not in train_words]
    assert unseen  # the val take says words the training takes do not
    for i in range(val.n_frames):
        if val.word_index[i] < 0:
            assert val_ids[i] == PAD
        elif val.words[val.word_index[i]] in unseen:
            assert val_ids[i] == UNK
        else:
            assert vocabulary.words[val_ids[i]] == val.words[val.word_index[i]]


def test_normalisation_uses_the_training_split_only(data):
    train = np.concatenate([data.takes[s].pose for s in TRAIN]).astype(np.float64)
    everything = np.concatenate([t.pose for t in data.takes.values()]).astype(np.float64)
    np.testing.assert_allclose(data.normalisation.mean, train.mean(axis=0))
    std = train.std(axis=0)
    std[std < 1e-6] = 1.0  # dims that never move normalise to 0
    np.testing.assert_allclose(data.normalisation.std, std)
    assert not np.allclose(data.normalisation.mean, everything.mean(axis=0))


def test_second_build_reads_from_the_cache(beat_folder, tmp_path, monkeypatch):
    first = CamnData.build(beat_folder, cache_dir=tmp_path)
    entries = sorted(p.name for p in tmp_path.iterdir())
    assert len(entries) == 3

    def refuse(path, *args, **kwargs):
        raise AssertionError(f"parsed {path} again")

    for name in ("read_bvh", "read_wav", "read_facial", "read_textgrid", "read_sem", "read_emo"):
        monkeypatch.setattr(camn_takes, name, refuse)
    second = CamnData.build(beat_folder, cache_dir=tmp_path)
    for stem, take in first.takes.items():
        again = second.takes[stem]
        for name in ("pose", "audio", "facial", "word_index", "sem", "emo"):
            np.testing.assert_array_equal(getattr(again, name), getattr(take, name))
        assert again.words == take.words
    assert isinstance(second.takes[TRAIN[0]].audio, np.memmap)
    np.testing.assert_array_equal(second.normalisation.mean, first.normalisation.mean)

    # A changed source file is a cache miss.
    path = beat_folder / "sem" / f"{TRAIN[0]}.txt"
    stat = path.stat()
    try:
        os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns + 1_000_000_000))
        with pytest.raises(AssertionError, match="parsed"):
            CamnData.build(beat_folder, cache_dir=tmp_path)
    finally:
        os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns))


def static_starts_by_loop(pose, centre_of, *, window=34, stride=10, threshold=0.02):
    """The first frames of the windows whose mean |pose - centre| is below the threshold."""
    starts = []
    for start in range(0, pose.shape[0] - window + 1, stride):
        frames = pose[start : start + window].astype(np.float64)
        centre = centre_of(frames)
        total = 0.0
        for frame in frames:
            total += float(np.abs(frame - centre).sum())
        if total / frames.size < threshold:
            starts.append(start)
    return starts


def _take_with_static_stretches() -> tuple[TakeArrays, np.ndarray]:
    """A take frozen away from the mean pose, then moving, then held at the mean pose."""
    rng = np.random.default_rng(0)
    mean_pose = rng.uniform(-30, 30, 141)
    pose = np.empty((154, 141))
    pose[:44] = mean_pose + 10 + 0.001 * rng.normal(size=(44, 141))
    pose[44:100] = pose[43] + np.cumsum(rng.normal(size=(56, 141)), axis=0)
    pose[100:] = mean_pose + 0.001 * rng.normal(size=(54, 141))
    take = TakeArrays(
        stem="2_scott_0_10_10",
        pose=pose.astype(np.float32),
        audio=np.zeros(154 * 16000 // 15, dtype=np.float32),
        facial=np.zeros((154, 51), dtype=np.float32),
        word_index=np.full(154, -1, dtype=np.int32),
        words=[],
        sem=np.zeros(154, dtype=np.float32),
        emo=np.zeros(154, dtype=np.int64),
        rotation_channels=[],
    )
    return take, mean_pose


@pytest.mark.parametrize(
    ("rule", "expected"),
    [
        # Frozen windows wherever they are: the first stretch and the one at the mean pose.
        ("frozen", [0, 10, 100, 110, 120]),
        # Only windows on the dataset's mean pose: the frozen stretch away from it stays.
        ("reference", [100, 110, 120]),
        ("none", []),
    ],
)
def test_static_filter_drops_exactly_its_windows(rule, expected):
    from core_model.normalisation import Normalisation

    take, mean_pose = _take_with_static_stretches()
    stats = Normalisation(mean=mean_pose, std=np.ones(141))
    config = TINY.replace(static_filter=rule)
    vocabulary = Vocabulary(["<pad>", "<sos>", "<eos>", "<unk>"])
    kept = WindowSet([take], config, vocabulary, SpeakerMap(), stats, drop_static=True)
    centre_of = {
        "frozen": lambda frames: frames.mean(axis=0),
        "reference": lambda frames: mean_pose,
        "none": None,
    }[rule]
    by_loop = [] if centre_of is None else static_starts_by_loop(take.pose, centre_of)
    assert by_loop == expected
    all_starts = list(range(0, 121, 10))
    assert [start for _, start in kept.index] == [s for s in all_starts if s not in expected]
    assert kept.dropped == len(expected) and kept.static_filter == rule
    every = WindowSet([take], config, vocabulary, SpeakerMap(), stats, drop_static=False)
    assert len(every) == 13 and every.dropped == 0 and every.static_filter == "none"


def test_reference_filter_uses_the_training_splits_mean_pose(data):
    """The reference's centre is its dataset's bvh_mean; here the training split's mean."""
    config = TINY.replace(static_filter="reference", static_window_deg=1.5)
    windows = data.windows("val", config)
    take = data.takes[VAL[0]]
    train_mean = np.concatenate([data.takes[s].pose for s in TRAIN]).astype(np.float64).mean(0)
    expected = static_starts_by_loop(take.pose, lambda frames: train_mean, threshold=1.5)
    # A threshold this high drops some demo windows (the reference's 0.02 drops none of them).
    assert 0 < len(expected) < len(windows) + len(expected)
    assert windows.dropped == len(expected)
    assert not {start for _, start in windows.index} & set(expected)


SPLITS = {
    # 4-hour speaker 2
    "2_scott_0_1_1": "test",
    "2_scott_0_8_8": "test",
    "2_scott_0_9_9": "train",
    "2_scott_0_56_56": "train",
    "2_scott_0_57_57": "val",
    "2_scott_0_64_64": "val",
    "2_scott_0_65_65": "test",
    "2_scott_0_66_66": "train",
    "2_scott_0_71_71": "train",
    "2_scott_0_72_72": "val",
    "2_scott_0_73_73": "test",
    "2_scott_0_86_86": "val",
    "2_scott_0_87_87": "test",
    "2_scott_0_111_111": "test",
    "2_scott_0_117_117": "train",
    "2_scott_0_118_118": "val",
    "2_scott_1_1_1": "test",
    "2_scott_1_2_2": "train",
    "2_scott_1_11_11": "train",
    "2_scott_1_12_12": "val",
    "2_scott_0_1_8": "test",  # an uncut v0.1 file whose sequences agree
    "2_scott_0_1_9": None,  # ... and one whose do not
    "2_scott_2_1_1": None,  # Chinese: not in the English rule
    "2_scott_0_65_a": None,  # 4-hour speakers have no halves
    # 1-hour speaker 5
    "5_stewart_0_4_4": "test",
    "5_stewart_0_5_5": "val",
    "5_stewart_0_8_8": "val",
    "5_stewart_0_9_9": "train",
    "5_stewart_0_16_16": "train",
    "5_stewart_0_17_17": None,
    "5_stewart_0_66_66": "train",
    "5_stewart_0_118_118": "train",
    "5_stewart_0_65_65": None,
    "5_stewart_0_65_a": "test",
    "5_stewart_0_65_b": "val",
    "5_stewart_0_111_b": "val",
    "5_stewart_0_66_a": None,
    "5_stewart_1_1_a": "test",
    "5_stewart_1_1_b": "val",
    "5_stewart_1_2_2": "train",
    "5_stewart_1_3_3": "train",
    "5_stewart_1_4_4": None,
    "29_hanieh_1_0_0": "train",
    "29_hanieh_1_4_4": "train",
    "my_recording": None,
}


@pytest.mark.parametrize(("stem", "expected"), sorted(SPLITS.items()))
def test_beat_split_rule(stem, expected):
    assert beat_split(stem) == expected


def test_split_takes_falls_back_to_10_1_1_per_speaker():
    others = [f"lab_take_{k:02d}" for k in range(24)]
    stems = ["2_scott_0_9_9", "2_scott_0_57_57", "2_scott_0_1_1", "5_stewart_0_17_17", *others]
    split = split_takes(reversed(stems))
    assert split == split_takes(stems)  # deterministic, order-independent
    assert split.rule["2_scott_0_57_57"] == "beat" and "2_scott_0_57_57" in split.val
    assert split.rule["lab_take_00"] == "ratio"
    lab = [s for s in split.train + split.val + split.test if s.startswith("lab")]
    assert len(lab) == 24
    assert sum(s in split.val for s in others) == 2 and sum(s in split.test for s in others) == 2
    # A lone unassigned take of its speaker goes to train.
    assert "5_stewart_0_17_17" in split.train
    # Nothing for val: one training take is borrowed so that model selection has held-out data.
    borrowed = split_takes(["2_scott_0_9_9", "2_scott_0_10_10", "2_scott_0_1_1"])
    assert borrowed.val == ["2_scott_0_9_9"] and borrowed.rule["2_scott_0_9_9"] == "borrowed"
    assert borrowed.train == ["2_scott_0_10_10"] and borrowed.test == ["2_scott_0_1_1"]


def test_speaker_ids():
    speakers = SpeakerMap.for_stems(["2_scott_0_1_1", "30_katya_0_9_9"])
    assert speakers.size == 30 and speakers.unknown is None
    assert speakers.id("2_scott_0_1_1") == 1 and speakers.id("30_katya_0_9_9") == 29
    shared = SpeakerMap.for_stems(["2_scott_0_1_1", "take_one", "take_two"])
    assert shared.size == 31 and shared.id("take_one") == shared.id("take_two") == 30


def test_word_vectors_from_a_fasttext_file(tmp_path):
    vocabulary = Vocabulary(["<pad>", "<sos>", "<eos>", "<unk>", "family", "guitar"])
    path = tmp_path / "tiny.vec"
    path.write_text("3 4\nfamily 1 2 3 4\nGuitar 0.5 0.5 0.5 0.5\nother 9 9 9 9\n")
    table, found = load_word_vectors(path, vocabulary, 4)
    assert found == 2 and table.shape == (6, 4)
    np.testing.assert_array_equal(table[4], [1, 2, 3, 4])
    np.testing.assert_array_equal(table[5], [0.5] * 4)
    assert np.abs(table[:4]).max() < 3  # random N(0, 1/sqrt(4)) for the special tokens
    with pytest.raises(ValueError, match="4 dims, the model 300"):
        load_word_vectors(path, vocabulary, 300)


def test_config_data_and_package_do_not_import_torch():
    code = (
        "import sys, core_model.camn, core_model.camn.data, core_model.camn.takes, "
        "core_model.camn.splits, core_model.camn.vocabulary, core_model.normalisation, "
        "core_model.camn.windows, core_model.camn.config, core_model.camn.plot, "
        "core_model.camn.__main__; "
        "assert 'torch' not in sys.modules, 'torch was imported'; "
        "print(core_model.camn.get_config('tiny').name)"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=60
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "tiny"


def test_small_beat_folders_borrow_a_test_take_too():
    # The demo's four takes: BEAT's rule puts three in train and one in val, none in test.
    stems = ["2_scott_0_69_69", "4_lawrence_0_42_42", "6_carla_0_83_83", "8_catherine_1_12_12"]
    split = split_takes(stems)
    assert split.val == ["8_catherine_1_12_12"]
    assert len(split.test) == 1 and split.rule[split.test[0]] == "borrowed"
    assert len(split.train) == 2 and not set(split.train) & set(split.test)
