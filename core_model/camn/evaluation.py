"""Test-split metrics of a trained run: every test take generated and scored, then each metric
aggregated over the takes as its own definition does (no Django here)."""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from core_model.formats import audio_resample, audio_to_mono, read_bvh, read_wav
from core_model.metrics.srgr import BEAT_NORMALIZER

# How a checkpoint was chosen (train.py's selection names, and "last" for the newest epoch).
RULE_LABELS = {
    "val_fgd": "lowest validation FGD",
    "val_loss": "lowest validation loss",
    "train_loss": "lowest training loss",
    "last": "last epoch",
}
# A take's metrics that need its semantic labels; a take without labels has None for them.
SEMANTIC_KEYS = ("srgr", "srgr_mean", "srgr_raw", "semantic_sum", "semantic_hit_sum")
# Per-take values averaged weighted by frames, pooled over frames, or one vote per take.
FRAME_WEIGHTED = ("srgr", "pck", "l1_diversity", "l1_diversity_target")
PER_SEQUENCE = (
    "beat_align",
    "beat_align_target",
    "beat_align_over_audio",
    "beat_align_beat2022",
)


@dataclass(frozen=True)
class MetricDefinition:
    """What a run-level number is: its name, which way is better, meaning and aggregation."""

    key: str
    name: str
    better: str  # "lower", "higher" or "closer to the ground truth's"
    meaning: str
    aggregation: str
    ground_truth_key: str | None = None

    @property
    def arrow(self) -> str:
        """Return ↓, ↑ or ≈ for the direction in which the metric is better."""
        return {"lower": "↓", "higher": "↑"}.get(self.better, "≈")


METRICS: tuple[MetricDefinition, ...] = (
    MetricDefinition(
        "fgd",
        "FGD",
        "lower",
        "Fréchet distance between the generated and the ground-truth windows' features "
        "(the run's own FGD autoencoder; compares runs scored with the same autoencoder only)",
        "one distribution: the 34-frame windows of every test take pooled",
    ),
    MetricDefinition(
        "srgr",
        "SRGR (÷ 0.165)",
        "higher",
        "share of joints within 4° (L1 over the Euler angles) weighted by each frame's fused "
        "semantic score and divided by the BEAT code's constant 0.165, as in the paper's table",
        "mean over the labelled test takes weighted by frames (the BEAT code's rule)",
    ),
    MetricDefinition(
        "srgr_mean",
        "SRGR (÷ mean semantic score)",
        "higher",
        "the same weighted hits divided by the frames' mean semantic score: a perfect "
        "prediction scores 1",
        "pooled over every labelled test frame: Σ hit share × score / Σ score",
    ),
    MetricDefinition(
        "pck",
        "PCK",
        "higher",
        "share of (frame, joint) pairs within 4° of the ground truth",
        "pooled over every test frame (the mean over takes weighted by frames)",
    ),
    MetricDefinition(
        "beat_align",
        "BeatAlign",
        "higher",
        "how close the wrists' motion beats fall to the speech's audio beats (σ = 0.3 s)",
        "unweighted mean over the test takes (the BEAT code's rule)",
        "beat_align_target",
    ),
    MetricDefinition(
        "beat_align_over_audio",
        "BeatAlign over audio beats",
        "higher",
        "BeatAlign averaged over the audio beats instead of the motion beats",
        "unweighted mean over the test takes",
    ),
    MetricDefinition(
        "beat_align_beat2022",
        "BeatAlign (BEAT 2022 code)",
        "higher",
        "BeatAlign as the BEAT reference code computes it, its quirks included, to compare "
        "with the paper's table (needs takes longer than 10 s)",
        "unweighted mean over the test takes (the BEAT code's rule)",
    ),
    MetricDefinition(
        "l1_diversity",
        "L1 diversity",
        "closer to the ground truth's",
        "mean L1 distance (degrees, summed over the 141 Euler angles) of a frame to its "
        "take's mean pose: how much the motion varies",
        "mean over the test takes weighted by frames",
        "l1_diversity_target",
    ),
)
METRIC_KEYS = tuple(m.key for m in METRICS)

_UNDEFINED = {
    "beat_align": "no beat to average over in the take",
    "beat_align_target": "no beat to average over in the take",
    "beat_align_over_audio": "no audio beat in the take",
    "beat_align_beat2022": "no audio beat in the BEAT code's window (10 s to 500 s of the take)",
}


def rule_label(rule: str | None) -> str:
    """Return the selection rule in words ("lowest validation FGD")."""
    return RULE_LABELS.get(rule or "", rule or "unknown rule")


