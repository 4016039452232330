"""The branch rewards of the paper (§2.3) as pure functions of numpy arrays.

Decisions where the paper is vague (each checked in tests/test_rewards.py):

* **d_min unit** (Eq. 1): centimetres. ``e^{-d_min}`` is then 1 at a block centre, 0.37 one
  centimetre away, 0.05 at 3 cm and < 0.01 beyond 5 cm (half the largest block side), so it
  spans its range over the distances that decide a grasp; in metres it would be ≈ 1 everywhere.
  d_min is the planar distance from the grasp pixel's centre to the nearest block centre
  (``info["blocks"]["xy"]``).
* **D_patch** (Eq. 1): fraction of the 24×24 patch around the grasp pixel whose height is above
  ``OCCUPIED_HEIGHT`` = 5 mm (the smallest block is 2 cm, so this marks any block).
* **L(θ)** (Eq. 2): integer pixels on the segment through the grasp pixel along the
  finger-closing direction θ, one gripper opening long (``max_opening / pixel_size`` = 13 px),
  excluding the grasp pixel itself (it trivially has z_p = z_c). A pixel occludes when
  z_p ≥ z_c, as in the paper.
* **R_push** (Eq. 3): grasps after the push that never happen because the table was cleared
  count as successes; those missing because the episode was truncated count as failures.
"""

from __future__ import annotations

import numpy as np

from pushgrasp.config import OCCUPIED_HEIGHT, PATCH_SIZE, SimConfig
from pushgrasp.geometry import crop_patch, line_pixels, pixel_to_world

W_DIST = 0.5
W_OPEN = 0.3
LAMBDA_ANG = 0.2
D_MIN_UNIT = 0.01
"""d_min is measured in units of this many metres (centimetres)."""


def nearest_centre_distance(pixel, block_xy, cfg: SimConfig) -> float:
    """d_min in centimetres from the grasp pixel's centre to the nearest block centre
    (inf when there are no blocks)."""
    xy = np.asarray(block_xy, dtype=np.float64).reshape(-1, 2)
    if len(xy) == 0:
        return float("inf")
    p = pixel_to_world(np.asarray(pixel), cfg)
    return float(np.min(np.linalg.norm(xy - p, axis=1)) / D_MIN_UNIT)


def patch_density(heightmap: np.ndarray, pixel, size: int = PATCH_SIZE) -> float:
    """D_patch: fraction of the size × size patch above OCCUPIED_HEIGHT."""
    return float(np.mean(crop_patch(heightmap, pixel, size) > OCCUPIED_HEIGHT))


def position_reward(success: bool, heightmap: np.ndarray, pixel, block_xy,
                    cfg: SimConfig | None = None) -> float:
    """R_pos (Eq. 1): 1 on success, else 0.5·e^{-d_min[cm]} + 0.3·(1 − D_patch) ∈ [0, 0.8]."""
    if success:
        return 1.0
    cfg = cfg or SimConfig()
    d = nearest_centre_distance(pixel, block_xy, cfg)
    return float(W_DIST * np.exp(-d) + W_OPEN * (1.0 - patch_density(heightmap, pixel)))


def grasp_line(pixel, theta: float, cfg: SimConfig | None = None) -> np.ndarray:
    """L(θ): (K, 2) pixels on the closing line, one opening long, grasp pixel excluded,
    clipped to the heightmap."""
    cfg = cfg or SimConfig()
    length = cfg.gripper.max_opening / cfg.pixel_size
    pts = line_pixels(pixel, theta, length)
    p = np.asarray(pixel, dtype=np.int64).reshape(2)
    keep = ~np.all(pts == p, axis=1)
    keep &= np.all((pts >= 0) & (pts < cfg.heightmap_size), axis=1)
    return pts[keep]


def line_occlusion(heightmap: np.ndarray, pixel, theta: float,
                   cfg: SimConfig | None = None) -> float:
    """Fraction of L(θ) with z_p ≥ z_c (z_c: height at the grasp pixel)."""
    pts = grasp_line(pixel, theta, cfg)
    if len(pts) == 0:
        return 0.0
    zc = heightmap[int(pixel[0]), int(pixel[1])]
    return float(np.mean(heightmap[pts[:, 0], pts[:, 1]] >= zc))


def angle_reward(success: bool, heightmap: np.ndarray, pixel, theta: float,
                 cfg: SimConfig | None = None) -> float:
    """R_ang (Eq. 2): 1 on success, else 0.2·(1 − occluded fraction of L(θ)) ∈ [0, 0.2]."""
    if success:
        return 1.0
    return float(LAMBDA_ANG * (1.0 - line_occlusion(heightmap, pixel, theta, cfg)))


def push_reward(grasp_outcomes, horizon: int = 3, cleared: bool = False) -> float:
    """R_push (Eq. 3): successes among the first `horizon` grasps after a push, over horizon.
    Missing grasps count as successes if the table was cleared, else as failures."""
    got = [bool(x) for x in list(grasp_outcomes)[:horizon]]
    missing = horizon - len(got)
    return (sum(got) + (missing if cleared else 0)) / horizon
