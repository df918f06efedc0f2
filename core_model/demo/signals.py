"""Smooth random signals shared by the motion, the speech and the face: noise and pulse trains."""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d


def _smooth_noise(rng: np.random.Generator, shape: tuple[int, ...], sigma: float) -> np.ndarray:
    """Gaussian-smoothed white noise along axis 0 (sigma in samples) with unit standard deviation."""
    # Smoothing a coarse grid and interpolating is much cheaper than a wide kernel on every sample.
    step = max(1, int(sigma // 4))
    coarse_sigma = sigma / step
    coarse = rng.standard_normal((shape[0] // step + 2, *shape[1:]))
    # Filtered white noise has s.d. 1/sqrt(2*sqrt(pi)*sigma); scale it back to 1.
    coarse = gaussian_filter1d(coarse, coarse_sigma, axis=0, mode="wrap")
    coarse *= np.sqrt(2 * np.sqrt(np.pi) * coarse_sigma)
    position = np.arange(shape[0]) / step
    left = position.astype(np.int64)
    weight = (position - left).reshape(-1, *([1] * (len(shape) - 1)))
    return coarse[left] * (1.0 - weight) + coarse[left + 1] * weight


def _pulse_train(
    times: np.ndarray, amps: np.ndarray, n: int, fps: float, sigma: float
) -> np.ndarray:
    """Gaussian bumps of peak ``amps`` at ``times`` on an n-frame grid."""
    impulses = np.zeros(n)
    frames = np.clip(np.round(times * fps).astype(np.int64), 0, n - 1)
    np.add.at(impulses, frames, amps)
    return gaussian_filter1d(impulses, sigma, mode="constant") * np.sqrt(2 * np.pi) * sigma
