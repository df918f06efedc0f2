"""Synthetic Likert studies (tests, benchmarks, demos)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np


def synthetic_study(
    *,
    n_methods: int = 6,
    clips_per_method: int = 40,
    n_participants: int = 100,
    clips_per_participant: int = 15,
    questions: Sequence[str] = ("human_likeness", "appropriateness"),
    points: int = 5,
    quality_spread: float = 1.0,
    clip_sd: float = 0.5,
    rater_sd: float = 0.4,
    noise_sd: float = 0.8,
    srgr_noise: float = 0.3,
    attention_failures: int = 0,
    seed: int = 0,
) -> tuple[dict[str, list[Any]], dict[str, list[Any]], dict[str, list[Any]]]:
    """Return (ratings, stimulus_metrics, attention) of a simulated Likert study."""
    rng = np.random.default_rng(seed)
    quality = np.linspace(-quality_spread, quality_spread, n_methods)
    clip_method = np.repeat(np.arange(n_methods), clips_per_method)
    latent = quality[clip_method] + clip_sd * rng.standard_normal(clip_method.size)
    stimuli = [f"m{m}-c{c}" for m in range(n_methods) for c in range(clips_per_method)]
    bias = rater_sd * rng.standard_normal(n_participants)
    ratings: dict[str, list[Any]] = {
        k: [] for k in ("participant", "stimulus", "method", "question", "value")
    }
    centre = (points + 1) / 2
    for p in range(n_participants):
        order = rng.permutation(np.resize(rng.permutation(n_methods), clips_per_participant))
        picks = [m * clips_per_method + rng.integers(clips_per_method) for m in order]
        for q_index, question in enumerate(questions):
            noise = noise_sd * rng.standard_normal(len(picks))
            raw = centre + latent[picks] * (1.0 - 0.2 * q_index) + bias[p] + noise
            values = np.clip(np.rint(raw), 1, points).astype(int)
            ratings["participant"] += [f"P{p:03d}"] * len(picks)
            ratings["stimulus"] += [stimuli[s] for s in picks]
            ratings["method"] += [f"method{clip_method[s]}" for s in picks]
            ratings["question"] += [question] * len(picks)
            ratings["value"] += values.tolist()
    metrics = {
        "stimulus": stimuli,
        "srgr": (0.5 + 0.1 * latent + 0.1 * srgr_noise * rng.standard_normal(latent.size)).tolist(),
        "l1div": rng.uniform(5.0, 12.0, latent.size).tolist(),
    }
    attention: dict[str, list[Any]] = {"participant": [], "passed": []}
    failing = set(
        rng.choice(
            n_participants, size=min(attention_failures, n_participants), replace=False
        ).tolist()
    )
    for p in range(n_participants):
        fails = 2 if p in failing else int(rng.random() < 0.1)
        attention["participant"] += [f"P{p:03d}"] * 4
        attention["passed"] += [i >= fails for i in range(4)]
    return ratings, metrics, attention
