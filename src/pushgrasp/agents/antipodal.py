"""Antipodal grasps: does the closing axis lie inside both contacts' friction cones?

A parallel-jaw grasp on a box presses its two pads on a pair of opposite faces. It holds
without slipping when the closing axis makes an angle of at most atan(μ) with both faces'
normals (the friction cones; Nguyen 1988; Dex-Net scores grasps with this test at μ = 0.5).
For a box the two normals of a face pair are opposite, so one angle decides: the angle between
the horizontal closing axis and the nearest face normal, which also counts the block's tilt,
since a tilted side face has a normal out of the plane. The block must also fit between the
open fingers along the closing axis, with FIT_MARGIN to spare on each side.

``ANTIPODAL_MU`` = 0.35 (a 19° cone): the issue proposed Dex-Net's 0.5 (27°), the low end of real
pads on wood or plastic, but the evidence said otherwise. With the test at 0.5, the oracle's
failed grasps on validation scenes at μ = 0.5 (seeds 900 000+) closed 21–25° off the faces: a
yaw bin of 11.25° and a pad that meets the block's edge first leave no room at the cone's edge.
At 0.35 a face-aligned bin (within 5.6° of the normal) always passes, and a grasp that passes
holds at every friction of the real range. At μ = 1.5 a cube lifts by two corners (56° off its
faces); those are exactly the grasps this test refuses.
"""

from __future__ import annotations

import numpy as np

from pushgrasp.config import SimConfig
from pushgrasp.sim.families import FIT_MARGIN

ANTIPODAL_MU = 0.35
"""Friction assumed by the antipodal test: below the low end of real pads (0.5), for a margin."""


def cone_angle(mu: float = ANTIPODAL_MU) -> float:
    """Half-angle (rad) of the friction cone at friction mu."""
    return float(np.arctan(mu))


def _axis_cosines(rotations: np.ndarray, yaws: np.ndarray) -> np.ndarray:
    """(B, A, 3) |cos| between the closing axis at each yaw and each block's three axes;
    rotations (B, 3, 3) have the block's axes as columns."""
    axis = np.stack([np.cos(yaws), np.sin(yaws), np.zeros_like(yaws)], axis=-1)  # (A, 3)
    return np.abs(np.einsum("ad,bdj->baj", axis, np.asarray(rotations)))


def face_angles(rotations: np.ndarray, yaws: np.ndarray) -> np.ndarray:
    """(B, A) angle (rad) between the closing axis at each yaw and the nearest face normal of
    each block."""
    return np.arccos(np.clip(_axis_cosines(rotations, yaws).max(axis=2), 0.0, 1.0))


def widths(rotations: np.ndarray, half_sizes: np.ndarray, yaws: np.ndarray) -> np.ndarray:
    """(B, A) extent (m) of each block along the closing axis at each yaw."""
    return 2 * np.einsum("baj,bj->ba", _axis_cosines(rotations, yaws), np.asarray(half_sizes))


def antipodal(rotations: np.ndarray, half_sizes: np.ndarray, yaws: np.ndarray, cfg: SimConfig,
              mu: float = ANTIPODAL_MU) -> np.ndarray:
    """(B, A) bool: a grasp closing at each yaw on each block is antipodal at friction mu and
    the block fits between the open fingers."""
    fits = widths(rotations, half_sizes, yaws) <= cfg.gripper.max_opening - 2 * FIT_MARGIN
    return (face_angles(rotations, yaws) <= cone_angle(mu)) & fits


def _jaw_offsets(theta: float, cfg: SimConfig) -> np.ndarray:
    """(M, 2) integer (row, col) offsets of the space between the open fingers at yaw theta."""
    from pushgrasp.geometry import direction_in_pixels

    g = cfg.gripper
    along, across = direction_in_pixels(theta), direction_in_pixels(theta + np.pi / 2)
    half_o, half_w = g.max_opening / 2 / cfg.pixel_size, g.finger_width / 2 / cfg.pixel_size
    s = np.linspace(-half_o, half_o, int(np.ceil(4 * half_o)) + 1)
    t = np.linspace(-half_w, half_w, int(np.ceil(4 * half_w)) + 1)
    pts = (s[:, None, None] * along + t[None, :, None] * across).reshape(-1, 2)
    return np.unique(np.rint(pts).astype(np.int64), axis=0)


