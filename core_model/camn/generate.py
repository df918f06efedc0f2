"""Generating gestures for a whole take with a trained run (torch), written as BVH.

The take is covered by 34-frame windows that overlap by the 4 seed frames: the first window is
seeded with the take's first 4 ground-truth poses, every later one with the last 4 frames
generated so far, and the overlapping frames are cross-faded linearly from the old window to
the new one. The last window is aligned to the take's end (a longer overlap, also
cross-faded). Every window is as long as the training windows, so the model never runs on the
long sequences on which the reference is reported to freeze after ~30 s (upstream issue #63;
that one pass over a whole take causes it is our hypothesis, not an established cause).

The BVH is the take's own skeleton (hierarchy copied from ``read_bvh``) at 15 fps, the model's
rate, by default; ``fps`` resamples it (e.g. to the take's 120 fps) by linear interpolation of
the unwrapped angles. The 141 generated channels fill the 47 training joints; every other
channel (root position and rotation, legs, Spine1-3, head, finger tips) holds the take's mean
pose (circular mean for rotations).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from core_model.camn.config import CamnConfig
from core_model.camn.model import CaMN
from core_model.camn.takes import TakeArrays, load_take
from core_model.camn.train import BEST, latest_checkpoint, load_checkpoint, run_metadata
from core_model.camn.vocabulary import SpeakerMap, Vocabulary
from core_model.formats import BvhMotion, read_bvh, write_bvh
from core_model.naming import parse_take_name
from core_model.normalisation import Normalisation
from core_model.skeleton import BEAT_TRAIN_JOINTS, rotation_channel_indices


@dataclass
class TrainedModel:
    """A run's generator with what it needs to read takes: config, vocabulary, statistics."""

    model: CaMN
    config: CamnConfig
    vocabulary: Vocabulary
    normalisation: Normalisation
    speakers: SpeakerMap
    checkpoint: Path
    data_dir: Path | None
    device: torch.device


def load_trained(
    run_dir: str | Path, *, device: str = "cpu", checkpoint: str | Path | None = None
) -> TrainedModel:
    """Return the run's best model (else its latest checkpoint, or ``checkpoint``) in eval mode."""
    run = Path(run_dir)
    if checkpoint is not None:
        path = Path(checkpoint)
    else:
        path = run / BEST if (run / BEST).is_file() else latest_checkpoint(run)
    if path is None:
        raise ValueError(f"{run}: no best.pt or checkpoint (is it a CaMN run folder?)")
    state = load_checkpoint(path)
    config, vocabulary, normalisation, speakers = run_metadata(state)
    model = CaMN(config)
    model.load_state_dict(state["model"])
    target = torch.device(device)
    model.to(target).eval()
    data = state.get("data")
    return TrainedModel(
        model,
        config,
        vocabulary,
        normalisation,
        speakers,
        path,
        Path(data) if data else None,
        target,
    )


def untrained(config: CamnConfig, normalisation: Normalisation, *, seed: int = 0) -> TrainedModel:
    """Return a freshly initialised model (fixed seed) wrapped like a trained one, for tests."""
    torch.manual_seed(seed)
    model = CaMN(config).eval()
    vocabulary = Vocabulary(["<pad>", "<sos>", "<eos>", "<unk>"])
    return TrainedModel(
        model,
        config,
        vocabulary,
        normalisation,
        SpeakerMap(config.speakers),
        Path(),
        None,
        torch.device("cpu"),
    )


def window_plan(n_frames: int, window: int, seed: int) -> list[int]:
    """Return window starts covering [0, n_frames): step window - seed, the last end-aligned."""
    if n_frames <= window:
        return [0]
    step = window - seed
    starts = list(range(0, n_frames - window + 1, step))
    if starts[-1] + window < n_frames:
        starts.append(n_frames - window)
    return starts


