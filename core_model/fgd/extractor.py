"""FGD features from a trained AE folder (torch): 300-D encoder outputs of 34-frame windows."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from numpy.typing import ArrayLike

from core_model.fgd.data import ChannelLayout, motion_frames, windows
from core_model.fgd.model import MotionAutoencoder
from core_model.fgd.train import CHECKPOINT, MANIFEST, NORMALISATION
from core_model.formats import BvhMotion
from core_model.normalisation import Normalisation

_BATCH = 1024


class FeatureExtractor:
    """Loads an AE folder written by ``python -m core_model.fgd train`` and encodes motion."""

    def __init__(self, ae_dir: str | Path, *, device: str = "cpu") -> None:
        folder = Path(ae_dir)
        for name in (CHECKPOINT, NORMALISATION, MANIFEST):
            if not (folder / name).is_file():
                raise FileNotFoundError(f"{folder}: not an AE folder (missing {name})")
        manifest = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
        self.layout = ChannelLayout.from_json(manifest["layout"])
        self.window = int(manifest["window"])
        self.stride = int(manifest["stride"])
        self.fps = float(manifest["fps"])
        self.normalisation = Normalisation.load(folder / NORMALISATION)
        checkpoint = torch.load(folder / CHECKPOINT, map_location=device, weights_only=True)
        self.model = MotionAutoencoder(**checkpoint["config"])
        self.model.load_state_dict(checkpoint["state_dict"])
        self.model.to(device).eval()
        self.device = device
        self.feature_dim = self.model.feature_dim
        self.dims = self.model.dims

    def features(
        self, data: ArrayLike | Sequence[ArrayLike], *, stride: int | None = None
    ) -> np.ndarray:
        """Return (N, 300) float64 features of raw (degree) windows or whole sequences.

        ``data`` is an (N, window, D) array of windows, one (T, D) sequence or a list of
        sequences; sequences are cut into windows with ``stride`` (default: the training one).
        """
        batch = self._windows(data, self.stride if stride is None else stride)
        if batch.shape[0] == 0:
            return np.zeros((0, self.feature_dim))
        normalised = torch.from_numpy(self.normalisation.apply(batch))
        outputs = []
        with torch.no_grad():
            for start in range(0, normalised.shape[0], _BATCH):
                chunk = normalised[start : start + _BATCH].to(self.device)
                outputs.append(self.model.encode(chunk).cpu().numpy())
        return np.concatenate(outputs).astype(np.float64)

    def motion_features(self, motion: BvhMotion, *, stride: int | None = None) -> np.ndarray:
        """Return the (N, 300) features of a BVH motion's windows at the AE's fps and layout."""
        return self.features(motion_frames(motion, self.layout), stride=stride)

    def _windows(self, data: ArrayLike | Sequence[ArrayLike], stride: int) -> np.ndarray:
        if stride < 1:
            raise ValueError(f"stride must be >= 1, got {stride}")
        sequences: Sequence[ArrayLike]
        if isinstance(data, list | tuple):
            sequences = data
        else:
            array = np.asarray(data, dtype=np.float64)
            if array.ndim == 3:
                if array.shape[1:] != (self.window, self.dims):
                    raise ValueError(
                        f"windows have shape {array.shape}; expected (N, {self.window}, {self.dims})"
                    )
                return self._finite(array)
            sequences = [array]
        parts = []
        for k, item in enumerate(sequences):
            array = np.asarray(item, dtype=np.float64)
            if array.ndim != 2 or array.shape[1] != self.dims:
                raise ValueError(f"sequence {k} has shape {array.shape}; expected (T, {self.dims})")
            parts.append(windows(array, self.window, stride))
        return (
            self._finite(np.concatenate(parts)) if parts else np.zeros((0, self.window, self.dims))
        )

    @staticmethod
    def _finite(batch: np.ndarray) -> np.ndarray:
        if not np.isfinite(batch).all():
            raise ValueError("motion windows contain NaN or infinite values")
        return batch
