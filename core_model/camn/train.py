"""Training CaMN (torch): data, optimisers, adversarial warm-up, checkpoints, resume, DDP.

A run folder holds::

    config.json  split.json  vocabulary.json   what the run trains on (also in every checkpoint)
    checkpoints/epoch_0001.pt ...              model, discriminator, both optimisers, epoch,
                                               config, normalisation, vocabulary, speakers, split
    best.pt                                    the best weights by the selection metric
    history.json  history.png | history.svg    losses and metrics per epoch
    fgd_ae/                                    the FGD autoencoder trained on the training split
    cache/                                     parsed takes (unless --cache-dir points elsewhere)

Under ``torchrun --nproc_per_node N`` each process trains on its DistributedSampler shard
(gloo on CPU, NCCL on CUDA); only rank 0 validates and writes files. ``batch_size`` is the
global batch, split over the processes.
"""

from __future__ import annotations

import json
import math
import os
import re
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.distributed as dist
from torch import nn
from torch.utils.data import DataLoader, Dataset, DistributedSampler

from core_model.camn.config import CamnConfig, get_config
from core_model.camn.data import CamnData
from core_model.camn.discriminator import ConvDiscriminator
from core_model.camn.losses import (
    discriminator_loss,
    generator_adversarial_loss,
    reconstruction_loss,
    validation_loss,
)
from core_model.camn.model import CaMN
from core_model.camn.plot import write_history_plot
from core_model.camn.splits import Split
from core_model.camn.vocabulary import SpeakerMap, Vocabulary, load_word_vectors
from core_model.camn.windows import WindowSet
from core_model.normalisation import Normalisation

RUN_FORMAT = "gesturelab-camn/1"
CHECKPOINTS = "checkpoints"
BEST = "best.pt"
HISTORY = "history.json"
_CHECKPOINT = re.compile(r"epoch_(\d+)\.pt$")

ProgressCallback = Callable[[dict[str, Any]], None]


# --- batches -------------------------------------------------------------------------------


class TorchWindows(Dataset):
    """A :class:`WindowSet` as a torch Dataset of dicts of tensors."""

    def __init__(self, windows: WindowSet) -> None:
        self.windows = windows

    def __len__(self) -> int:
        return len(self.windows)

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        return {k: torch.as_tensor(np.asarray(v)) for k, v in self.windows[i].items()}


def seed_input(pose: torch.Tensor, seed_frames: int) -> torch.Tensor:
    """Return the (B, T, 142) seed input: the first poses plus a flag column, zeros elsewhere."""
    seed = pose.new_zeros(pose.shape[0], pose.shape[1], pose.shape[2] + 1)
    seed[:, :seed_frames, :-1] = pose[:, :seed_frames]
    seed[:, :seed_frames, -1] = 1.0
    return seed


def model_inputs(batch: dict[str, torch.Tensor], device: torch.device) -> dict[str, torch.Tensor]:
    """Return the conditioning inputs of a batch (audio, facial, words, speaker, emotion)."""
    keys = ("audio", "facial", "words", "speaker", "emotion")
    return {k: batch[k].to(device, non_blocking=True) for k in keys}


def train_step(
    generator: nn.Module,
    discriminator: nn.Module,
    g_optimizer: torch.optim.Optimizer,
    d_optimizer: torch.optim.Optimizer,
    batch: dict[str, torch.Tensor],
    config: CamnConfig,
    *,
    adversarial: bool,
    device: torch.device,
) -> dict[str, float]:
    """Run one discriminator step (when adversarial) and one generator step; return losses.

    Generated and real windows go through the discriminator as separate batches (as the
    reference), so that its batch norm normalises the generated batch by that batch's own
    statistics in the discriminator step, exactly as in the generator step.
    """
    target = batch["pose"].to(device, non_blocking=True)
    sem = batch["sem"].to(device, non_blocking=True)
    output = generator(seed_input(target, config.seed_frames), **model_inputs(batch, device))
    losses: dict[str, float] = {}
    if adversarial:
        fake = discriminator(output.detach())
        real = discriminator(target)
        d_loss = discriminator_loss(real, fake)
        d_optimizer.zero_grad(set_to_none=True)
        d_loss.backward()
        d_optimizer.step()
        losses["d_loss"] = float(d_loss.detach())
    mode = config.semantic_weighting
    rec = reconstruction_loss(
        output, target, sem, mode=mode, rec_weight=config.rec_weight, beta=config.huber_beta
    )
    loss = rec
    if adversarial:
        adv = generator_adversarial_loss(
            discriminator(output), sem, mode=mode, adv_weight=config.adv_weight
        )
        loss = rec + adv
        losses["adv"] = float(adv.detach())
    g_optimizer.zero_grad(set_to_none=True)
    loss.backward()
    if config.grad_norm > 0:
        nn.utils.clip_grad_norm_(generator.parameters(), config.grad_norm)
    g_optimizer.step()
    losses["rec"] = float(rec.detach())
    losses["loss"] = float(loss.detach())
    return losses


