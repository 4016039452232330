"""VPG — Visual Pushing for Grasping (Zeng et al., IROS 2018), re-implemented in this simulator.

The policy over the Q networks of :mod:`pushgrasp.models.vpg`.

Two fully convolutional Q networks, one per primitive, map the heightmap to a dense map of
Q values; each is evaluated at ``NUM_ROTATIONS`` = 16 orientations (22.5° apart) by rotating
the *input*, so the network only ever scores one canonical action, and rotating its output
back. The action is the argmax over primitive × rotation × pixel.

Rotation convention (tested in tests/test_vpg.py)
    Rotation k stands for the world yaw ψ_k = k·π/8 (counter-clockwise from +x, geometry.py).
    The network sees the heightmap resampled as I_k(q) = H(R(ψ_k)·q) (q in world coordinates
    about the workspace centre), i.e. the scene turned by −ψ_k, so world direction ψ_k lies
    along the image's +column axis (+x). In that canonical frame a grasp closes its fingers
    along +x and a push travels towards +x. The output is resampled back with R(−ψ_k), so
    map k, pixel p scores "grasp at p with closing yaw ψ_k" (mod π: k and k + 8 are the same
    grasp) or "push from p along ψ_k". Resampling uses ``affine_grid``/``grid_sample``
    (bilinear) on a zero-padded 144 × 144 map (≥ 100·√2, so no corner of the workspace is
    cut off by a rotation).

Input channels
    Depth only: the normalized heightmap (``models.grasp.normalize_heights``). VPG used colour and
    depth; here the observation holds only the heightmap (the colour image is a rendering of
    the same boxes, carrying block identity but no geometry), so depth-only is used.

Trunk
    VPG used an ImageNet-pretrained DenseNet-121 per primitive. That is unavailable offline and
    far too slow for 2-core CPU training (≈ 3 GFLOP per rotation); each Q net here is a small
    fully convolutional trunk trained from scratch: conv 5×5/2 (16) → conv 3×3/2 (24) → conv
    3×3 (24) → dilated conv 3×3, d = 2 (24) at 1/4 resolution (receptive field ≈ 33 px =
    16.5 cm, more than a gripper span), then VPG's head of two 1×1 convs and bilinear
    upsampling (×4) back to full resolution (the turn back is done on the quarter-resolution
    map, before upsampling, which is cheaper). Width 24 keeps one decision (16 rotations × 2
    nets, batched over rotations) near 70 ms on one CPU thread. Batch norm is left out:
    training backpropagates single samples (VPG's batch of one), where batch statistics are
    meaningless.

Candidate pixels (a documented deviation, shared with our grasp agent)
    Grasps are taken only at pixels higher than ``OCCUPIED_HEIGHT`` and pushes only start
    within ``PUSH_REACH_PX`` of one (VPG scored empty table as well and had to learn not to).
    After a failed grasp its neighbourhood is avoided until the scene changes, as in our grasp
    agent, and likewise the start of a push that changed nothing (``changed_pixels`` at most
    ``CHANGE_PIXELS``) — a greedy policy on an unchanged heightmap would otherwise repeat the
    same failure until the episode's action cap (VPG instead kept training at test time).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch.nn import functional as F

from pushgrasp.agents.base import make_action
from pushgrasp.agents.memory import FailureMemory, avoid_each
from pushgrasp.config import CHANGE_HEIGHT, OCCUPIED_HEIGHT
from pushgrasp.models.vpg import (  # noqa: F401  (re-exported: the policy's public names)
    GRASP,
    NUM_ROTATIONS,
    PUSH,
    VPGNets,
    rotate_maps,
    rotation_yaw,
)

PUSH_REACH_PX = 8
"""Pushes start within this many pixels (4 cm) of a block pixel."""
CHANGE_PIXELS = 48
"""Changed pixels above which the scene changed: VPG's 300 pixels on its 2 mm heightmap are
12 cm²; the same area on our 5 mm pixels is 300·(2/5)² = 48 pixels."""


def changed_pixels(before: np.ndarray, after: np.ndarray, min_diff: float = CHANGE_HEIGHT,
                   max_diff: float = 0.3) -> int:
    """Number of heightmap pixels whose height moved by more than min_diff (and less than
    max_diff, VPG's filter against depth-sensor outliers)."""
    d = np.abs(np.asarray(after, dtype=np.float64) - np.asarray(before, dtype=np.float64))
    d[~np.isfinite(d)] = 0
    return int(((d > min_diff) & (d < max_diff)).sum())


def scene_changed(before, after, grasp_success: bool = False, min_diff: float = CHANGE_HEIGHT,
                  threshold: int = CHANGE_PIXELS) -> bool:
    """VPG's change detection: more than `threshold` changed pixels, or a successful grasp."""
    return bool(grasp_success) or changed_pixels(before, after, min_diff) > threshold


def grasp_angle(k: int, num_rotations: int = NUM_ROTATIONS) -> float:
    """Closing-axis yaw of a grasp chosen at rotation k, wrapped to [-π/2, π/2)."""
    a = float(rotation_yaw(k, num_rotations))
    return float((a + np.pi / 2) % np.pi - np.pi / 2)


def push_angle(k: int, num_rotations: int = NUM_ROTATIONS) -> float:
    """Direction of a push chosen at rotation k, wrapped to [-π, π)."""
    a = float(rotation_yaw(k, num_rotations))
    return float((a + np.pi) % (2 * np.pi) - np.pi)


def candidate_masks(hm: np.ndarray, failed=(), avoid_radius: int = 2,
                    failed_pushes=()) -> dict[int, np.ndarray]:
    """Where grasps (on blocks) and pushes (near blocks) may be placed; all pixels on an empty
    map. Pixels within avoid_radius of a failed grasp (of a push start that changed nothing)
    are taken out of the grasp (push) candidates while anything is left."""
    occ = hm > OCCUPIED_HEIGHT
    if not occ.any():
        full = np.ones(hm.shape, dtype=bool)
        return {GRASP: full, PUSH: full}
    grasp = avoid_each(occ, failed, avoid_radius)
    t = torch.as_tensor(occ, dtype=torch.float32)[None, None]
    k = 2 * PUSH_REACH_PX + 1
    near = F.max_pool2d(t, k, stride=1, padding=PUSH_REACH_PX)[0, 0].numpy() > 0
    return {GRASP: grasp, PUSH: avoid_each(near, failed_pushes, avoid_radius)}


def best_action(q: dict[int, np.ndarray], masks: dict[int, np.ndarray],
                primitives=(PUSH, GRASP)) -> tuple[int, int, np.ndarray, float]:
    """(primitive, rotation, pixel (row, col), Q) of the masked argmax over the allowed
    primitives; ties go to the earlier primitive in `primitives`."""
    best = None
    for prim in primitives:
        m = np.where(masks[prim][None], q[prim], -np.inf)
        flat = int(np.argmax(m))
        value = float(m.ravel()[flat])
        if best is None or value > best[3]:
            k, r, c = np.unravel_index(flat, m.shape)
            best = (prim, int(k), np.array([r, c], dtype=np.int64), value)
    return best


def action_of(primitive: int, rotation: int, pixel, num_rotations: int = NUM_ROTATIONS) -> dict:
    """The env action of a (primitive, rotation, pixel) choice."""
    angle = (grasp_angle(rotation, num_rotations) if primitive == GRASP
             else push_angle(rotation, num_rotations))
    return make_action(primitive, pixel, angle)


@dataclass(frozen=True)
class VPGDecision:
    """One greedy VPG decision: the masked argmax over primitive × rotation × pixel."""

    primitive: int
    """GRASP (0) or PUSH (1)."""
    rotation: int
    """Rotation index k (world yaw k·2π/NUM_ROTATIONS)."""
    pixel: np.ndarray
    """(row, col) int64 heightmap pixel."""
    q: float
    """The Q value of the chosen action."""
    maps: dict
    """{primitive: (NUM_ROTATIONS, N, N) Q maps} the choice was made on."""

    def summary(self) -> dict:
        """The decision as the dict kept in ``last_decision`` (no maps)."""
        return {"primitive": self.primitive, "rotation": self.rotation, "pixel": self.pixel,
                "q": self.q}


class VPGPolicy:
    """Greedy VPG (or VPG grasp-only, which never pushes) over the shipped Q networks."""

    def __init__(self, nets: VPGNets | None = None, weights=None, grasp_only: bool = False,
                 name: str = "vpg", avoid_failed: bool = True, avoid_radius: int = 2):
        from pushgrasp.weights import load_weights

        self.nets = nets if nets is not None else VPGNets()
        if weights is not None:
            load_weights(self.nets, weights)
        self.nets.eval()
        self.grasp_only = bool(grasp_only)
        self.name = name
        self.avoid_failed, self.avoid_radius = avoid_failed, avoid_radius
        self.failed = FailureMemory()
        """Pixels of failed grasps since the scene last changed."""
        self.failed_pushes = FailureMemory()
        """Start pixels of pushes that changed nothing since the scene last changed."""
        self._last_hm: np.ndarray | None = None
        self.last_decision: dict | None = None

    @property
    def primitives(self) -> tuple[int, ...]:
        return (GRASP,) if self.grasp_only else (PUSH, GRASP)

    def reset(self, seed: int) -> None:
        self.failed.forget()
        self.failed_pushes.forget()
        self._last_hm = None
        self.last_decision = None

    def observe(self, info: dict, hm: np.ndarray | None = None) -> None:
        """Update the memories of failures from the step just taken (hm: the new heightmap)."""
        d = self.last_decision
        if d is None:
            return
        pixel = d["pixel"]
        changed = (hm is None or self._last_hm is None
                   or scene_changed(self._last_hm, hm, bool(info.get("grasp_success"))))
        if info.get("primitive") == GRASP and not info.get("grasp_success"):
            self.failed.remember(pixel)
        elif info.get("primitive") == PUSH and not changed:
            self.failed_pushes.remember(pixel)
        if changed and (info.get("primitive") == PUSH or info.get("grasp_success")):
            self.failed.forget()
            self.failed_pushes.forget()

    @torch.inference_mode()
    def decide(self, hm: np.ndarray) -> VPGDecision:
        hm = np.asarray(hm, dtype=np.float32)
        if hm.shape != (self.nets.size, self.nets.size) or not np.all(np.isfinite(hm)):
            raise ValueError(f"heightmap must be a finite ({self.nets.size}, {self.nets.size}) "
                             f"array, got shape {hm.shape}")
        q = {k: v.numpy() for k, v in self.nets.q_maps(hm, primitives=self.primitives).items()}
        masks = (candidate_masks(hm, self.failed, self.avoid_radius, self.failed_pushes)
                 if self.avoid_failed else candidate_masks(hm))
        prim, k, pixel, value = best_action(q, masks, self.primitives)
        return VPGDecision(primitive=prim, rotation=k, pixel=pixel, q=value, maps=q)

    def act(self, obs: dict, info: dict) -> dict:
        if not isinstance(obs, dict) or "heightmap" not in obs:
            raise ValueError("observation must be a dict with a 'heightmap' array")
        hm = np.asarray(obs["heightmap"], dtype=np.float32)
        if hm.shape != (self.nets.size, self.nets.size):
            raise ValueError(f"heightmap must have shape ({self.nets.size}, {self.nets.size}), "
                             f"got {hm.shape}")
        self.observe(info or {}, hm)
        d = self.decide(hm)
        self._last_hm = hm.copy()
        self.last_decision = d.summary()
        return action_of(d.primitive, d.rotation, d.pixel, self.nets.num_rotations)


def build(name: str = "vpg", weights=None, **kw) -> VPGPolicy:
    """Registry builder: weights=PATH, else the shipped file the registry's spec names."""
    from pushgrasp.agents.registry import spec

    path = weights if weights is not None else spec(name).shipped_weights()["weights"]
    if not __import__("pathlib").Path(path).is_file():
        raise ValueError(f"policy {name!r}: weights file {str(path)!r} does not exist "
                         f"(train it with `pushgrasp train-vpg --variant {name}`)")
    return VPGPolicy(weights=path, grasp_only=name.startswith("vpg-grasp-only"), name=name, **kw)


__all__ = [
    "NUM_ROTATIONS",
    "VPGNets",
    "VPGDecision",
    "VPGPolicy",
    "action_of",
    "best_action",
    "build",
    "candidate_masks",
    "changed_pixels",
    "grasp_angle",
    "push_angle",
    "rotate_maps",
    "rotation_yaw",
    "scene_changed",
]
