"""The reference's ConvDiscriminator (torch): 3 convs, a BiLSTM, a per-frame and a per-window linear.

Sizes as the reference (343,390 parameters in the ``beat`` config). It returns a logit
per window (the reference applies the sigmoid inside; the losses use log-sigmoid instead, which
is the same probability without overflow). The frame count of the last linear follows the
window length instead of the reference's hard-coded 28.
"""

from __future__ import annotations

import torch
from torch import nn

from core_model.camn.config import CamnConfig


class ConvDiscriminator(nn.Module):
    """(B, T, 141) normalised poses -> (B,) logits of "real"."""

    def __init__(self, config: CamnConfig) -> None:
        super().__init__()
        widths = (config.pose_dims, *config.d_channels)
        layers: list[nn.Module] = []
        for k, (i, o) in enumerate(zip(widths[:-1], widths[1:], strict=True)):
            layers.append(nn.Conv1d(i, o, 3))
            if k < len(widths) - 2:
                layers += [nn.BatchNorm1d(o), nn.LeakyReLU(0.1)]
        self.convs = nn.Sequential(*layers)
        self.hidden = config.d_hidden
        self.lstm = nn.LSTM(
            widths[-1],
            config.d_hidden,
            num_layers=config.d_layers,
            batch_first=True,
            bidirectional=True,
            dropout=0.3 if config.d_layers > 1 else 0.0,
        )
        self.frame_out = nn.Linear(config.d_hidden, 1)
        self.frames = config.window - 2 * len(config.d_channels)
        self.window_out = nn.Linear(self.frames, 1)

    def forward(self, poses: torch.Tensor) -> torch.Tensor:
        """Return one logit per window of (B, window, 141) poses."""
        feat = self.convs(poses.transpose(1, 2)).transpose(1, 2)
        if feat.is_cuda:
            self.lstm.flatten_parameters()
        out, _ = self.lstm(feat)
        out = out[:, :, : self.hidden] + out[:, :, self.hidden :]
        return self.window_out(self.frame_out(out).squeeze(2)).squeeze(1)
