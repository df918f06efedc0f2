"""The CaMN generator (torch): encoders, cascaded fusion, body then hands BiLSTM decoders.

Layer for layer the reference ``models/camn.py`` (docs/camn.md, "Architecture") with its sizes
in the ``beat`` config, except where the reference is broken: every branch is optional (removed
branches have no parameters and the fusion and decoder input sizes shrink to match), the
output layout comes from the skeleton's joint lists rather than hard-coded slices, and nothing
assumes CUDA.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn
from torch.nn.utils.parametrizations import weight_norm

from core_model.camn.config import CamnConfig
from core_model.skeleton import BEAT_BODY_JOINTS, BEAT_HAND_JOINTS, BEAT_TRAIN_JOINTS

BODY_DIMS = 3 * len(BEAT_BODY_JOINTS)  # 27
HAND_DIMS = 3 * len(BEAT_HAND_JOINTS)  # 114


def _output_permutation() -> torch.Tensor:
    """Indices that put cat([body 27, hands 114]) into BEAT_TRAIN_JOINTS order (141)."""
    position = {name: i for i, name in enumerate(BEAT_TRAIN_JOINTS)}
    joints = [position[name] for name in (*BEAT_BODY_JOINTS, *BEAT_HAND_JOINTS)]
    order = np.array([3 * j + k for j in joints for k in range(3)])
    return torch.from_numpy(np.argsort(order))


class BasicBlock(nn.Module):
    """Residual 1-D conv block: conv-BN-LeakyReLU-conv-BN (+ projected shortcut) -> LeakyReLU."""

    def __init__(
        self,
        in_channels: int,
        out_channels: int,
        kernel: int,
        stride: int = 1,
        padding: int = 0,
        *,
        project: bool = False,
    ) -> None:
        super().__init__()
        self.conv1 = nn.Conv1d(in_channels, out_channels, kernel, stride=stride, padding=padding)
        self.bn1 = nn.BatchNorm1d(out_channels)
        self.conv2 = nn.Conv1d(out_channels, out_channels, kernel, padding=kernel // 2)
        self.bn2 = nn.BatchNorm1d(out_channels)
        self.act = nn.LeakyReLU()
        self.shortcut = (
            nn.Sequential(
                nn.Conv1d(in_channels, out_channels, kernel, stride=stride, padding=padding),
                nn.BatchNorm1d(out_channels),
            )
            if project
            else None
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Return the block's (B, out_channels, L') output for a (B, in_channels, L) input."""
        y = self.bn2(self.conv2(self.act(self.bn1(self.conv1(x)))))
        return self.act(y + (x if self.shortcut is None else self.shortcut(x)))


class WavEncoder(nn.Module):
    """Raw 16 kHz wave (B, S) -> (B, T, audio_f): strides 5·6·6·6 give one feature per frame."""

    def __init__(self, channels: tuple[int, ...], out_dim: int) -> None:
        super().__init__()
        c = (*channels, out_dim)
        # (in, out, stride, padding); 36266 samples -> 7891 -> 1313 -> 1313 -> 217 -> 217 -> 34.
        plan = [
            (1, c[0], 5, 1600),
            (c[0], c[1], 6, 0),
            (c[1], c[2], 1, 7),
            (c[2], c[3], 6, 0),
            (c[3], c[4], 1, 7),
            (c[4], c[5], 6, 0),
        ]
        self.blocks = nn.Sequential(
            *[BasicBlock(i, o, 15, s, p, project=s != 1 or i != o) for i, o, s, p in plan]
        )

    def forward(self, wave: torch.Tensor, frames: int) -> torch.Tensor:
        """Return (B, frames, out_dim) features; other lengths are cropped or edge-padded."""
        features = self.blocks(wave.unsqueeze(1)).transpose(1, 2)
        if features.shape[1] >= frames:
            return features[:, :frames]
        # Off-by-one lengths only (audio a few samples short): repeat the last feature.
        pad = features[:, -1:].expand(-1, frames - features.shape[1], -1)
        return torch.cat([features, pad], dim=1)


