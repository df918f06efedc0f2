"""CaMN configurations: ``beat`` (the reference sizes, ~16.4 M parameters) and ``tiny`` (tests).

Pure data, no torch. Every ablation of the paper's Table 5 is a named set of overrides
(:data:`ABLATIONS`) that removes the branch from the model, not only its input.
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

CONFIGS: dict[str, CamnConfig] = {"beat": BEAT, "tiny": TINY}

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
