"""TD3 for the angle branch (Fujimoto et al. 2018) and the per-pixel value update of the
position branch — the update rules only; rollouts live in train/grasp_rl.py.

Each grasp is a one-step decision scored by its own branch reward (paper §2.3), so the critic
target is ``y = r + γ·(1 − done)·min(Q1', Q2')(s', π'(s') + ε)`` with γ = 0 by default: a
contextual bandit, y = r. γ stays a field so the same update serves a multi-step variant; the
target networks, target policy smoothing and delayed actor updates are kept as in TD3 (with
γ = 0 the targets only matter for the actor's Polyak copy).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import NamedTuple

import torch
from torch.nn import functional as F


@dataclass
class TD3Config:
    gamma: float = 0.0
    """Discount; 0 treats every grasp as a one-step bandit (critic target = R_ang)."""
    tau: float = 0.005
    """Polyak factor: target ← (1 − τ)·target + τ·online after every actor update."""
    policy_noise: float = 0.1
    """Std of the target policy smoothing noise added to the target actor's code."""
    noise_clip: float = 0.25
    policy_delay: int = 2
    """Critic updates per actor (and target) update."""
    actor_lr: float = 1e-4
    critic_lr: float = 5e-4
    bc_weight: float = 0.5
    """Weight of an MSE term to the oracle's angle code on dataset patches (TD3+BC style), which
    keeps the actor near its pretraining while Q is still being learnt; 0 disables it."""


class AngleBatch(NamedTuple):
    patch: torch.Tensor        # (B, 1, 24, 24) normalized heights
    code: torch.Tensor         # (B, 2) executed [sin2θ, cos2θ]
    reward: torch.Tensor       # (B,) R_ang
    next_patch: torch.Tensor   # (B, 1, 24, 24)
    done: torch.Tensor         # (B,) 1.0 if the episode ended after this grasp


class TD3:
    """Holds the actor, twin critic, their target copies and optimizers."""

    def __init__(self, actor, critic, cfg: TD3Config):
        self.cfg = cfg
        self.actor, self.critic = actor, critic
        self.actor_target = copy.deepcopy(actor).requires_grad_(False)
        self.critic_target = copy.deepcopy(critic).requires_grad_(False)
        self.actor_opt = torch.optim.Adam(actor.parameters(), lr=cfg.actor_lr)
        self.critic_opt = torch.optim.Adam(critic.parameters(), lr=cfg.critic_lr)
        self.updates = 0

    def update(self, b: AngleBatch, bc: tuple | None = None) -> dict:
        """One TD3 step on batch b; bc = (patches, oracle codes) for the optional BC term."""
        cfg = self.cfg
        with torch.no_grad():
            noise = (torch.randn_like(b.code) * cfg.policy_noise).clamp(-cfg.noise_clip,
                                                                         cfg.noise_clip)
            next_code = F.normalize(self.actor_target(b.next_patch) + noise, dim=-1)
            q_next = torch.minimum(*self.critic_target(b.next_patch, next_code))
            y = b.reward + cfg.gamma * (1.0 - b.done) * q_next
        q1, q2 = self.critic(b.patch, b.code)
        critic_loss = F.mse_loss(q1, y) + F.mse_loss(q2, y)
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()
        self.updates += 1
        out = {"critic_loss": critic_loss.item(), "q_mean": q1.mean().item()}
        if self.updates % cfg.policy_delay == 0:
            actor_loss = -self.critic.q1(b.patch, self.actor(b.patch)).mean()
            if bc is not None and cfg.bc_weight > 0:
                actor_loss = actor_loss + cfg.bc_weight * F.mse_loss(self.actor.raw(bc[0]), bc[1])
            self.actor_opt.zero_grad(set_to_none=True)
            actor_loss.backward()
            self.actor_opt.step()
            polyak(self.actor, self.actor_target, cfg.tau)
            polyak(self.critic, self.critic_target, cfg.tau)
            out["actor_loss"] = actor_loss.item()
        return out

    def modules(self, online: torch.nn.Module) -> torch.nn.ModuleDict:
        """online nets plus the target copies, as one module for a safetensors checkpoint."""
        return torch.nn.ModuleDict({"online": online, "actor_target": self.actor_target,
                                    "critic_target": self.critic_target})

    def optimizer_state(self) -> dict:
        """Optimizer states and update count (the targets live in `modules`)."""
        return {"actor_opt": self.actor_opt.state_dict(),
                "critic_opt": self.critic_opt.state_dict(), "updates": self.updates}

    def load_optimizer_state(self, ck) -> None:
        """Restore from a loaded checkpoint (train/checkpoint.Checkpoint): missing keys and
        states that do not fit are one-line ValueErrors."""
        from pushgrasp.train.checkpoint import load_optimizer

        load_optimizer(self.actor_opt, ck["actor_opt"], "actor_opt")
        load_optimizer(self.critic_opt, ck["critic_opt"], "critic_opt")
        self.updates = int(ck["updates"])


@torch.no_grad()
def polyak(online: torch.nn.Module, target: torch.nn.Module, tau: float) -> None:
    for p, tp in zip(online.parameters(), target.parameters()):
        tp.mul_(1.0 - tau).add_(p, alpha=tau)


def position_update(net, opt, hm: torch.Tensor, pixel: torch.Tensor, r_pos: torch.Tensor,
                    bc: tuple | None = None, bc_weight: float = 0.0) -> dict:
    """Per-pixel value regression: BCE of sigmoid(score at the executed pixel) to R_pos ∈ [0, 1].

    hm (B, 1, H, W) normalized, pixel (B, 2) long, r_pos (B,). bc = (heightmaps, soft targets,
    masks) adds the pretraining cross-entropy with weight bc_weight.
    """
    scores = net(hm)
    idx = torch.arange(len(pixel))
    s = scores[idx, pixel[:, 0], pixel[:, 1]]
    loss = F.binary_cross_entropy_with_logits(s, r_pos)
    out = {"position_loss": loss.item(), "position_value": torch.sigmoid(s).mean().item()}
    if bc is not None and bc_weight > 0:
        bhm, target, mask = bc
        logits = net(bhm).masked_fill(~mask, -1e4).flatten(1)
        ce = -(target.flatten(1) * F.log_softmax(logits, dim=1)).sum(1).mean()
        loss = loss + bc_weight * ce
        out["position_bc_ce"] = ce.item()
    opt.zero_grad(set_to_none=True)
    loss.backward()
    opt.step()
    return out