class TemporalBlock(nn.Module):
    """Causal dilated TCN block with weight-normalised convs (Bai et al.), as the reference.

    ``conv_init`` "pytorch" leaves the convs at PyTorch's initialisation: the reference writes
    N(0, 0.01) into its weight-normed convs' ``weight``, which weight norm then recomputes from
    the untouched g and v at the first forward, so that is what it really trains from.
    "normal" writes N(0, 0.01) before weight norm, so that g and v carry it. The 1x1 shortcut
    is not weight-normed, and its N(0, 0.01) applies in both (as in the reference).
    """

    def __init__(
        self,
        in_channels: int,
        out_channels: int,
        kernel: int,
        dilation: int,
        dropout: float,
        *,
        conv_init: str = "pytorch",
    ) -> None:
        super().__init__()
        self.chomp = (kernel - 1) * dilation
        self.conv1 = self._conv(in_channels, out_channels, kernel, dilation, conv_init)
        self.conv2 = self._conv(out_channels, out_channels, kernel, dilation, conv_init)
        self.dropout = nn.Dropout(dropout)
        self.relu = nn.ReLU()
        self.shortcut = (
            nn.Conv1d(in_channels, out_channels, 1) if in_channels != out_channels else None
        )
        if self.shortcut is not None:
            self.shortcut.weight.data.normal_(0, 0.01)

    def _conv(self, i: int, o: int, kernel: int, dilation: int, conv_init: str) -> nn.Module:
        conv = nn.Conv1d(i, o, kernel, padding=self.chomp, dilation=dilation)
        if conv_init == "normal":
            conv.weight.data.normal_(0, 0.01)
        elif conv_init != "pytorch":
            raise ValueError(f"unknown text conv initialisation {conv_init!r}")
        return weight_norm(conv)

    def _causal(self, conv: nn.Module, x: torch.Tensor) -> torch.Tensor:
        y = conv(x)
        return y[:, :, : -self.chomp] if self.chomp else y

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Return the (B, out_channels, T) output of a (B, in_channels, T) input."""
        y = self.dropout(self.relu(self._causal(self.conv1, x)))
        y = self.dropout(self.relu(self._causal(self.conv2, y)))
        return self.relu(y + (x if self.shortcut is None else self.shortcut(x)))


class TextEncoder(nn.Module):
    """Word vectors (B, T, word_dims) -> TCN -> linear -> (B, T, word_f)."""

    def __init__(self, config: CamnConfig) -> None:
        super().__init__()
        blocks = []
        for level in range(config.text_layers):
            i = config.word_dims if level == 0 else config.text_channels
            blocks.append(
                TemporalBlock(
                    i,
                    config.text_channels,
                    config.text_kernel,
                    2**level,
                    config.dropout,
                    conv_init=config.text_conv_init,
                )
            )
        self.tcn = nn.Sequential(*blocks)
        self.project = nn.Linear(config.text_channels, config.word_f)
        self.project.weight.data.normal_(0, 0.01)
        self.project.bias.data.zero_()

    def forward(self, vectors: torch.Tensor) -> torch.Tensor:
        """Return the (B, T, word_f) text features."""
        return self.project(self.tcn(vectors.transpose(1, 2)).transpose(1, 2))


class EmotionEncoder(nn.Module):
    """Emotion ids (B, T) -> embedding -> linear -> 4 temporal convs (k9) -> (B, T, emotion_f)."""

    def __init__(self, config: CamnConfig) -> None:
        super().__init__()
        f = config.emotion_f
        self.embedding = nn.Embedding(config.emotions, f)
        self.linear = nn.Linear(f, f)
        widths = (f, *config.emotion_tail_channels, f)
        layers: list[nn.Module] = []
        for i, o in zip(widths[:-1], widths[1:], strict=True):
            layers += [nn.Conv1d(i, o, 9, padding=4), nn.BatchNorm1d(o), nn.LeakyReLU(0.3)]
        self.tail = nn.Sequential(*layers)

    def forward(self, emotion: torch.Tensor) -> torch.Tensor:
        """Return the (B, T, emotion_f) emotion features."""
        x = self.linear(self.embedding(emotion))
        return self.tail(x.transpose(1, 2)).transpose(1, 2)


def _face_encoder(config: CamnConfig) -> nn.Sequential:
    half, f = config.facial_f // 2, config.facial_f
    return nn.Sequential(
        BasicBlock(config.facial_dims, half, 7, 1, 3, project=True),
        BasicBlock(half, half, 3, 1, 1, project=True),
        BasicBlock(half, half, 3, 1, 1),
        BasicBlock(half, f, 3, 1, 1, project=True),
    )


def _mlp(i: int, hidden: int, o: int, *, final_activation: bool) -> nn.Sequential:
    layers: list[nn.Module] = [nn.Linear(i, hidden), nn.LeakyReLU(0.1), nn.Linear(hidden, o)]
    if final_activation:
        layers.append(nn.LeakyReLU(0.1))
    return nn.Sequential(*layers)


def _bilstm(i: int, config: CamnConfig) -> nn.LSTM:
    return nn.LSTM(
        i,
        config.hidden_size,
        num_layers=config.n_layers,
        batch_first=True,
        bidirectional=True,
        dropout=config.dropout if config.n_layers > 1 else 0.0,
    )


class CaMN(nn.Module):
    """Cascaded Motion Network: seed poses + audio/text/face/speaker/emotion -> (B, T, 141)."""

    def __init__(self, config: CamnConfig) -> None:
        super().__init__()
        self.config = config
        c = config
        self.audio_encoder = WavEncoder(c.audio_channels, c.audio_f) if c.use_audio else None
        self.face_encoder = _face_encoder(c) if c.use_face else None
        self.word_embedding = nn.Embedding(c.vocab_size, c.word_dims) if c.use_text else None
        self.embedding_dropout = nn.Dropout(c.embedding_dropout)
        self.text_encoder = TextEncoder(c) if c.use_text else None
        self.speaker_encoder = (
            nn.Sequential(
                nn.Embedding(c.speakers, c.speaker_f),
                nn.Linear(c.speaker_f, c.speaker_f),
                nn.LeakyReLU(0.1),
            )
            if c.use_speaker
            else None
        )
        self.emotion_encoder = EmotionEncoder(c) if c.use_emotion else None

        context = (
            (c.speaker_f if c.use_speaker else 0)
            + (c.emotion_f if c.use_emotion else 0)
            + (c.word_f if c.use_text else 0)
        )
        self.audio_fusion = (
            _mlp(c.audio_f + context, c.fusion_hidden, c.audio_f, final_activation=True)
            if c.use_audio and c.fusion_cascade
            else None
        )
        face_context = context + (c.audio_f if c.use_audio else 0)
        self.face_fusion = (
            _mlp(c.facial_f + face_context, c.fusion_hidden, c.facial_f, final_activation=True)
            if c.use_face and c.fusion_cascade
            else None
        )
        self.decoder_in = (
            c.pose_dims
            + 1
            + context
            + (c.audio_f if c.use_audio else 0)
            + (c.facial_f if c.use_face else 0)
        )
        self.body_lstm = _bilstm(self.decoder_in, c)
        self.body_out = _mlp(c.hidden_size, c.out_hidden, BODY_DIMS, final_activation=False)
        self.hands_lstm = _bilstm(self.decoder_in + (BODY_DIMS if c.body_to_hands else 0), c)
        self.hands_out = _mlp(c.hidden_size, c.out_hidden, HAND_DIMS, final_activation=False)
        self.register_buffer("output_order", _output_permutation(), persistent=False)

    def forward(
        self,
        seed: torch.Tensor,
        audio: torch.Tensor | None = None,
        facial: torch.Tensor | None = None,
        words: torch.Tensor | None = None,
        speaker: torch.Tensor | None = None,
        emotion: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Return (B, T, 141) normalised poses.

        ``seed`` is (B, T, 142): normalised poses in the seed frames, zeros elsewhere, and a last
        column flagging the seed frames. audio (B, S) raw wave, facial (B, T, 51), words (B, T)
        ids, speaker (B,) ids, emotion (B, T) ids; inputs of removed branches are ignored.
        """
        batch, frames = seed.shape[:2]
        context: list[torch.Tensor] = []
        if self.speaker_encoder is not None:
            spk = self.speaker_encoder(_required(speaker, "speaker").reshape(batch))
            context.append(spk[:, None].expand(-1, frames, -1))
        if self.emotion_encoder is not None:
            context.append(self.emotion_encoder(_required(emotion, "emotion")))
        if self.text_encoder is not None:
            vectors = self.embedding_dropout(self.word_embedding(_required(words, "words")))
            context.append(self.text_encoder(vectors))
        parts = [seed, *context]
        audio_feat = None
        if self.audio_encoder is not None:
            audio_feat = self.audio_encoder(_required(audio, "audio"), frames)
            if self.audio_fusion is not None:
                audio_feat = self.audio_fusion(torch.cat([audio_feat, *context], dim=2))
            parts.append(audio_feat)
        if self.face_encoder is not None:
            face = self.face_encoder(_required(facial, "facial").transpose(1, 2)).transpose(1, 2)
            if self.face_fusion is not None:
                extra = [] if audio_feat is None else [audio_feat]
                face = self.face_fusion(torch.cat([face, *extra, *context], dim=2))
            parts.append(face)
        x = torch.cat(parts, dim=2)
        body = self.body_out(self._summed(self.body_lstm, x))
        hands_in = torch.cat([x, body], dim=2) if self.config.body_to_hands else x
        hands = self.hands_out(self._summed(self.hands_lstm, hands_in))
        return torch.cat([body, hands], dim=2)[:, :, self.output_order]

    def _summed(self, lstm: nn.LSTM, x: torch.Tensor) -> torch.Tensor:
        if x.is_cuda:
            lstm.flatten_parameters()
        out, _ = lstm(x)
        h = self.config.hidden_size
        # The reference sums the two directions rather than concatenating them.
        return out[:, :, :h] + out[:, :, h:]


def _required(value: torch.Tensor | None, name: str) -> torch.Tensor:
    if value is None:
        raise ValueError(f"the model has a {name} branch but no {name} input was given")
    return value


def parameter_count(module: nn.Module | None) -> int:
    """Return the number of parameters of ``module`` (0 for None)."""
    return 0 if module is None else sum(p.numel() for p in module.parameters())


def parameter_breakdown(model: CaMN) -> list[tuple[str, int]]:
    """Return (module, parameters) rows, the fusion MLPs last; absent modules count 0."""
    rows = [
        ("WavEncoder", model.audio_encoder),
        ("Face encoder", model.face_encoder),
        ("Word embedding", model.word_embedding),
        ("Text TCN + Linear", model.text_encoder),
        ("Speaker emb", model.speaker_encoder),
        ("Emotion emb + conv tail", model.emotion_encoder),
        ("Body BiLSTM", model.body_lstm),
        ("Body MLP", model.body_out),
        ("Hands BiLSTM", model.hands_lstm),
        ("Hands MLP", model.hands_out),
        ("Audio fusion MLP", model.audio_fusion),
        ("Face fusion MLP", model.face_fusion),
    ]
    return [(name, parameter_count(module)) for name, module in rows]