def alone_between_fingers(heightmap: np.ndarray, top_view: np.ndarray, block: int,
                          rows: np.ndarray, cols: np.ndarray, yaws: np.ndarray,
                          cfg: SimConfig) -> np.ndarray:
    """(A, P) bool: closing at each yaw on each pixel (rows, cols) of `block`, no other block
    stands between the open fingers above the fingertips. A neighbour in the jaw is squeezed
    against the target, and the pair slips at low friction (on validation piles at μ = 0.5 this
    was the commonest failure of face-aligned grasps). Needs ground truth (top_view: the block
    each pixel shows, −1 for table), so only the oracle uses it."""
    from pushgrasp.agents.clearance import tip_heights

    hm = np.asarray(heightmap, dtype=np.float32)
    n = hm.shape[0]
    tip = tip_heights(hm[rows, cols], cfg)
    out = np.empty((len(yaws), len(rows)), dtype=bool)
    for k, th in enumerate(yaws):
        off = _jaw_offsets(float(th), cfg)
        rr, cc = rows[:, None] + off[None, :, 0], cols[:, None] + off[None, :, 1]
        on = (rr >= 0) & (rr < n) & (cc >= 0) & (cc < n)
        rr, cc = np.where(on, rr, 0), np.where(on, cc, 0)
        other = on & (top_view[rr, cc] != block) & (top_view[rr, cc] >= 0)
        out[k] = ~(other & (hm[rr, cc] > tip[:, None])).any(axis=1)
    return out


def pad_grasps(hulls, xy: np.ndarray, tips: np.ndarray, yaws: np.ndarray, cfg: SimConfig,
               mu: float = ANTIPODAL_MU, pad_width: float | None = None,
               pad_height: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(ok, angle), each (A, P): the antipodal test on an object of any convex parts (its world
    hulls, `agents.pad_contact`) for grasps closing at each yaw through each world point xy
    (P, 2), fingertips at tips (P,). Each pad covers finger_width (pad_width) across the closing
    line and from the tip up finger_length (pad_height); where it first touches the object, some
    facet normal must lie inside the friction cone at mu (angle: the larger of the two sides'
    angles to their nearest normal, π where a pad touches nothing), and the object's extent
    between the two contacts must fit the opening with FIT_MARGIN each side."""
    from pushgrasp.agents.pad_contact import object_contact

    g = cfg.gripper
    half_w = (g.finger_width if pad_width is None else pad_width) / 2
    z_lo = np.asarray(tips, dtype=np.float64)
    z_hi = z_lo + (g.finger_length if pad_height is None else pad_height)
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    ok = np.zeros((len(yaws), len(xy)), dtype=bool)
    angle = np.full((len(yaws), len(xy)), np.pi)
    for k, th in enumerate(np.asarray(yaws, dtype=np.float64)):
        u = np.array([np.cos(th), np.sin(th), 0.0])
        v = np.array([-u[1], u[0], 0.0])
        t0 = xy @ v[:2]
        reach, cos = zip(*(object_contact(hulls, d, v, t0 - half_w, t0 + half_w, z_lo, z_hi)
                           for d in (u, -u)))
        worst = np.minimum(*cos)
        touched = np.isfinite(reach[0]) & np.isfinite(reach[1]) & np.isfinite(worst)
        angle[k] = np.where(touched, np.arccos(np.clip(worst, -1.0, 1.0)), np.pi)
        fits = reach[0] + reach[1] <= g.max_opening - 2 * FIT_MARGIN
        ok[k] = touched & fits & (angle[k] <= cone_angle(mu))
    return ok, angle
