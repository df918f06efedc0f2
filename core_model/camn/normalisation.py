"""CaMN's pose normalisation: the training frames' per-dim mean and std."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from core_model.camn.takes import TakeArrays

_MIN_STD = 1e-6


@dataclass
class Normalisation:
    """Per-dim pose mean and std of the training frames (constant dims get std 1)."""

    mean: np.ndarray
    std: np.ndarray

    @classmethod
    def fit(cls, takes: Sequence[TakeArrays]) -> Normalisation:
        """Return the statistics of every frame of ``takes``."""
        if not takes:
            raise ValueError("no training takes to compute normalisation statistics from")
        frames = np.concatenate([t.pose for t in takes]).astype(np.float64)
        std = frames.std(axis=0)
        return cls(frames.mean(axis=0), np.where(std < _MIN_STD, 1.0, std))

    def apply(self, pose: np.ndarray) -> np.ndarray:
        """Return (..., 141) degrees normalised, float32."""
        return ((pose - self.mean) / self.std).astype(np.float32)

    def invert(self, pose: np.ndarray) -> np.ndarray:
        """Return (..., 141) normalised poses in degrees, float64."""
        return np.asarray(pose, dtype=np.float64) * self.std + self.mean
