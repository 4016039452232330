"""Antipodal grasps: does the closing axis lie inside both contacts' friction cones?

A parallel-jaw grasp on a box presses its two pads on a pair of opposite faces. It holds
without slipping when the closing axis makes an angle of at most atan(μ) with both faces'
normals (the friction cones; Nguyen 1988, the test Dex-Net scores grasps with at μ = 0.5).
For a box the two normals of a face pair are opposite, so one angle decides: the angle between
the horizontal closing axis and the nearest face normal, which also counts the block's tilt,
since a tilted side face has a normal out of the plane. The block must also fit between the
open fingers along the closing axis, with FIT_MARGIN to spare on each side.

``ANTIPODAL_MU`` = 0.5: the low end of real pads on wood or plastic (0.5–1.0) and Dex-Net's
choice, so a grasp that passes holds at every friction of that range. At μ = 1.5 a cube lifts by
two corners (56° off its faces); those are exactly the grasps this test refuses.
"""

from __future__ import annotations

import numpy as np

from pushgrasp.config import SimConfig
from pushgrasp.sim.families import FIT_MARGIN

ANTIPODAL_MU = 0.5
"""Friction assumed by the antipodal test (conservative: the low end of real pads)."""


def cone_angle(mu: float = ANTIPODAL_MU) -> float:
    """Half-angle (rad) of the friction cone at friction mu."""
    return float(np.arctan(mu))


def face_angles(rotations: np.ndarray, yaws: np.ndarray) -> np.ndarray:
    """(B, A) angle (rad) between the closing axis at each yaw and the nearest face normal of
    each block; rotations (B, 3, 3) have the block's axes as columns."""
    axis = np.stack([np.cos(yaws), np.sin(yaws), np.zeros_like(yaws)], axis=-1)  # (A, 3)
    cos = np.abs(np.einsum("ad,bdj->baj", axis, np.asarray(rotations)))  # (B, A, 3)
    return np.arccos(np.clip(cos.max(axis=2), 0.0, 1.0))


def widths(rotations: np.ndarray, half_sizes: np.ndarray, yaws: np.ndarray) -> np.ndarray:
    """(B, A) extent (m) of each block along the closing axis at each yaw."""
    axis = np.stack([np.cos(yaws), np.sin(yaws), np.zeros_like(yaws)], axis=-1)
    cos = np.abs(np.einsum("ad,bdj->baj", axis, np.asarray(rotations)))
    return 2 * np.einsum("baj,bj->ba", cos, np.asarray(half_sizes))


def antipodal(rotations: np.ndarray, half_sizes: np.ndarray, yaws: np.ndarray, cfg: SimConfig,
              mu: float = ANTIPODAL_MU) -> np.ndarray:
    """(B, A) bool: a grasp closing at each yaw on each block is antipodal at friction mu and
    the block fits between the open fingers."""
    fits = widths(rotations, half_sizes, yaws) <= cfg.gripper.max_opening - 2 * FIT_MARGIN
    return (face_angles(rotations, yaws) <= cone_angle(mu)) & fits