@torch.no_grad()
def evaluate(
    generator: nn.Module,
    windows: WindowSet,
    config: CamnConfig,
    device: torch.device,
    *,
    extractor: Any = None,
    batch_size: int = 64,
) -> dict[str, float | None]:
    """Return the validation loss (unweighted Huber x rec_weight) and FGD of ``windows``."""
    was_training = generator.training
    generator.eval()
    total, count = 0.0, 0
    generated, truth = [], []
    loader = DataLoader(TorchWindows(windows), batch_size=batch_size, shuffle=False)
    for batch in loader:
        target = batch["pose"].to(device)
        output = generator(seed_input(target, config.seed_frames), **model_inputs(batch, device))
        loss = validation_loss(output, target, rec_weight=config.rec_weight, beta=config.huber_beta)
        total += float(loss) * target.shape[0]
        count += target.shape[0]
        if extractor is not None:
            generated.append(windows.normalisation.invert(output.cpu().numpy()))
            truth.append(windows.normalisation.invert(target.cpu().numpy()))
    generator.train(was_training)
    result: dict[str, float | None] = {"loss": total / count if count else None, "fgd": None}
    if extractor is not None and count >= 2:
        from core_model.metrics import fgd

        result["fgd"] = fgd(
            extractor.features(np.concatenate(truth)), extractor.features(np.concatenate(generated))
        )
    return result


# --- progress ------------------------------------------------------------------------------


class _LineProgress:
    """A one-line stderr progress display for when tqdm is not installed."""

    def __init__(self, total: int, desc: str, disable: bool) -> None:
        self.total, self.desc, self.disable, self.n = total, desc, disable, 0
        self.postfix = ""
        self.last = 0.0

    def update(self, n: int = 1) -> None:
        self.n += n
        now = time.monotonic()
        if not self.disable and (now - self.last > 0.5 or self.n == self.total):
            self.last = now
            sys.stderr.write(f"\r{self.desc} batch {self.n}/{self.total} {self.postfix}")
            sys.stderr.flush()

    def set_postfix_str(self, text: str) -> None:
        self.postfix = text

    def close(self) -> None:
        if not self.disable:
            sys.stderr.write("\n")


def _progress_bar(total: int, desc: str, disable: bool) -> Any:
    try:
        from tqdm import tqdm
    except ImportError:
        return _LineProgress(total, desc, disable)
    return tqdm(total=total, desc=desc, file=sys.stderr, leave=False, disable=disable)


def _eta(seconds: float) -> str:
    seconds = max(0, int(round(seconds)))
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


# --- distributed ---------------------------------------------------------------------------


@dataclass
class _Dist:
    rank: int
    world: int
    device: torch.device
    owns_group: bool

    @property
    def main(self) -> bool:
        return self.rank == 0

    def barrier(self) -> None:
        if self.world > 1:
            dist.barrier()

    @classmethod
    def setup(cls, device: str) -> _Dist:
        world = int(os.environ.get("WORLD_SIZE", "1"))
        rank = int(os.environ.get("RANK", "0"))
        local = int(os.environ.get("LOCAL_RANK", "0"))
        if device.startswith("cuda"):
            if not torch.cuda.is_available():
                raise ValueError("--device cuda was asked for but CUDA is not available")
            target = torch.device("cuda", local) if world > 1 else torch.device(device)
            if target.index is None:  # set_device needs an index: plain "cuda" is the current one
                target = torch.device("cuda", torch.cuda.current_device())
            torch.cuda.set_device(target)
        else:
            target = torch.device(device)
        owns = False
        if world > 1 and not dist.is_initialized():
            dist.init_process_group("nccl" if target.type == "cuda" else "gloo")
            owns = True
        return cls(rank, world, target, owns)

    def close(self) -> None:
        if self.owns_group and dist.is_initialized():
            dist.destroy_process_group()


