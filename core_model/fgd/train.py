"""Train the FGD motion autoencoder on a folder of BVH takes and save it to an AE folder.

An AE folder holds ``autoencoder.pt`` (weights and model config), ``normalisation.npz`` (the
training frames' per-dim mean and std) and ``autoencoder.json`` (channel layout, window, fps
and the training summary). The loss is the reference's: L1 on the normalised window plus 0.1 x
MSE on its frame-to-frame differences.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import torch
from torch.nn import functional

from core_model.fgd.data import (
    DEFAULT_STATIC_FILTER,
    FEATURE_DIM,
    STRIDE,
    WINDOW,
    ChannelLayout,
    load_takes,
    static_window_mask,
    windows,
    write_json,
)
from core_model.fgd.model import MotionAutoencoder
from core_model.metrics.motion import TRAIN_FPS
from core_model.normalisation import Normalisation

CHECKPOINT = "autoencoder.pt"
NORMALISATION = "normalisation.npz"
MANIFEST = "autoencoder.json"
VELOCITY_WEIGHT = 0.1


def train_autoencoder(
    data_dir: str | Path,
    out_dir: str | Path,
    *,
    epochs: int = 50,
    batch_size: int = 256,
    learning_rate: float = 1e-3,
    width: int = 128,
    seed: int = 2021,
    static_filter: str = DEFAULT_STATIC_FILTER,
    log: Callable[[str], None] = print,
) -> dict[str, object]:
    """Train on every BVH take under ``data_dir``, write the AE folder and return its summary.

    ``static_filter`` picks the training windows dropped as static (``frozen``, ``reference``
    or ``none``; see :func:`core_model.fgd.data.static_window_mask`).
    """
    if epochs < 1:
        raise ValueError(f"epochs must be >= 1, got {epochs}")
    started = time.perf_counter()
    takes, layout, names = load_takes(data_dir)
    normalisation, data, dropped = training_windows(takes, static_filter=static_filter)
    if data.shape[0] == 0:
        raise ValueError(
            f"{data_dir}: no moving {WINDOW}-frame windows at {TRAIN_FPS} fps "
            f"(takes need at least {WINDOW / TRAIN_FPS:.2f} s of motion)"
        )
    log(
        f"{len(takes)} takes, {data.shape[0]} windows of {WINDOW} x {layout.dims} ({layout.kind}); "
        f"{dropped} static windows dropped ({static_filter} filter)"
    )
    return autoencoder_fit_and_save(
        data,
        normalisation,
        layout,
        out_dir,
        take_names=names,
        epochs=epochs,
        batch_size=batch_size,
        learning_rate=learning_rate,
        width=width,
        seed=seed,
        started=started,
        on_epoch=lambda epoch, loss: log(f"epoch {epoch}/{epochs}: loss {loss:.4f}"),
        notes={"static_filter": static_filter, "dropped_static_windows": dropped},
    )


def training_windows(
    poses: Sequence[np.ndarray], *, static_filter: str = DEFAULT_STATIC_FILTER
) -> tuple[Normalisation, np.ndarray, int]:
    """Return the poses' statistics, their kept 34-frame windows (normalised) and the drop count.

    The ``reference`` filter compares each window with the mean pose of these training frames
    (the reference uses its whole dataset's, validation and test included).
    """
    normalisation = Normalisation.fit(poses)
    kept = []
    dropped = 0
    # Take by take, so that only one take's windows are ever in float64.
    for pose in poses:
        raw = windows(pose, WINDOW, STRIDE)
        static = static_window_mask(raw, rule=static_filter, mean_pose=normalisation.mean)
        dropped += int(static.sum())
        kept.append(normalisation.apply(raw[~static]))
    return normalisation, np.concatenate(kept), dropped


def autoencoder_fit_and_save(
    data: np.ndarray,
    normalisation: Normalisation,
    layout: ChannelLayout,
    out_dir: str | Path,
    *,
    take_names: Sequence[str],
    epochs: int,
    batch_size: int,
    learning_rate: float,
    width: int,
    seed: int,
    started: float,
    device: str | torch.device = "cpu",
    on_epoch: Callable[[int, float], None] | None = None,
    notes: dict[str, object] | None = None,
) -> dict[str, object]:
    """Train the AE on normalised windows, write the AE folder and return its manifest."""
    torch.manual_seed(seed)
    generator = torch.Generator().manual_seed(seed)
    model = MotionAutoencoder(layout.dims, window=WINDOW, feature_dim=FEATURE_DIM, width=width)
    model.to(device).train()
    optimiser = torch.optim.Adam(model.parameters(), lr=learning_rate)
    tensor = torch.from_numpy(data)
    losses = []
    for epoch in range(epochs):
        order = torch.randperm(tensor.shape[0], generator=generator)
        total = 0.0
        for start in range(0, tensor.shape[0], batch_size):
            batch = tensor[order[start : start + batch_size]].to(device)
            reconstruction, _ = model(batch)
            loss = reconstruction_loss(reconstruction, batch)
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            total += loss.item() * batch.shape[0]
        losses.append(total / tensor.shape[0])
        if on_epoch is not None:
            on_epoch(epoch + 1, losses[-1])

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    model.cpu()
    torch.save({"config": model.config(), "state_dict": model.state_dict()}, out / CHECKPOINT)
    normalisation.save(out / NORMALISATION)
    summary: dict[str, object] = {
        "format": 1,
        "layout": layout.to_json(),
        "fps": TRAIN_FPS,
        "window": WINDOW,
        "stride": STRIDE,
        "feature_dim": FEATURE_DIM,
        "model": model.config(),
        "training": {
            "takes": list(take_names),
            "windows": int(data.shape[0]),
            "epochs": epochs,
            "batch_size": batch_size,
            "learning_rate": learning_rate,
            "seed": seed,
            "loss": losses,
            "seconds": round(time.perf_counter() - started, 2),
            **(notes or {}),
        },
    }
    write_json(out / MANIFEST, summary)
    return summary


def reconstruction_loss(reconstruction: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Return L1 on the windows plus 0.1 x MSE on their frame differences (the reference's)."""
    velocity = functional.mse_loss(
        reconstruction[:, 1:] - reconstruction[:, :-1], target[:, 1:] - target[:, :-1]
    )
    return functional.l1_loss(reconstruction, target) + VELOCITY_WEIGHT * velocity
