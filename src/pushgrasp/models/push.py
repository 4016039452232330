"""The push agent (paper §2.2): the angle branch's structure, predicting a push direction.

The actor maps the 24×24 patch at the proposed grasp pixel to a unit [sinφ, cosφ] (no π
symmetry: a push along φ and along φ + π are different actions); twin critics score
Q(patch, [sinφ, cosφ]) ∈ [0, 1], the expected R_push (Eq. 3).
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from pushgrasp.geometry import decode_push_angle, encode_push_angle
from pushgrasp.models.grasp import AngleActor, AngleCritic, normalize_heights


class PushNets(nn.Module):
    """Push actor and twin critic under one state dict (actor., critic.)."""

    def __init__(self):
        super().__init__()
        self.actor = AngleActor()
        self.critic = AngleCritic()

    @torch.inference_mode()
    def direction(self, patch: np.ndarray) -> tuple[float, np.ndarray]:
        """Push direction φ (world yaw) and its code for one patch in metres."""
        code = self.actor(normalize_heights(patch)[None, None])[0].numpy().astype(np.float64)
        return float(decode_push_angle(code)), code

    @torch.inference_mode()
    def value(self, patch: np.ndarray, phi: float) -> float:
        code = torch.as_tensor(encode_push_angle(phi), dtype=torch.float32)[None]
        return float(self.critic.q(normalize_heights(patch)[None, None], code)[0])
