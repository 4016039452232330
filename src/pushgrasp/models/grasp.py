"""The grasp agent's networks (paper §2.2), small enough for ≤ 5 ms per decision on one CPU thread.

* :class:`PositionNet` — fully convolutional: heightmap (B, 1, 100, 100) → one score per pixel
  (B, 100, 100). A small encoder (a full-resolution conv, stride-2 convs to 50×50 and 25×25, two
  context convs at 25×25, upsampled and joined with the 50×50 features) feeds the paper's "two
  lightweight convolutional layers on the feature map"; the second of those emits 4 channels
  that a pixel shuffle turns back into full resolution, so every pixel has its own score.
  Pretraining reads the scores as softmax logits over pixels; RL reads
  ``sigmoid(score)`` as the probability that a grasp there succeeds (both at once, see
  train/pretrain.py), and the greedy pixel is the argmax either way.
* :class:`AngleActor` — CNN on the 24×24 patch centred on the chosen pixel → unit vector
  [sin2θ, cos2θ] (θ and θ + π share one code).
* :class:`AngleCritic` — twin Q(patch, code) heads (TD3); each ends in a sigmoid because every
  angle reward lies in [0, 1].

Heightmap normalization lives only in :func:`normalize_heights` (divide by HEIGHT_SCALE = 0.1 m,
so a pile of two 5 cm blocks maps to ≈ 1).
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

HEIGHT_SCALE = 0.1
"""Metres that map to 1.0 at the network input."""


def normalize_heights(h) -> torch.Tensor:
    """Heights in metres (numpy or tensor, any shape) → float32 network input."""
    t = torch.as_tensor(np.asarray(h, dtype=np.float32)) if not torch.is_tensor(h) else h.float()
    return t / HEIGHT_SCALE


class PositionNet(nn.Module):
    def __init__(self, width: int = 32):
        super().__init__()
        w = width
        self.stem = nn.Conv2d(1, 8, 3, padding=1)                      # 100×100
        self.down1 = nn.Conv2d(8, 16, 3, stride=2, padding=1)          # 50×50
        self.down2 = nn.Conv2d(16, w, 3, stride=2, padding=1)          # 25×25
        self.ctx1 = nn.Conv2d(w, w, 3, padding=1)
        self.ctx2 = nn.Conv2d(w, w, 3, padding=1)
        # the two lightweight layers on the (50×50, context + local) feature map
        self.head1 = nn.Conv2d(w + 16, w, 1)
        self.head2 = nn.Conv2d(w, 4, 3, padding=1)
        self.shuffle = nn.PixelShuffle(2)

    def forward(self, hm: torch.Tensor) -> torch.Tensor:
        """hm: (B, 1, H, W) normalized heights, H and W multiples of 4 → (B, H, W) scores."""
        x = F.relu(self.stem(hm))
        d = F.relu(self.down1(x))
        c = F.relu(self.down2(d))
        c = F.relu(self.ctx1(c))
        c = F.relu(self.ctx2(c))
        u = F.interpolate(c, size=d.shape[-2:], mode="nearest")
        h = F.relu(self.head1(torch.cat([u, d], dim=1)))
        return self.shuffle(self.head2(h))[:, 0]


class PatchEncoder(nn.Module):
    """24×24 patch → feature vector (three conv + pool stages)."""

    def __init__(self, width: int = 16, out: int = 64):
        super().__init__()
        w = width
        self.convs = nn.Sequential(
            nn.Conv2d(1, w, 3, padding=1), nn.ReLU(), nn.MaxPool2d(2),          # 12
            nn.Conv2d(w, 2 * w, 3, padding=1), nn.ReLU(), nn.MaxPool2d(2),      # 6
            nn.Conv2d(2 * w, 2 * w, 3, padding=1), nn.ReLU(), nn.MaxPool2d(2),  # 3
            nn.Flatten())
        self.fc = nn.Linear(2 * w * 9, out)
        self.out_dim = out

    def forward(self, patch: torch.Tensor) -> torch.Tensor:
        return F.relu(self.fc(self.convs(patch)))


class AngleActor(nn.Module):
    def __init__(self, width: int = 16, hidden: int = 64):
        super().__init__()
        self.enc = PatchEncoder(width, hidden)
        self.out = nn.Linear(hidden, 2)

    def forward(self, patch: torch.Tensor) -> torch.Tensor:
        """patch: (B, 1, 24, 24) normalized heights → (B, 2) unit [sin2θ, cos2θ]."""
        return F.normalize(self.out(self.enc(patch)), dim=-1, eps=1e-6)

    def raw(self, patch: torch.Tensor) -> torch.Tensor:
        """Unnormalized output (the regression loss of pretraining uses it)."""
        return self.out(self.enc(patch))


def angle_features(code: torch.Tensor) -> torch.Tensor:
    """[sin2θ, cos2θ] → [sin2θ, cos2θ, sin4θ, cos4θ] (the second harmonic lets Q express the
    near-π/2 symmetry of square blocks)."""
    s, c = code[..., 0:1], code[..., 1:2]
    return torch.cat([s, c, 2 * s * c, c * c - s * s], dim=-1)


class QHead(nn.Module):
    """Q(patch, code) = sigmoid(MLP([f(patch), φ(code)]) + (W f(patch))·φ(code)): an MLP plus a
    patch-dependent Fourier series in θ, which learns the angle dependence far faster."""

    def __init__(self, width: int, hidden: int):
        super().__init__()
        self.enc = PatchEncoder(width, hidden)
        self.fc1 = nn.Linear(hidden + 4, hidden)
        self.fc2 = nn.Linear(hidden, 1)
        self.bilinear = nn.Linear(hidden, 4)

    def forward(self, patch, code):
        f = self.enc(patch)
        phi = angle_features(code)
        x = torch.cat([f, phi], dim=-1)
        logit = self.fc2(F.relu(self.fc1(x)))[:, 0] + (self.bilinear(f) * phi).sum(-1)
        return torch.sigmoid(logit)


class AngleCritic(nn.Module):
    """Twin critics Q1, Q2 (TD3); `forward` returns both, `q` returns min(Q1, Q2)."""

    def __init__(self, width: int = 16, hidden: int = 64):
        super().__init__()
        self.q1 = QHead(width, hidden)
        self.q2 = QHead(width, hidden)

    def forward(self, patch, code):
        return self.q1(patch, code), self.q2(patch, code)

    def q(self, patch, code):
        a, b = self(patch, code)
        return torch.minimum(a, b)


class GraspNets(nn.Module):
    """The three networks of the grasp agent under one state dict (position., actor., critic.)."""

    def __init__(self):
        super().__init__()
        self.position = PositionNet()
        self.actor = AngleActor()
        self.critic = AngleCritic()
