"""Per-dim mean and std of training frames, shared by CaMN's poses and the FGD autoencoder's."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

# A dim whose training frames hardly vary (a locked joint) is divided by 1, not by ~0.
_MIN_STD = 1e-6


@dataclass(frozen=True)
class Normalisation:
    """Per-dim mean and std of the training frames (constant dims get std 1)."""

    mean: np.ndarray
    std: np.ndarray

    @classmethod
    def fit(cls, frames: Sequence[np.ndarray]) -> Normalisation:
        """Return the statistics of every frame of the (T, D) arrays ``frames``."""
        if not len(frames):
            raise ValueError("no training frames to compute normalisation statistics from")
        stacked = np.concatenate([np.asarray(f, dtype=np.float64) for f in frames])
        std = stacked.std(axis=0)
        return cls(mean=stacked.mean(axis=0), std=np.where(std < _MIN_STD, 1.0, std))

    def apply(self, x: np.ndarray) -> np.ndarray:
        """Return ``x`` (..., D) normalised, as float32."""
        return ((x - self.mean) / self.std).astype(np.float32)

    def invert(self, x: np.ndarray) -> np.ndarray:
        """Return normalised ``x`` (..., D) in the original units, as float64."""
        return np.asarray(x, dtype=np.float64) * self.std + self.mean

    def save(self, path: Path) -> None:
        """Write the statistics to ``path`` (.npz)."""
        np.savez(path, mean=self.mean, std=self.std)

    @classmethod
    def load(cls, path: Path) -> Normalisation:
        """Return the statistics written by :meth:`save`."""
        with np.load(path) as data:
            return cls(mean=data["mean"], std=data["std"])