# --- checkpoints ---------------------------------------------------------------------------


def latest_checkpoint(run_dir: str | Path) -> Path | None:
    """Return the newest ``checkpoints/epoch_NNNN.pt`` of a run, or None."""
    folder = Path(run_dir) / CHECKPOINTS
    found = [
        (int(m.group(1)), p) for p in folder.glob("epoch_*.pt") if (m := _CHECKPOINT.search(p.name))
    ]
    return max(found)[1] if found else None


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """Return a checkpoint or best-model file written by :func:`train` (tensors on the CPU)."""
    data = torch.load(path, map_location="cpu", weights_only=True)
    if not isinstance(data, dict) or data.get("format") != RUN_FORMAT:
        raise ValueError(f"{path}: not a CaMN checkpoint ({RUN_FORMAT})")
    return data


def run_metadata(data: dict[str, Any]) -> tuple[CamnConfig, Vocabulary, Normalisation, SpeakerMap]:
    """Return (config, vocabulary, normalisation, speakers) stored in a checkpoint."""
    stats = data["normalisation"]
    return (
        CamnConfig.from_dict(data["config"]),
        Vocabulary(list(data["vocabulary"])),
        Normalisation(stats["mean"].numpy(), stats["std"].numpy()),
        SpeakerMap(int(data["speakers"]["known"]), data["speakers"]["unknown"]),
    )