def _window_inputs(
    trained: TrainedModel, take: TakeArrays, start: int, speaker: int
) -> dict[str, torch.Tensor]:
    config = trained.config
    w = config.window
    frames = np.arange(start, start + w)
    # Windows past a short take's end repeat its last frame (audio is zero-padded).
    frames = np.minimum(frames, take.n_frames - 1)
    a = start * config.sample_rate // config.fps
    audio = np.array(take.audio[a : a + config.audio_samples], dtype=np.float32)
    if audio.shape[0] < config.audio_samples:
        audio = np.pad(audio, (0, config.audio_samples - audio.shape[0]))
    words = trained.vocabulary.frame_ids(take)[frames]
    device = trained.device
    return {
        "audio": torch.from_numpy(audio)[None].to(device),
        "facial": torch.from_numpy(np.asarray(take.facial[frames], dtype=np.float32))[None].to(
            device
        ),
        "words": torch.from_numpy(words)[None].to(device),
        "speaker": torch.tensor([speaker], device=device),
        "emotion": torch.from_numpy(np.asarray(take.emo[frames], dtype=np.int64))[None].to(device),
    }


@torch.no_grad()
def generate_motion(
    trained: TrainedModel, take: TakeArrays, *, speaker: int | None = None
) -> np.ndarray:
    """Return the (T, 141) generated Euler angles (degrees) for a whole take."""
    config = trained.config
    w, n_seed, n = config.window, config.seed_frames, take.n_frames
    if n < n_seed:
        raise ValueError(f"{take.stem}: {n} frames, fewer than the {n_seed} seed frames")
    speaker_id = trained.speakers.id(take.stem) if speaker is None else speaker
    truth = trained.normalisation.apply(np.asarray(take.pose))
    out = np.zeros((max(n, w), config.pose_dims), dtype=np.float32)
    out[:n_seed] = truth[:n_seed]
    covered = 0
    for start in window_plan(n, w, n_seed):
        seed = torch.zeros(1, w, config.pose_dims + 1)
        seed[0, :n_seed, :-1] = torch.from_numpy(out[start : start + n_seed])
        seed[0, :n_seed, -1] = 1.0
        inputs = _window_inputs(trained, take, start, speaker_id)
        y = trained.model(seed.to(trained.device), **inputs)[0].cpu().numpy()
        overlap = max(0, covered - start)
        if overlap:
            fade = (np.arange(1, overlap + 1, dtype=np.float32) / (overlap + 1))[:, None]
            out[start : start + overlap] = (1 - fade) * out[start : start + overlap] + fade * y[
                :overlap
            ]
        out[start + overlap : start + w] = y[overlap:]
        covered = start + w
    return trained.normalisation.invert(out[:n])


def rest_pose(motion: BvhMotion) -> np.ndarray:
    """Return the (C,) mean frame of a motion: circular mean for rotations, mean for positions."""
    frames = motion.frames
    rest = frames.mean(axis=0) if frames.shape[0] else np.zeros(motion.n_channels)
    rotations = np.array(
        [c.endswith("rotation") for chans in motion.channels for c in chans], dtype=bool
    )
    if frames.shape[0] and rotations.any():
        radians = np.radians(frames[:, rotations])
        rest[rotations] = np.degrees(
            np.arctan2(np.sin(radians).mean(axis=0), np.cos(radians).mean(axis=0))
        )
    return rest


def resample_angles(frames: np.ndarray, source_fps: float, target_fps: float) -> np.ndarray:
    """Return (T', D) degrees resampled by linear interpolation of the unwrapped angles."""
    if abs(source_fps - target_fps) < 1e-9 or frames.shape[0] < 2:
        return frames
    unwrapped = np.unwrap(frames, period=360.0, axis=0)
    n_out = int(np.floor((frames.shape[0] - 1) * target_fps / source_fps + 1e-9)) + 1
    t_out = np.arange(n_out) / target_fps
    t_in = np.arange(frames.shape[0]) / source_fps
    return np.stack([np.interp(t_out, t_in, unwrapped[:, d]) for d in range(frames.shape[1])], 1)


