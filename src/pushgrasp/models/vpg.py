"""VPG's two fully convolutional Q networks (Zeng et al., IROS 2018), one per primitive.

The rotation convention, the input channels and the trunk are described in
:mod:`pushgrasp.baselines.vpg.policy`, the policy that acts on these networks' Q maps.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from pushgrasp.config import GRASP, PUSH  # noqa: F401  (the primitives' Q maps are keyed by these)
from pushgrasp.models.grasp import normalize_heights

NUM_ROTATIONS = 16
PADDED = 144
"""Side of the zero-padded map the networks see (≥ 100·√2, multiple of 4)."""


def rotation_yaw(k: int | np.ndarray, num_rotations: int = NUM_ROTATIONS):
    """World yaw ψ_k = k·2π/R of rotation index k."""
    return np.asarray(k) * (2 * np.pi / num_rotations)


def _rotation_matrices(yaws: torch.Tensor) -> torch.Tensor:
    """(R, 2, 3) affine_grid matrices sampling the input at M(ψ)·q, where M(ψ) is the world
    rotation R(ψ) written in image coordinates (u = column = +x, v = row = −y)."""
    c, s = torch.cos(yaws), torch.sin(yaws)
    z = torch.zeros_like(c)
    return torch.stack([torch.stack([c, s, z], -1), torch.stack([-s, c, z], -1)], 1)


def rotate_maps(x: torch.Tensor, yaws: torch.Tensor) -> torch.Tensor:
    """Resample square maps x (R, C, N, N): out_k(q) = x_k(R(ψ_k)·q), q about the centre.

    With ψ_k the input of network pass k is the scene turned by −ψ_k; with −ψ_k an output is
    turned back. Outside the map reads as 0 (table height)."""
    theta = _rotation_matrices(yaws.to(x.dtype))
    grid = F.affine_grid(theta, list(x.shape), align_corners=False)
    return F.grid_sample(x, grid, mode="bilinear", padding_mode="zeros", align_corners=False)


class QTrunk(nn.Module):
    """One primitive's fully convolutional Q network on the canonical (rotated) map."""

    def __init__(self, width: int = 24, in_channels: int = 1):
        super().__init__()
        w = width
        self.conv1 = nn.Conv2d(in_channels, 16, 5, stride=2, padding=2)
        self.conv2 = nn.Conv2d(16, w, 3, stride=2, padding=1)
        self.conv3 = nn.Conv2d(w, w, 3, padding=1)
        self.conv4 = nn.Conv2d(w, w, 3, padding=2, dilation=2)
        self.head1 = nn.Conv2d(w, w, 1)
        self.head2 = nn.Conv2d(w, 1, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, C, N, N) → (B, 1, N/4, N/4) Q values at quarter resolution, N a multiple of 4."""
        h = F.relu(self.conv1(x))
        h = F.relu(self.conv2(h))
        h = F.relu(self.conv3(h))
        h = F.relu(self.conv4(h))
        return self.head2(F.relu(self.head1(h)))


class VPGNets(nn.Module):
    """Push and grasp Q networks under one state dict (push., grasp.)."""

    def __init__(self, width: int = 24, num_rotations: int = NUM_ROTATIONS, size: int = 100):
        super().__init__()
        self.push = QTrunk(width)
        self.grasp = QTrunk(width)
        self.num_rotations = num_rotations
        self.size = size
        self.pad = (PADDED - size) // 2

    def _prepare(self, hm) -> torch.Tensor:
        t = normalize_heights(hm)
        if t.dim() == 2:
            t = t[None, None]
        elif t.dim() == 3:
            t = t[:, None]
        return F.pad(t, (self.pad,) * 4)

    def q_maps(self, hm, rotations=None, primitives=(PUSH, GRASP)) -> dict[int, torch.Tensor]:
        """Q maps of one heightmap (metres, (N, N)) at the given rotation indices (default all):
        {primitive: (len(rotations), N, N) tensor}, already rotated back to the world frame."""
        rot = torch.arange(self.num_rotations) if rotations is None else torch.as_tensor(rotations)
        yaws = torch.as_tensor(rotation_yaw(rot.numpy(), self.num_rotations), dtype=torch.float32)
        x = self._prepare(hm)
        x = rotate_maps(x.expand(len(rot), -1, -1, -1).contiguous(), yaws)
        out = {}
        p, n = self.pad, self.size
        for prim in primitives:
            net = self.grasp if prim == GRASP else self.push
            # turn back at quarter resolution (cheap), then VPG's bilinear upsampling
            q = rotate_maps(net(x), -yaws)
            q = F.interpolate(q, size=x.shape[-2:], mode="bilinear", align_corners=False)
            out[prim] = q[:, 0, p:p + n, p:p + n]
        return out

    def q_at(self, hm, primitive: int, rotation: int, pixel) -> torch.Tensor:
        """Differentiable Q of one action (for the training loss): a pass at one rotation."""
        q = self.q_maps(hm, [int(rotation)], primitives=(primitive,))[primitive]
        return q[0, int(pixel[0]), int(pixel[1])]