def _save(obj: dict[str, Any], path: Path) -> None:
    tmp = path.with_name(path.name + ".tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def _write_json(path: Path, data: Any) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    os.replace(tmp, path)


def _load_matching(model: nn.Module, state: dict[str, torch.Tensor]) -> list[str]:
    """Load the tensors of ``state`` that fit; grown embedding tables get their old rows."""
    own = model.state_dict()
    skipped = []
    for key, value in state.items():
        if key not in own:
            skipped.append(key)
        elif own[key].shape == value.shape:
            own[key] = value
        elif (
            own[key].ndim == 2
            and own[key].shape[1:] == value.shape[1:]
            and own[key].shape[0] > value.shape[0]
        ):
            own[key][: value.shape[0]] = value
        else:
            skipped.append(key)
    model.load_state_dict(own)
    return skipped


# --- the run -------------------------------------------------------------------------------


def train(
    config: CamnConfig | str,
    data_dir: str | Path,
    out_dir: str | Path,
    *,
    epochs: int | None = None,
    resume: bool = False,
    init: str | Path | None = None,
    device: str = "cpu",
    fgd_dir: str | Path | None = None,
    cache_dir: str | Path | None = None,
    word_vectors: str | Path | None = None,
    on_progress: ProgressCallback | None = None,
    progress_bar: bool = True,
    keep_checkpoints: int = 5,
    num_workers: int = 0,
    log: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Train (or resume, or fine-tune) a CaMN run in ``out_dir`` and return its summary.

    ``on_progress(dict)`` is called on rank 0 after every step (``event`` "step") and epoch
    ("epoch") with epoch, epochs, step, steps, losses and eta_seconds; an exception raised by
    it stops the run (the last finished epoch's checkpoint stays).
    """
    env = _Dist.setup(device)
    try:
        return _train(
            config,
            Path(data_dir),
            Path(out_dir),
            env,
            epochs=epochs,
            resume=resume,
            init=None if init is None else Path(init),
            fgd_dir=fgd_dir,
            cache_dir=cache_dir,
            word_vectors=word_vectors,
            on_progress=on_progress,
            progress_bar=progress_bar,
            keep_checkpoints=keep_checkpoints,
            num_workers=num_workers,
            log=log or (lambda message: print(message, file=sys.stderr)),
        )
    finally:
        env.close()


def _train(
    config: CamnConfig | str,
    data_dir: Path,
    out: Path,
    env: _Dist,
    *,
    epochs: int | None,
    resume: bool,
    init: Path | None,
    fgd_dir: str | Path | None,
    cache_dir: str | Path | None,
    word_vectors: str | Path | None,
    on_progress: ProgressCallback | None,
    progress_bar: bool,
    keep_checkpoints: int,
    num_workers: int,
    log: Callable[[str], None],
) -> dict[str, Any]:
    """Run :func:`train` in this process (one rank under torchrun): the steps below in order."""
    say = log if env.main else (lambda message: None)
    start = _starting_point(config, out, resume=resume, init=init, epochs=epochs, say=say)
    data = _load_data(data_dir, out, cache_dir, start, env, say)
    config = start.config.replace(vocab_size=len(data.vocabulary), speakers=data.speakers.size)
    torch.manual_seed(config.seed)
    train_windows, val_windows = _training_windows(data, config, data_dir)
    run = _Run(out, env, config, data, train_windows, val_windows, say)
    models = _build_models(run, start, word_vectors)
    loader, sampler = _train_loader(run, num_workers)

    selection, history = _Selection(), start.history
    if env.main:
        selection = _model_selection(run, fgd_dir)
        history = _begin_history(run, start.history, selection, data_dir, init)
        _write_run_files(run)
        _announce(run, selection)

    step_times: list[float] = []
    finished = 0
    for epoch in range(start.first_epoch, config.epochs + 1):
        if sampler is not None:
            sampler.set_epoch(epoch)
        adversarial = _adversarial(epoch, config)
        began = time.perf_counter()
        train_means = _train_epoch(
            run,
            models,
            loader,
            epoch,
            step_times,
            adversarial=adversarial,
            on_progress=on_progress,
            progress_bar=progress_bar,
        )
        if env.main:
            val = _validate(run, models.generator, selection.extractor)
            entry = {
                "epoch": epoch,
                "adversarial": adversarial,
                "train": train_means,
                "val": val,
                "seconds": round(time.perf_counter() - began, 3),
            }
            improved = _record_epoch(history, entry, selection.metric)
            _save_epoch(run, models, history, epoch, improved=improved, keep=keep_checkpoints)
            _report_epoch(run, entry, improved, step_times, len(loader), on_progress)
        finished += 1
        env.barrier()
    return _summary(run, history, finished)


# --- the steps of a run --------------------------------------------------------------------

# What a fine-tuning run takes from its own config: the rest (the architecture) is the init run's.
_FINE_TUNING_SETTINGS = (
    "epochs",
    "lr",
    "d_lr",
    "batch_size",
    "adv_warmup_epochs",
    "fgd_epochs",
    "static_filter",
)


@dataclass
class _Start:
    """Where a run begins: its config and what it carries over from a checkpoint or init run."""

    config: CamnConfig
    checkpoint: dict[str, Any] | None = None
    init_state: dict[str, Any] | None = None
    vocabulary: Vocabulary | None = None
    base_vocabulary: Vocabulary | None = None
    normalisation: Normalisation | None = None
    speakers: SpeakerMap | None = None
    split: Split | None = None
    history: dict[str, Any] = field(default_factory=dict)

    @property
    def first_epoch(self) -> int:
        """The first epoch to train: the one after the resumed checkpoint's, else 1."""
        return int(self.checkpoint["epoch"]) + 1 if self.checkpoint is not None else 1


@dataclass
class _Run:
    """What the steps of one run share: its folder, processes, config, data and windows."""

    out: Path
    env: _Dist
    config: CamnConfig
    data: CamnData
    train_windows: WindowSet
    val_windows: WindowSet
    say: Callable[[str], None]


@dataclass
class _Models:
    """The generator and discriminator, their optimisers, and the modules that train (DDP)."""

    generator: CaMN
    discriminator: ConvDiscriminator
    g_optimizer: torch.optim.Optimizer
    d_optimizer: torch.optim.Optimizer
    g_model: nn.Module
    d_model: nn.Module


@dataclass
class _Selection:
    """How best.pt is picked: the metric, why not a better one, and the FGD extractor if any."""

    metric: str = "val_loss"
    reason: str = ""
    extractor: Any = None


def _starting_point(
    config: CamnConfig | str,
    out: Path,
    *,
    resume: bool,
    init: Path | None,
    epochs: int | None,
    say: Callable[[str], None],
) -> _Start:
    """Return where the run begins: the latest checkpoint, an init run's best weights, or afresh."""
    if isinstance(config, str):
        config = get_config(config)
    if resume:
        start = _resume_point(out, say)
    elif init is not None:
        start = _fine_tuning_point(init, config, say)
    elif latest_checkpoint(out) is not None:
        raise ValueError(f"{out} already holds a run: pass --resume, or use another folder")
    else:
        start = _Start(config)
    if epochs is not None:
        start.config = start.config.replace(epochs=epochs)
    return start


def _resume_point(out: Path, say: Callable[[str], None]) -> _Start:
    """Return the start of a resumed run: everything from its latest checkpoint."""
    path = latest_checkpoint(out)
    if path is None:
        raise ValueError(f"{out}: no checkpoint to resume from")
    checkpoint = load_checkpoint(path)
    config, vocabulary, normalisation, speakers = run_metadata(checkpoint)
    start = _Start(
        config,
        checkpoint=checkpoint,
        vocabulary=vocabulary,
        normalisation=normalisation,
        speakers=speakers,
        split=Split.from_json(checkpoint["split"]),
        history=json.loads(checkpoint["history"]),
    )
    say(f"resuming {out} after epoch {checkpoint['epoch']} ({path.name})")
    return start


def _fine_tuning_point(init: Path, config: CamnConfig, say: Callable[[str], None]) -> _Start:
    """Return the start of a fine-tuning run: the init run's weights, architecture, statistics."""
    source = init / BEST if (init / BEST).is_file() else latest_checkpoint(init)
    if source is None:
        raise ValueError(f"{init}: no best.pt or checkpoint to fine-tune from")
    init_state = load_checkpoint(source)
    init_config, base_vocabulary, normalisation, speakers = run_metadata(init_state)
    say(f"fine-tuning from {source}")
    return _Start(
        init_config.replace(**{k: getattr(config, k) for k in _FINE_TUNING_SETTINGS}),
        init_state=init_state,
        base_vocabulary=base_vocabulary,
        normalisation=normalisation,
        speakers=speakers,
    )


def _load_data(
    data_dir: Path,
    out: Path,
    cache_dir: str | Path | None,
    start: _Start,
    env: _Dist,
    say: Callable[[str], None],
) -> CamnData:
    """Return the run's data: rank 0 parses and caches the takes, the others then read the cache."""
    if env.main:
        out.mkdir(parents=True, exist_ok=True)
    build = {
        "cache_dir": Path(cache_dir) if cache_dir is not None else out / "cache",
        "split": start.split,
        "vocabulary": start.vocabulary,
        "base_vocabulary": start.base_vocabulary,
        "normalisation": start.normalisation,
        "speakers": start.speakers,
    }
    if env.main:
        data = CamnData.build(data_dir, log=say, **build)
    env.barrier()
    if not env.main:
        data = CamnData.build(data_dir, **build)
    return data


def _training_windows(
    data: CamnData, config: CamnConfig, data_dir: Path
) -> tuple[WindowSet, WindowSet]:
    """Return the (train, val) windows; a run without a training window is refused."""
    train_windows = data.windows("train", config)
    val_windows = data.windows("val", config)
    if len(train_windows) == 0:
        raise ValueError(
            f"{data_dir}: no moving {config.window}-frame training windows "
            f"({len(data.split.train)} training takes; a take needs {config.window / config.fps:.2f} s)"
        )
    return train_windows, val_windows


def _build_models(run: _Run, start: _Start, word_vectors: str | Path | None) -> _Models:
    """Return the models and optimisers: resumed, fine-tuned, with word vectors, or fresh."""
    config, env, say = run.config, run.env, run.say
    generator = CaMN(config)
    discriminator = ConvDiscriminator(config)
    checkpoint = start.checkpoint
    if checkpoint is not None:
        generator.load_state_dict(checkpoint["model"])
        discriminator.load_state_dict(checkpoint["discriminator"])
    elif start.init_state is not None:
        skipped = _load_matching(generator, start.init_state["model"])
        if skipped:
            say(f"not loaded from the init run (shapes differ): {', '.join(skipped)}")
    elif word_vectors is not None and generator.word_embedding is not None:
        vocabulary = run.data.vocabulary
        table, found = load_word_vectors(word_vectors, vocabulary, config.word_dims)
        generator.word_embedding.weight.data.copy_(torch.from_numpy(table))
        say(f"word vectors: {found} of {len(vocabulary) - 4} words found in {word_vectors}")
    generator.to(env.device)
    discriminator.to(env.device)
    g_optimizer = torch.optim.Adam(generator.parameters(), lr=config.lr, betas=config.betas)
    d_optimizer = torch.optim.Adam(discriminator.parameters(), lr=config.d_lr, betas=config.betas)
    if checkpoint is not None:
        g_optimizer.load_state_dict(checkpoint["optimizer"])
        d_optimizer.load_state_dict(checkpoint["d_optimizer"])
        torch.set_rng_state(checkpoint["rng"])
    g_model: nn.Module = generator
    d_model: nn.Module = discriminator
    if env.world > 1:
        ids = [env.device.index] if env.device.type == "cuda" else None
        g_model = nn.parallel.DistributedDataParallel(generator, device_ids=ids)
        d_model = nn.parallel.DistributedDataParallel(discriminator, device_ids=ids)
    return _Models(generator, discriminator, g_optimizer, d_optimizer, g_model, d_model)


def _train_loader(run: _Run, num_workers: int) -> tuple[DataLoader, DistributedSampler | None]:
    """Return the training loader of this rank's share of the global batch, and its sampler."""
    config, env = run.config, run.env
    per_rank = max(1, math.ceil(config.batch_size / env.world))
    dataset = TorchWindows(run.train_windows)
    drop_last = len(dataset) // env.world >= per_rank
    sampler = (
        DistributedSampler(dataset, env.world, env.rank, shuffle=True, seed=config.seed)
        if env.world > 1
        else None
    )
    loader = DataLoader(
        dataset,
        batch_size=per_rank,
        shuffle=sampler is None,
        sampler=sampler,
        drop_last=drop_last,
        num_workers=num_workers,
        pin_memory=env.device.type == "cuda",
        generator=torch.Generator().manual_seed(config.seed),
    )
    return loader, sampler


def _model_selection(run: _Run, fgd_dir: str | Path | None) -> _Selection:
    """Return how best.pt is picked: by validation FGD where it can be, else by a loss."""
    extractor, reason = _fgd_extractor(
        fgd_dir, run.out, run.data, run.config, run.env.device, run.say
    )
    if len(run.val_windows) == 0:
        val_takes = len(run.data.split.val)
        reason = f"no validation windows ({val_takes} val takes): best by training loss"
        return _Selection("train_loss", reason, extractor)
    if extractor is not None and len(run.val_windows) >= 2:
        return _Selection("val_fgd", reason, extractor)
    if extractor is not None:
        reason = "one validation window is too few for FGD: best by validation loss"
    return _Selection("val_loss", reason, extractor)


def _begin_history(
    run: _Run,
    history: dict[str, Any],
    selection: _Selection,
    data_dir: Path,
    init: Path | None,
) -> dict[str, Any]:
    """Return the run's history: the resumed one or a new one, with this session's settings."""
    if not history:
        data = run.data
        history = {
            "format": RUN_FORMAT,
            "config": run.config.name,
            "ablations": list(run.config.ablations),
            "data": str(data_dir),
            "init": None if init is None else str(init),
            "takes": {s: len(data.split.stems(s)) for s in ("train", "val", "test")},
            "windows": {"train": len(run.train_windows), "val": len(run.val_windows)},
            "static_filter": run.train_windows.static_filter,
            "dropped_static_windows": {
                "train": run.train_windows.dropped,
                "val": run.val_windows.dropped,
            },
            "vocabulary": len(data.vocabulary),
            "epochs": [],
            "best": None,
        }
    history.update(
        selection=selection.metric,
        selection_reason=selection.reason,
        world_size=run.env.world,
        device=str(run.env.device),
    )
    return history


def _write_run_files(run: _Run) -> None:
    """Write what the run trains on: config.json, split.json and vocabulary.json."""
    _write_json(run.out / "config.json", run.config.to_dict())
    _write_json(run.out / "split.json", run.data.split.to_json())
    _write_json(run.out / "vocabulary.json", run.data.vocabulary.words)


def _announce(run: _Run, selection: _Selection) -> None:
    """Log the run's takes, training windows and model selection."""
    split = run.data.split
    run.say(
        f"{len(split.train)} train / {len(split.val)} val / {len(split.test)} test takes; "
        f"{len(run.train_windows)} training windows; model selection by {selection.metric}"
        + (f" ({selection.reason})" if selection.reason else "")
    )


def _adversarial(epoch: int, config: CamnConfig) -> bool:
    """Whether an epoch trains adversarially: after the warm-up epochs, when the term has weight."""
    return epoch > config.adv_warmup_epochs and config.adv_weight > 0


def _mean_step(step_times: list[float]) -> float:
    """Return the mean time of the last 50 steps (0 before the first), for the ETA."""
    recent = step_times[-50:]
    return sum(recent) / max(len(recent), 1)


def _train_epoch(
    run: _Run,
    models: _Models,
    loader: DataLoader,
    epoch: int,
    step_times: list[float],
    *,
    adversarial: bool,
    on_progress: ProgressCallback | None,
    progress_bar: bool,
) -> dict[str, float]:
    """Train one epoch, reporting every step; return its mean losses over all ranks' windows."""
    config, env = run.config, run.env
    models.g_model.train()
    models.d_model.train()
    sums: dict[str, float] = {}
    seen = 0
    steps = len(loader)
    bar = _progress_bar(steps, f"epoch {epoch}/{config.epochs}", not (progress_bar and env.main))
    tick = time.perf_counter()
    for step, batch in enumerate(loader, start=1):
        losses = train_step(
            models.g_model,
            models.d_model,
            models.g_optimizer,
            models.d_optimizer,
            batch,
            config,
            adversarial=adversarial,
            device=env.device,
        )
        n = batch["pose"].shape[0]
        seen += n
        for key, value in losses.items():
            sums[key] = sums.get(key, 0.0) + value * n
        # Step time including the batch's loading, for the ETA.
        now = time.perf_counter()
        step_times.append(now - tick)
        tick = now
        eta = _mean_step(step_times) * ((steps - step) + steps * (config.epochs - epoch))
        bar.update(1)
        bar.set_postfix_str(f"loss {losses['loss']:.4g} ETA {_eta(eta)}")
        if on_progress is not None and env.main:
            on_progress(
                {
                    "event": "step",
                    "epoch": epoch,
                    "epochs": config.epochs,
                    "step": step,
                    "steps": steps,
                    "losses": losses,
                    "eta_seconds": eta,
                }
            )
    bar.close()
    return _mean_losses(sums, seen, env)


def _mean_losses(sums: dict[str, float], seen: int, env: _Dist) -> dict[str, float]:
    """Return the losses per window from this rank's window-weighted sums, summed over ranks."""
    if env.world > 1:
        keys = sorted(sums)
        totals = torch.tensor(
            [float(seen), *(sums[k] for k in keys)], dtype=torch.float64, device=env.device
        )
        dist.all_reduce(totals)
        seen = int(totals[0])
        sums = dict(zip(keys, totals[1:].cpu().tolist(), strict=True))
    return {k: v / max(seen, 1) for k, v in sums.items()}


def _validate(run: _Run, generator: CaMN, extractor: Any) -> dict[str, float | None]:
    """Return the validation loss and FGD of the epoch's weights (None without val windows)."""
    if not len(run.val_windows):
        return {"loss": None, "fgd": None}
    return evaluate(generator, run.val_windows, run.config, run.env.device, extractor=extractor)


def _record_epoch(history: dict[str, Any], entry: dict[str, Any], metric: str) -> bool:
    """Append an epoch to the history and return whether it is the best so far by ``metric``."""
    history["epochs"].append(entry)
    value = {
        "val_fgd": entry["val"]["fgd"],
        "val_loss": entry["val"]["loss"],
        "train_loss": entry["train"].get("rec"),
    }[metric]
    best = history.get("best")
    improved = value is not None and (best is None or value < best["value"])
    if improved:
        history["best"] = {"epoch": entry["epoch"], "metric": metric, "value": value}
    return improved


def _save_epoch(
    run: _Run, models: _Models, history: dict[str, Any], epoch: int, *, improved: bool, keep: int
) -> None:
    """Write the epoch's checkpoint (and best.pt when improved), prune, write history and plot."""
    out = run.out
    state = _run_state(models.generator, run.config, run.data, epoch)
    if improved:
        _save({**state, "selection": history["best"]}, out / BEST)
    state.update(
        discriminator=models.discriminator.state_dict(),
        optimizer=models.g_optimizer.state_dict(),
        d_optimizer=models.d_optimizer.state_dict(),
        rng=torch.get_rng_state(),
        history=json.dumps(history),
    )
    (out / CHECKPOINTS).mkdir(exist_ok=True)
    _save(state, out / CHECKPOINTS / f"epoch_{epoch:04d}.pt")
    _prune(out / CHECKPOINTS, keep)
    _write_json(out / HISTORY, history)
    write_history_plot(history, out)


def _report_epoch(
    run: _Run,
    entry: dict[str, Any],
    improved: bool,
    step_times: list[float],
    steps: int,
    on_progress: ProgressCallback | None,
) -> None:
    """Log the epoch's losses (a star when it is the best so far) and send its "epoch" event."""
    epoch, epochs = entry["epoch"], run.config.epochs
    train_means, val = entry["train"], entry["val"]
    shown = ", ".join(
        f"{k} {v:.4g}"
        for k, v in {**train_means, **{f"val_{k}": v for k, v in val.items()}}.items()
        if v is not None
    )
    run.say(f"epoch {epoch}/{epochs}: {shown}" + (" *" if improved else ""))
    if on_progress is not None:
        on_progress(
            {
                "event": "epoch",
                "epoch": epoch,
                "epochs": epochs,
                "step": steps,
                "steps": steps,
                "losses": train_means,
                "val": val,
                "eta_seconds": _mean_step(step_times) * steps * (epochs - epoch),
            }
        )


def _summary(run: _Run, history: dict[str, Any], finished: int) -> dict[str, Any]:
    """Return what :func:`train` returns: the run's folder and epochs, and on rank 0 its results."""
    out = run.out
    summary: dict[str, Any] = {
        "run_dir": str(out),
        "epochs_run": finished,
        "world_size": run.env.world,
    }
    if run.env.main:
        summary.update(
            epochs=run.config.epochs,
            best=history.get("best"),
            selection=history.get("selection"),
            history=str(out / HISTORY),
        )
        plot_path = next(
            (p for p in (out / "history.png", out / "history.svg") if p.exists()), None
        )
        summary["plot"] = None if plot_path is None else str(plot_path)
    return summary


def _run_state(generator: CaMN, config: CamnConfig, data: CamnData, epoch: int) -> dict[str, Any]:
    return {
        "format": RUN_FORMAT,
        "epoch": epoch,
        "config": config.to_dict(),
        "model": generator.state_dict(),
        "normalisation": {
            "mean": torch.from_numpy(np.asarray(data.normalisation.mean, dtype=np.float64)),
            "std": torch.from_numpy(np.asarray(data.normalisation.std, dtype=np.float64)),
        },
        "vocabulary": list(data.vocabulary.words),
        "speakers": data.speakers.to_json(),
        "split": data.split.to_json(),
        "data": str(data.folder),
    }


def _prune(folder: Path, keep: int) -> None:
    if keep <= 0:
        return
    found = sorted(
        (int(m.group(1)), p) for p in folder.glob("epoch_*.pt") if (m := _CHECKPOINT.search(p.name))
    )
    for _, path in found[:-keep]:
        path.unlink(missing_ok=True)


def _fgd_extractor(
    fgd_dir: str | Path | None,
    out: Path,
    data: CamnData,
    config: CamnConfig,
    device: torch.device,
    say: Callable[[str], None],
) -> tuple[Any, str]:
    """Return (FeatureExtractor or None, why not) for validation FGD."""
    from core_model.camn.fgd_ae import layout_of, train_run_autoencoder
    from core_model.fgd import FeatureExtractor

    train_takes = [data.takes[s] for s in data.split.train]
    ae_dir = Path(fgd_dir) if fgd_dir is not None else out / "fgd_ae"
    try:
        if fgd_dir is None and not (ae_dir / "autoencoder.pt").is_file():
            # Its own random stream, so that the model's does not depend on whether it ran.
            with torch.random.fork_rng(devices=[]):
                train_run_autoencoder(
                    train_takes,
                    ae_dir,
                    width=config.fgd_width,
                    epochs=config.fgd_epochs,
                    batch_size=config.fgd_batch_size,
                    learning_rate=config.fgd_lr,
                    seed=config.seed,
                    static_filter=config.static_filter,
                    device=device,
                    log=say,
                )
        extractor = FeatureExtractor(ae_dir, device=str(device))
    except (ValueError, FileNotFoundError, KeyError) as error:
        return None, f"no FGD ({error}): best by validation loss"
    expected = layout_of(train_takes[0])
    if extractor.layout.channels != expected.channels or extractor.layout.joints != expected.joints:
        return (
            None,
            f"the FGD autoencoder in {ae_dir} has another channel layout: best by validation loss",
        )
    return extractor, ""