def motion_as_bvh(
    skeleton: BvhMotion, angles: np.ndarray, *, fps: float = 15.0, source_fps: float = 15.0
) -> BvhMotion:
    """Return the take's skeleton with ``angles`` (T, 141) in its training joints' channels."""
    angles = resample_angles(np.asarray(angles, dtype=np.float64), source_fps, fps)
    frames = np.tile(rest_pose(skeleton), (angles.shape[0], 1))
    frames[:, rotation_channel_indices(skeleton, BEAT_TRAIN_JOINTS)] = angles
    return BvhMotion(
        joint_names=list(skeleton.joint_names),
        parents=skeleton.parents.copy(),
        offsets=skeleton.offsets.copy(),
        channels=list(skeleton.channels),
        end_sites=list(skeleton.end_sites),
        frames=frames,
        frame_time=1.0 / fps,
    )


def resolve_take(take: str | Path, data_dir: str | Path | None) -> tuple[Path, str]:
    """Return (folder, stem) of a take given as a .bvh path or as a stem in ``data_dir``."""
    path = Path(take)
    if path.suffix.lower() == ".bvh" or path.is_file():
        if not path.is_file():
            raise ValueError(f"{path}: no such BVH file")
        return path.parent, path.stem
    if data_dir is None:
        raise ValueError(f"take {take!r} is a stem: pass --data DIR (the folder holding it)")
    folder = Path(data_dir)
    if not (folder / f"{take}.bvh").is_file():
        raise ValueError(f"{folder / (str(take) + '.bvh')}: no such take")
    return folder, str(take)


def generate_take(
    run_dir: str | Path,
    take: str | Path,
    out_path: str | Path,
    *,
    data_dir: str | Path | None = None,
    device: str = "cpu",
    fps: float | str | None = None,
    speaker: int | None = None,
    cache_dir: str | Path | None = None,
    checkpoint: str | Path | None = None,
) -> dict[str, Any]:
    """Generate a whole take with a run's model, write it as BVH and return a summary.

    ``fps``: None or 15 for the model's rate, "take" for the take's own rate, or a number.
    ``speaker``: a 1-based BEAT speaker id to use instead of the take's.
    ``checkpoint``: a file of the run to generate with instead of its best model.
    """
    trained = load_trained(run_dir, device=device, checkpoint=checkpoint)
    folder, stem = resolve_take(take, data_dir if data_dir is not None else trained.data_dir)
    cache = Path(cache_dir) if cache_dir is not None else Path(run_dir) / "cache"
    arrays = load_take(folder, stem, cache)
    speaker_id = None
    if speaker is not None:
        if not 1 <= speaker <= trained.speakers.known:
            raise ValueError(f"speaker must be 1..{trained.speakers.known}, got {speaker}")
        speaker_id = speaker - 1
    notes = list(arrays.notes)
    if speaker is None and parse_take_name(stem).speaker_id is None:
        shared = trained.speakers.unknown
        notes.append(
            "the stem names no BEAT speaker: using "
            + ("the run's shared id for such takes" if shared is not None else "speaker 1")
        )
    angles = generate_motion(trained, arrays, speaker=speaker_id)
    skeleton = read_bvh(folder / f"{stem}.bvh")
    target_fps = (
        trained.config.fps if fps is None else skeleton.fps if fps == "take" else float(fps)
    )
    motion = motion_as_bvh(skeleton, angles, fps=target_fps, source_fps=trained.config.fps)
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_bvh(motion, out)
    return {
        "out": str(out),
        "take": stem,
        "frames": motion.n_frames,
        "fps": target_fps,
        "seconds": motion.n_frames / target_fps,
        "checkpoint": str(trained.checkpoint),
        "notes": notes,
    }