def aggregate_takes(per_take: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
    """Return each metric over the takes by its definition, the takes counted per metric and
    the takes skipped for a metric (with why).

    Frame-weighted: Σ value × frames / Σ frames; srgr_mean: Σ semantic_hit_sum / Σ semantic_sum
    over the labelled takes; BeatAlign: the plain mean of the takes' values. FGD is not here:
    it pools the takes' windows (run_test_metrics).
    """
    present = {key for metrics in per_take.values() for key in metrics}
    summary: dict[str, Any] = {"counted": {}, "skipped": []}
    skipped: dict[tuple[str, str], list[str]] = {}
    for key in (*FRAME_WEIGHTED, *PER_SEQUENCE, "srgr_mean"):
        if key not in present:
            continue
        # srgr_mean pools every labelled frame: a take whose scores are all 0 adds nothing.
        needed = "semantic_sum" if key == "srgr_mean" else key
        used = {}
        for stem, metrics in per_take.items():
            if metrics.get(needed) is not None:
                used[stem] = metrics
            elif metrics.get("semantic_labels") is False and key in SEMANTIC_KEYS:
                reason = "no semantic labels in the run's snapshot"
                skipped.setdefault((stem, reason), []).append(key)
            elif key in _UNDEFINED:
                skipped.setdefault((stem, _UNDEFINED[key]), []).append(key)
        summary["counted"][key] = len(used)
        if key == "srgr_mean":
            weight = sum(m["semantic_sum"] for m in used.values())
            hits = sum(m["semantic_hit_sum"] for m in used.values())
            summary[key] = hits / weight if weight > 0 else None
        elif key in FRAME_WEIGHTED:
            frames = sum(m["frames"] for m in used.values())
            summary[key] = (
                sum(m[key] * m["frames"] for m in used.values()) / frames if frames else None
            )
        else:
            summary[key] = float(np.mean([m[key] for m in used.values()])) if used else None
    summary["skipped"] = [
        {"take": stem, "metrics": keys, "reason": reason}
        for (stem, reason), keys in sorted(skipped.items())
    ]
    return summary


def _evaluated(model_dir: Path, checkpoint: Path | None) -> tuple[Path, dict, dict]:
    """Return (checkpoint file, what was evaluated, the checkpoint's split)."""
    from core_model.camn.train import BEST, latest_checkpoint, load_checkpoint

    if checkpoint is None:
        checkpoint = model_dir / BEST if (model_dir / BEST).is_file() else None
        rule = None
    else:
        rule = "last"
    path = checkpoint or latest_checkpoint(model_dir)
    if path is None:
        raise ValueError(f"{model_dir}: no best.pt or checkpoint to evaluate")
    state = load_checkpoint(path)
    history_path = model_dir / "history.json"
    history = json.loads(history_path.read_text()) if history_path.is_file() else {}
    selection = state.get("selection") or {}
    if rule is None:
        rule = selection.get("metric") or "last"
    epochs = history.get("epochs") or []
    evaluated = {
        "checkpoint": path.name,
        "epoch": int(state["epoch"]),
        "epochs": len(epochs) or int(state["config"]["epochs"]),
        "rule": rule,
        "rule_label": rule_label(rule),
        "selection_value": selection.get("value") if rule != "last" else None,
        "selection_reason": history.get("selection_reason", "") if rule != "last" else "",
    }
    return path, evaluated, state.get("split") or {}


def run_test_metrics(
    *,
    model_dir: Path,
    data_dir: Path,
    checkpoint: Path | None = None,
    out_dir: Path | None = None,
) -> dict:
    """Return the run's test-split metrics at its selected checkpoint (or ``checkpoint``),
    per take and aggregated, with what was evaluated and the takes skipped for a metric.

    Every test take is generated (BVHs in ``out_dir``, default model_dir/test) and scored; a
    take without semantic labels still counts for FGD, PCK, BeatAlign and L1 diversity.
    """
    from core_model.camn.generate import generate_take
    from core_model.metrics.service import take_metrics

    model_dir, data_dir = Path(model_dir), Path(data_dir)
    out_dir = Path(out_dir) if out_dir is not None else model_dir / "test"
    path, evaluated, split = _evaluated(model_dir, checkpoint)
    extractor = None
    if (model_dir / "fgd_ae" / "autoencoder.pt").is_file():
        from core_model.fgd import FeatureExtractor

        extractor = FeatureExtractor(model_dir / "fgd_ae")
    per_take: dict[str, dict] = {}
    features: tuple[list, list] = ([], [])
    for stem in split.get("test") or []:
        out = out_dir / f"{stem}.bvh"
        generate_take(model_dir, stem, out, data_dir=data_dir, checkpoint=path)
        audio = audio_resample(audio_to_mono(read_wav(data_dir / f"{stem}.wav")), 16000)
        generated, target = read_bvh(out), read_bvh(data_dir / f"{stem}.bvh")
        semantic_path = data_dir / f"{stem}.sem.npy"
        labelled = semantic_path.is_file()
        # Unlabelled: zero scores keep take_metrics' length checks; its SRGR values are dropped.
        semantic = np.load(semantic_path) if labelled else np.zeros(generated.n_frames)
        metrics = take_metrics(generated, target, audio.samples, audio.sample_rate, semantic)
        if not labelled:
            metrics.update(dict.fromkeys(SEMANTIC_KEYS))
        metrics["semantic_labels"] = labelled
        per_take[stem] = metrics
        if extractor is not None:
            features[0].append(extractor.motion_features(generated))
            features[1].append(extractor.motion_features(target))
    summary: dict[str, Any] = {
        "evaluated": evaluated,
        "split_sizes": {part: len(split.get(part) or []) for part in ("train", "val", "test")},
        "takes": per_take,
        "test_takes": len(per_take),
        "frames": sum(m["frames"] for m in per_take.values()),
        "srgr_normalizer": BEAT_NORMALIZER,
        "fgd": None,
        "fgd_windows": sum(f.shape[0] for f in features[0]),
        "fgd_note": "" if extractor is not None else "no FGD autoencoder in the run folder",
    }
    summary.update(aggregate_takes(per_take))
    # FGD compares distributions, so it pools the windows of all test takes.
    if features[0] and summary["fgd_windows"] >= 2:
        from core_model.metrics import fgd

        summary["fgd"] = float(fgd(np.concatenate(features[0]), np.concatenate(features[1])))
    elif extractor is not None:
        summary["fgd_note"] = f"{summary['fgd_windows']} test window(s): FGD needs 2 or more"
    return summary
