"""Run-level aggregation of the test takes' metrics, checked against plain loops over frames."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from core_model.camn.evaluation import aggregate_takes
from core_model.formats import read_bvh, read_wav
from core_model.metrics.motion import srgr_inputs
from core_model.metrics.service import take_metrics

J = 47
THRESHOLD = 4.0


def _hits_per_frame(pred: np.ndarray, target: np.ndarray) -> list[int]:
    """Joints per frame whose Euler angles are within 4° in L1, one frame and joint at a time."""
    counts = []
    for t in range(pred.shape[0]):
        hits = 0
        for j in range(pred.shape[1]):
            distance = sum(abs(float(pred[t, j, k]) - float(target[t, j, k])) for k in range(3))
            hits += distance < THRESHOLD
        counts.append(hits)
    return counts


def _take(rng, frames: int, *, labelled: bool = True, beat=None) -> tuple[dict, dict]:
    """Return (the per-take record a run stores, the raw arrays) for a random take."""
    target = rng.normal(0, 20, (frames, J, 3))
    pred = target + rng.normal(0, 2.5, (frames, J, 3))
    scores = rng.uniform(0, 1, frames) * (rng.uniform(0, 1, frames) < 0.4)
    hits = _hits_per_frame(pred, target)
    record = {
        "frames": frames,
        "pck": sum(hits) / (frames * J),
        "l1_diversity": float(rng.uniform(10, 100)),
        "beat_align": beat,
        "semantic_labels": labelled,
    }
    if labelled:
        hit_sum = sum(h / J * s for h, s in zip(hits, scores, strict=True))
        record.update(
            srgr=hit_sum / frames / 0.165,
            srgr_mean=hit_sum / scores.sum() if scores.sum() > 0 else None,
            semantic_sum=float(scores.sum()),
            semantic_hit_sum=hit_sum,
        )
    else:
        record.update(srgr=None, srgr_mean=None, semantic_sum=None, semantic_hit_sum=None)
    return record, {"hits": hits, "scores": scores, "labelled": labelled}


def test_run_metrics_follow_each_metrics_definition_over_unequal_takes():
    rng = np.random.default_rng(3)
    specs = [(40, True, 0.9), (7, True, 0.2), (25, False, 0.5), (13, True, None)]
    takes, raw = {}, {}
    for k, (frames, labelled, beat) in enumerate(specs):
        takes[f"t{k}"], raw[f"t{k}"] = _take(rng, frames, labelled=labelled, beat=beat)
    summary = aggregate_takes(takes)

    # srgr_mean pools every labelled frame: sum of hit share x score over the sum of scores.
    numerator = denominator = 0.0
    for arrays in raw.values():
        if arrays["labelled"]:
            for hits, score in zip(arrays["hits"], arrays["scores"], strict=True):
                numerator += hits / J * score
                denominator += score
    assert summary["srgr_mean"] == pytest.approx(numerator / denominator, rel=1e-12)
    # ... which is not the mean of the takes' own srgr_mean (the old, wrong aggregation).
    per_take = [t["srgr_mean"] for t in takes.values() if t["srgr_mean"] is not None]
    assert abs(summary["srgr_mean"] - np.mean(per_take)) > 1e-3

    # srgr (÷ 0.165) is the reference's frame-weighted mean of the labelled takes' rates.
    hit_sum = frames_sum = 0.0
    for arrays in raw.values():
        if arrays["labelled"]:
            hit_sum += sum(h / J * s for h, s in zip(arrays["hits"], arrays["scores"], strict=True))
            frames_sum += len(arrays["hits"])
    assert summary["srgr"] == pytest.approx(hit_sum / frames_sum / 0.165, rel=1e-12)

    # PCK pools every frame of every take, labelled or not.
    all_hits = [h for arrays in raw.values() for h in arrays["hits"]]
    assert summary["pck"] == pytest.approx(sum(all_hits) / (len(all_hits) * J), rel=1e-12)

    # BeatAlign: one vote per take that has a value (the reference's unweighted mean).
    assert summary["beat_align"] == pytest.approx((0.9 + 0.2 + 0.5) / 3, rel=1e-12)
    # L1 diversity: weighted by frames.
    weighted = sum(t["l1_diversity"] * t["frames"] for t in takes.values())
    assert summary["l1_diversity"] == pytest.approx(weighted / 85, rel=1e-12)

    assert summary["counted"] == {
        "srgr": 3,
        "pck": 4,
        "l1_diversity": 4,
        "beat_align": 3,
        "srgr_mean": 3,
    }
    assert summary["skipped"] == [
        {"take": "t2", "metrics": ["srgr", "srgr_mean"], "reason": summary["skipped"][0]["reason"]},
        {"take": "t3", "metrics": ["beat_align"], "reason": summary["skipped"][1]["reason"]},
    ]
    assert "semantic labels" in summary["skipped"][0]["reason"]
    assert "beat" in summary["skipped"][1]["reason"]


def test_takes_whose_scores_are_all_zero_add_nothing_to_pooled_srgr_but_count_frames():
    rng = np.random.default_rng(5)
    labelled, _ = _take(rng, 20, beat=0.5)
    silent, _ = _take(rng, 30, beat=0.5)
    silent.update(semantic_sum=0.0, semantic_hit_sum=0.0, srgr=0.0, srgr_mean=None)
    summary = aggregate_takes({"a": labelled, "b": silent})
    assert summary["srgr_mean"] == pytest.approx(labelled["srgr_mean"], rel=1e-12)
    # The reference's constant counts every frame, scored 0 or not.
    assert summary["srgr"] == pytest.approx(labelled["srgr"] * 20 / 50, rel=1e-12)
    assert summary["counted"]["srgr_mean"] == 2 and summary["skipped"] == []


def test_a_takes_semantic_sums_let_a_run_pool_srgr_over_its_frames(demo_source):
    stem = sorted(p.stem for p in demo_source.glob("*.bvh"))[0]
    target = read_bvh(demo_source / f"{stem}.bvh")
    rng = np.random.default_rng(11)
    noisy = target.frames + rng.normal(0, 1.5, target.frames.shape)
    generated = dataclasses.replace(target, frames=noisy)
    audio = read_wav(demo_source / f"{stem}.wav")
    n_frames = round(target.duration * 15)
    semantic = rng.uniform(0, 1, n_frames) * (rng.uniform(0, 1, n_frames) < 0.5)

    metrics = take_metrics(generated, target, audio.samples, audio.sample_rate, semantic)

    pred, truth = srgr_inputs(generated, target)
    n = metrics["frames"]
    hits = _hits_per_frame(pred[:n], truth[:n])
    expected_hit_sum = sum(h / J * s for h, s in zip(hits, semantic[:n], strict=True))
    assert metrics["semantic_sum"] == pytest.approx(float(semantic[:n].sum()), rel=1e-12)
    assert metrics["semantic_hit_sum"] == pytest.approx(expected_hit_sum, rel=1e-9)
    assert metrics["semantic_hit_sum"] / metrics["semantic_sum"] == pytest.approx(
        metrics["srgr_mean"], rel=1e-9
    )
