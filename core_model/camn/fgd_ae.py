"""The FGD autoencoder a run trains for itself (torch) when no ``--fgd AE_DIR`` is given.

Same model, loss and AE-folder format as ``python -m core_model.fgd train`` (so
``core_model.fgd.FeatureExtractor`` loads it), but trained on the run's training split from the
cached 15 fps poses rather than on every BVH under a folder, so val and test takes stay unseen
and no BVH is parsed again. Its windows go through the run's static-window filter.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import torch

from core_model.camn.takes import TakeArrays
from core_model.fgd.data import ChannelLayout
from core_model.fgd.train import autoencoder_fit_and_save, training_windows
from core_model.skeleton import BEAT_TRAIN_JOINTS


def layout_of(take: TakeArrays) -> ChannelLayout:
    """Return the FGD channel layout of a take's 141 dims (BEAT joints, file channel order)."""
    return ChannelLayout(
        kind="beat141",
        joints=tuple(BEAT_TRAIN_JOINTS),
        channels=tuple(tuple(c) for c in take.rotation_channels),
    )


def train_run_autoencoder(
    takes: Sequence[TakeArrays],
    out_dir: str | Path,
    *,
    width: int,
    epochs: int,
    batch_size: int,
    learning_rate: float,
    seed: int,
    static_filter: str,
    device: str | torch.device = "cpu",
    log: Callable[[str], None] = print,
) -> Path:
    """Train the FGD AE on the takes' non-static 34-frame windows and return the AE folder."""
    started = time.perf_counter()
    poses = [np.asarray(t.pose, dtype=np.float32) for t in takes]
    normalisation, data, dropped = training_windows(poses, static_filter=static_filter)
    if data.shape[0] < 2:
        raise ValueError(f"only {data.shape[0]} moving training windows: too few for an FGD AE")
    autoencoder_fit_and_save(
        data,
        normalisation,
        layout_of(takes[0]),
        out_dir,
        take_names=[t.stem for t in takes],
        epochs=epochs,
        batch_size=batch_size,
        learning_rate=learning_rate,
        width=width,
        seed=seed,
        started=started,
        device=device,
        notes={
            "trained_by": "core_model.camn (training split only)",
            "static_filter": static_filter,
            "dropped_static_windows": dropped,
        },
    )
    out = Path(out_dir)
    log(
        f"FGD autoencoder: {data.shape[0]} windows ({dropped} static dropped, {static_filter} "
        f"filter), {epochs} epochs -> {out}"
    )
    return out
