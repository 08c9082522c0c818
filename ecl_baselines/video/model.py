"""``VideoQA``: frames [B, T, 3, S, S] (uint8) and question embeddings [B, E] -> logits
of the exist head (no, yes) and the count head (0, 1, 2, 3+).

Each frame goes through the same small CNN (four stride-2 3x3 conv stages, batch norm,
ReLU, global average pooling); a temporal 1-D convolution (kernel 3) mixes neighbouring
frames and the clip is pooled by mean and max over time (C3D's spatio-temporal pooling,
factored). The pooled video and the projected question are fused by a product and a
concatenation, then an MLP and the two heads.

Example:
    >>> import torch
    >>> from ecl_baselines.video.config import VideoConfig
    >>> m = VideoQA(VideoConfig(image_size=32, frames=4), question_dim=8)
    >>> e, c = m(torch.zeros(2, 4, 3, 32, 32, dtype=torch.uint8), torch.zeros(2, 8))
    >>> tuple(e.shape), tuple(c.shape)
    ((2, 2), (2, 4))
"""

from __future__ import annotations

import torch
from torch import nn

from ecl_baselines.video.config import VideoConfig

ARCH = "cnn2d-temporal-v1"


class VideoQA(nn.Module):
    def __init__(self, config: VideoConfig, question_dim: int = 384):
        super().__init__()
        self.config = config
        layers, c_in = [], 3
        for w in config.widths:
            layers += [nn.Conv2d(c_in, int(w), 3, stride=2, padding=1, bias=False),
                       nn.BatchNorm2d(int(w)), nn.ReLU(inplace=True)]
            c_in = int(w)
        self.cnn = nn.Sequential(*layers, nn.AdaptiveAvgPool2d(1), nn.Flatten())
        self.temporal = nn.Sequential(nn.Conv1d(c_in, c_in, 3, padding=1), nn.ReLU())
        h = int(config.hidden)
        self.video = nn.Linear(2 * c_in, h)
        self.question = nn.Linear(int(question_dim), h)
        self.mlp = nn.Sequential(nn.ReLU(), nn.Dropout(config.dropout), nn.Linear(3 * h, h),
                                 nn.ReLU(), nn.Dropout(config.dropout))
        self.exist_head = nn.Linear(h, 2)
        self.count_head = nn.Linear(h, 4)
        self.register_buffer("mean", torch.tensor([0.5, 0.5, 0.5]).view(1, 3, 1, 1))
        self.register_buffer("std", torch.tensor([0.25, 0.25, 0.25]).view(1, 3, 1, 1))

    def forward(self, frames: torch.Tensor, question: torch.Tensor):
        b, t = frames.shape[:2]
        x = frames.reshape(b * t, *frames.shape[2:]).float() / 255.0
        f = self.cnn((x - self.mean) / self.std).reshape(b, t, -1).transpose(1, 2)
        f = self.temporal(f)
        v = self.video(torch.cat([f.mean(2), f.amax(2)], dim=1))
        q = self.question(question)
        z = self.mlp(torch.cat([v, q, v * q], dim=1))
        return self.exist_head(z), self.count_head(z)
