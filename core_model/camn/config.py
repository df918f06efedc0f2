"""CaMN configurations: ``beat`` (the reference sizes, ~16.4 M parameters), ``beat_recipe``
(``beat`` with the maintainer's adversarial weight) and ``tiny`` (tests).

Pure data, no torch. Every ablation of the paper's Table 5 is a named set of overrides
(:data:`ABLATIONS`) that removes the branch from the model, not only its input. Where each
value comes from is data too (:func:`config_sources`, ``python -m core_model.camn config``).
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from typing import Any

from core_model.fgd.data import DEFAULT_STATIC_FILTER, STATIC_FILTERS

SEMANTIC_WEIGHTING_MODES: tuple[str, ...] = ("reference", "paper", "none")
# How the text TCN's weight-normalised convs start (docs/camn.md, "Text encoder initialisation"):
#   pytorch - PyTorch's own Conv1d initialisation: what the reference ends up with, because its
#             weight norm recomputes the weight (and so discards its N(0, 0.01)) at the first forward;
#   normal  - N(0, 0.01), written before weight norm so that it really applies.
TEXT_CONV_INITS: tuple[str, ...] = ("pytorch", "normal")


@dataclass(frozen=True)
class CamnConfig:
    """Sizes, switches and training settings of one CaMN model."""

    name: str = "beat"
    # Motion: BEAT's 47-joint / 141-dim Euler representation at 15 fps.
    pose_dims: int = 141
    fps: int = 15
    window: int = 34
    stride: int = 10
    seed_frames: int = 4
    sample_rate: int = 16000
    # Audio: raw wave -> 6 strided residual conv blocks (k15) -> one feature per pose frame.
    use_audio: bool = True
    audio_channels: tuple[int, ...] = (32, 32, 32, 64, 64)
    audio_f: int = 128
    # Text: word embedding -> TCN -> linear.
    use_text: bool = True
    vocab_size: int = 5793  # the reference's 4-speaker vocabulary; a run uses its own
    word_dims: int = 300
    text_channels: int = 256
    text_layers: int = 4
    text_kernel: int = 2
    word_f: int = 128
    embedding_dropout: float = 0.1
    text_conv_init: str = "pytorch"
    # Face: 51 blendshapes -> 4 residual conv blocks.
    use_face: bool = True
    facial_dims: int = 51
    facial_f: int = 32
    # Speaker id embedding.
    use_speaker: bool = True
    speakers: int = 30
    speaker_f: int = 8
    # Emotion embedding + temporal conv tail.
    use_emotion: bool = True
    emotions: int = 8
    emotion_f: int = 8
    emotion_tail_channels: tuple[int, ...] = (8, 16, 16)
    # Cascade: fusion MLPs (audio with text/emotion/speaker, face with all of those) and the
    # body output feeding the hands decoder. The "no cascade" ablation turns both off.
    fusion_cascade: bool = True
    body_to_hands: bool = True
    fusion_hidden: int = 128
    # Decoders: body BiLSTM -> 27 dims, then hands BiLSTM -> 114 dims (directions summed).
    hidden_size: int = 256
    n_layers: int = 4
    out_hidden: int = 128
    dropout: float = 0.3
    # Discriminator: 3 convs -> BiLSTM -> per-frame linear -> linear over frames.
    d_channels: tuple[int, ...] = (16, 8, 8)
    d_hidden: int = 64
    d_layers: int = 4
    # Loss.
    semantic_weighting: str = "reference"
    rec_weight: float = 500.0
    adv_weight: float = 0.1
    huber_beta: float = 0.1
    adv_warmup_epochs: int = 40
    # Optimisation (effective learning rates of the reference: lr_base * batch / 128).
    batch_size: int = 256
    epochs: int = 100
    lr: float = 5e-4
    d_lr: float = 1e-4
    betas: tuple[float, float] = (0.5, 0.999)
    grad_norm: float = 200.0
    seed: int = 2021
    # Training/validation windows dropped as static (core_model.fgd.data.static_window_mask):
    # mean |pose - centre| below static_window_deg degrees, the centre being the window's own
    # mean (frozen), the training split's mean pose (reference) or no filter (none).
    static_filter: str = DEFAULT_STATIC_FILTER
    static_window_deg: float = 0.02
    # The FGD autoencoder trained inside a run when none is given.
    fgd_width: int = 128
    fgd_epochs: int = 30
    fgd_batch_size: int = 256
    fgd_lr: float = 1e-3
    ablations: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        if self.semantic_weighting not in SEMANTIC_WEIGHTING_MODES:
            raise ValueError(
                f"semantic_weighting must be one of {', '.join(SEMANTIC_WEIGHTING_MODES)}, "
                f"got {self.semantic_weighting!r}"
            )
        if self.static_filter not in STATIC_FILTERS:
            raise ValueError(
                f"static_filter must be one of {', '.join(STATIC_FILTERS)}, "
                f"got {self.static_filter!r}"
            )
        if self.text_conv_init not in TEXT_CONV_INITS:
            raise ValueError(
                f"text_conv_init must be one of {', '.join(TEXT_CONV_INITS)}, "
                f"got {self.text_conv_init!r}"
            )
        if self.pose_dims != 141:
            raise ValueError("pose_dims must be 141 (BEAT's 47 training joints x 3)")
        if not 0 < self.seed_frames < self.window:
            raise ValueError(f"seed_frames must be in 1..{self.window - 1}")
        if self.window <= 2 * len(self.d_channels):
            raise ValueError("window is too short for the discriminator's convolutions")
        if len(self.audio_channels) != 5:
            raise ValueError("audio_channels lists the first 5 blocks' widths (the 6th is audio_f)")

    @property
    def audio_samples(self) -> int:
        """Return the samples of audio per window: floor(window / fps * sample_rate) (36266)."""
        return self.window * self.sample_rate // self.fps

    def replace(self, **changes: Any) -> CamnConfig:
        """Return a copy with ``changes`` applied (checked like a new config)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Return the config as JSON-ready primitives (tuples become lists)."""
        return json.loads(json.dumps(dataclasses.asdict(self)))

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> CamnConfig:
        """Return the config saved by :meth:`to_dict` (unknown keys are an error)."""
        names = {f.name: f for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - set(names))
        if unknown:
            raise ValueError(f"unknown CaMN config keys: {', '.join(unknown)}")
        values = {}
        for key, value in data.items():
            default = names[key].default
            if isinstance(default, tuple) or key == "ablations":
                value = tuple(value)
            values[key] = value
        return cls(**values)


BEAT = CamnConfig()

TINY = CamnConfig(
    name="tiny",
    audio_channels=(4, 4, 4, 8, 8),
    audio_f=16,
    vocab_size=64,
    word_dims=16,
    text_channels=16,
    text_layers=2,
    word_f=16,
    facial_f=8,
    speaker_f=4,
    emotion_f=4,
    emotion_tail_channels=(4, 4, 4),
    fusion_hidden=16,
    hidden_size=32,
    n_layers=1,
    out_hidden=32,
    dropout=0.1,
    d_channels=(8, 8, 8),
    d_hidden=8,
    d_layers=1,
    adv_warmup_epochs=1,
    batch_size=32,
    epochs=2,
    lr=2e-3,
    d_lr=1e-3,
    fgd_width=16,
    fgd_epochs=3,
    fgd_batch_size=64,
)

# The maintainer's account of the paper run (upstream issue #14): "adam, lr 5e-4, batchsize
# 256, no adv epochs 40, adv weight 0.5". ``beat`` already has all of it but the weight.
BEAT_RECIPE = BEAT.replace(name="beat_recipe", adv_weight=0.5)

CONFIGS: dict[str, CamnConfig] = {"beat": BEAT, "beat_recipe": BEAT_RECIPE, "tiny": TINY}

# Table 5 of the paper: each ablation removes one branch (or the cascade, or the weighting).
ABLATIONS: dict[str, dict[str, Any]] = {
    "no_cascade": {"fusion_cascade": False, "body_to_hands": False},
    "no_text": {"use_text": False},
    "no_audio": {"use_audio": False},
    "no_speaker": {"use_speaker": False},
    "no_face": {"use_face": False},
    "no_emotion": {"use_emotion": False},
    "no_semantic_weighting": {"semantic_weighting": "none"},
}


def get_config(
    name: str, *, ablations: tuple[str, ...] | list[str] = (), **changes: Any
) -> CamnConfig:
    """Return the named config (``beat`` or ``tiny``) with ablations and overrides applied."""
    try:
        config = CONFIGS[name]
    except KeyError:
        raise ValueError(
            f"unknown config {name!r} (expected one of {', '.join(CONFIGS)})"
        ) from None
    config = apply_ablations(config, ablations)
    return config.replace(**changes) if changes else config


def apply_ablations(config: CamnConfig, ablations: tuple[str, ...] | list[str]) -> CamnConfig:
    """Return ``config`` with the named Table 5 ablations applied and recorded."""
    changes: dict[str, Any] = {}
    for name in ablations:
        if name not in ABLATIONS:
            raise ValueError(f"unknown ablation {name!r} (expected one of {', '.join(ABLATIONS)})")
        changes.update(ABLATIONS[name])
    if not ablations:
        return config
    recorded = tuple(dict.fromkeys((*config.ablations, *ablations)))
    return config.replace(ablations=recorded, **changes)


# --- provenance ----------------------------------------------------------------------------
# Where each value comes from. "The reference" is the public BEAT (ECCV 2022) code: its shipped
# CaMN yaml (configs/camn_beat_4english_15_141.yaml), the defaults of its utils/config.py (for
# keys the yaml leaves out), and its model, loss and data code; "the recipe" is the
# maintainer's account of the paper run in upstream issue #14; "ours" is this project's choice.
_YAML = "shipped yaml"
_DEFAULT = "utils/config.py default"
_CODE = "reference code"
_RECIPE = "recipe (upstream issue #14)"
_OURS = "ours"

BEAT_SOURCES: dict[str, str] = {
    "name": f"{_OURS}: the config's name",
    "pose_dims": f"{_YAML}: pose_dims 141 (47 joints x 3 Euler angles)",
    "fps": f"{_DEFAULT}: pose_fps 15",
    "window": f"{_DEFAULT}: pose_length 34",
    "stride": f"{_DEFAULT}: stride 10",
    "seed_frames": f"{_DEFAULT}: pre_frames 4",
    "sample_rate": f"{_DEFAULT}: audio_fps 16000 (the yaml's wave16k audio)",
    "use_audio": f"{_CODE}: every branch is built; the ablations of the paper's Table 5 drop one",
    "audio_channels": f"{_CODE}: WavEncoder widths 32-32-32-64-64 (models/camn.py)",
    "audio_f": f"{_YAML}: audio_f 128",
    "use_text": f"{_CODE}: every branch is built",
    "vocab_size": f"{_YAML}: word_index_num 5793 (4 speakers); a run uses its own vocabulary",
    "word_dims": f"{_YAML}: word_dims 300 (fastText vectors)",
    "text_channels": f"{_YAML}: hidden_size 256, which the reference's TCN uses as its width",
    "text_layers": f"{_DEFAULT}: n_layer 4, which the reference's TCN uses as its depth",
    "text_kernel": f"{_CODE}: TCN kernel 2 (TextEncoderTCN)",
    "word_f": f"{_YAML}: word_f 128",
    "embedding_dropout": f"{_CODE}: emb_dropout 0.1 (TextEncoderTCN)",
    "text_conv_init": (
        f"{_CODE}: its effective initialisation (weight norm discards its N(0, 0.01)); "
        "'normal' applies N(0, 0.01)"
    ),
    "use_face": f"{_CODE}: every branch is built",
    "facial_dims": f"{_YAML}: facial_dims 51",
    "facial_f": f"{_YAML}: facial_f 32",
    "use_speaker": f"{_CODE}: every branch is built",
    "speakers": f"{_YAML}: speaker_dims 30; a run uses its own count",
    "speaker_f": f"{_YAML}: speaker_f 8",
    "use_emotion": f"{_CODE}: every branch is built",
    "emotions": f"{_DEFAULT}: emotion_dims 8",
    "emotion_f": f"{_YAML}: emotion_f 8",
    "emotion_tail_channels": f"{_CODE}: emotion conv tail 8-16-16 (models/camn.py)",
    "fusion_cascade": f"{_CODE}: CaMN's fusion MLPs (the no_cascade ablation drops them)",
    "body_to_hands": f"{_CODE}: the body output feeds the hands decoder",
    "fusion_hidden": f"{_CODE}: hidden_size // 2",
    "hidden_size": f"{_YAML}: hidden_size 256",
    "n_layers": f"{_DEFAULT}: n_layer 4",
    "out_hidden": f"{_CODE}: hidden_size // 2",
    "dropout": f"{_DEFAULT}: dropout_prob 0.3",
    "d_channels": f"{_CODE}: ConvDiscriminator convs 16-8-8",
    "d_hidden": f"{_CODE}: ConvDiscriminator LSTM hidden 64",
    "d_layers": f"{_CODE}: ConvDiscriminator LSTM 4 layers",
    "semantic_weighting": f"{_CODE}: target and output x (1 + s) before the loss (camn_trainer.py)",
    "rec_weight": f"{_YAML}: rec_weight 500",
    "adv_weight": (
        f"{_YAML}: adv_weight 0.1; the recipe pairs the 40-epoch warm-up with 0.5 (beat_recipe)"
    ),
    "huber_beta": f"{_CODE}: HuberLoss beta 0.1 (loss_factory.py)",
    "adv_warmup_epochs": (
        f"{_RECIPE}: no adv epochs 40 (the yaml's 200 of 100 epochs never starts it); "
        "the recipe uses adv weight 0.5 with it"
    ),
    "batch_size": f"{_YAML}: batch_size 256 (the recipe agrees)",
    "epochs": f"{_YAML}: epochs 100",
    "lr": (
        f"{_DEFAULT}: lr_base 2.5e-4 x the yaml's batch 256 / 128 = 5e-4, the effective "
        "rate (optim_factory.py; the recipe agrees)"
    ),
    "d_lr": f"{_DEFAULT}: the effective 5e-4 x d_lr_weight 0.2",
    "betas": f"{_DEFAULT}: opt_betas 0.5, 0.999",
    "grad_norm": f"{_YAML}: grad_norm 200 (generator only)",
    "seed": f"{_DEFAULT}: random_seed 2021",
    "static_filter": (
        f"{_OURS}: drops frozen windows; the reference's rule (dataset mean pose) is 'reference'"
    ),
    "static_window_deg": f"{_CODE}: threshold 0.02 of its static-window test (beat.py)",
    "fgd_width": f"{_OURS}: a small FGD autoencoder that trains on a CPU",
    "fgd_epochs": f"{_OURS}: 30 epochs of the small autoencoder (the reference's trains 140)",
    "fgd_batch_size": f"{_OURS}: the reference's autoencoder batch (256)",
    "fgd_lr": f"{_OURS}: Adam at 1e-3 (the reference's autoencoder: 2.4e-4)",
    "ablations": f"{_OURS}: none (the paper's Table 5 ablations are opt-in)",
}

_RECIPE_SOURCES: dict[str, str] = {
    "name": f"{_OURS}: the config's name",
    "adv_weight": f"{_RECIPE}: adv weight 0.5 (the shipped yaml has 0.1)",
    "adv_warmup_epochs": f"{_RECIPE}: no adv epochs 40, with adv weight 0.5",
}

_TINY_REASON = f"{_OURS}: small enough to train in seconds on a CPU (the tests train it)"
_TINY_SOURCES: dict[str, str] = {
    "name": f"{_OURS}: the config's name",
    "adv_warmup_epochs": f"{_OURS}: 1, so that a 2-epoch run has an adversarial epoch",
    "epochs": f"{_OURS}: 2, a test run",
    "lr": f"{_OURS}: larger steps for a few epochs of a small model",
    "d_lr": f"{_OURS}: larger steps for a few epochs of a small model",
}


def config_sources(name: str, *, ablations: tuple[str, ...] | list[str] = ()) -> dict[str, str]:
    """Return field -> where its value comes from, for the named config with ``ablations``."""
    config = get_config(name, ablations=ablations)
    sources = dict(BEAT_SOURCES)
    if name == "beat_recipe":
        sources.update(_RECIPE_SOURCES)
    elif name == "tiny":
        for key in BEAT_SOURCES:
            if getattr(TINY, key) != getattr(BEAT, key):
                sources[key] = _TINY_SOURCES.get(key, _TINY_REASON)
    base = CONFIGS[name]
    for ablation in ablations:
        for key in ABLATIONS[ablation]:
            if getattr(config, key) != getattr(base, key):
                sources[key] = f"ablation {ablation} (the paper's Table 5)"
    if config.ablations:
        sources["ablations"] = "ablations asked for (the paper's Table 5)"
    return sources
