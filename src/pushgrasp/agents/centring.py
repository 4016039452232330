"""Centre a proposed grasp on what its fingers would close on (a heightmap-only refinement).

The position branch is accurate to a pixel or two, and that is enough for most blocks. A block
nearly as wide as the opening leaves little room: 5 cm across a 6.5 cm opening is ±7.5 mm,
1.5 pixels, and a finger that lands on the block's top instead of beside it closes on nothing.
So, along the closing axis through the chosen pixel, we find the contiguous run of pixels
higher than the fingertips will descend to (the material the closing fingers would meet), and
move the grasp point to the middle of that run when the run fits between the open fingers.
A run wider than the opening (the block touches a neighbour of similar height) is left alone:
no shift along the axis makes that grasp fit. The run always contains the chosen pixel, so the
shift is less than half the opening.
"""

from __future__ import annotations

import numpy as np

from pushgrasp.config import SimConfig
from pushgrasp.geometry import direction_in_pixels

MAX_SHIFT_PX = 4
"""Largest move of the grasp point (pixels, 2 cm): enough for a 5 cm block grasped 1.5 cm off
its middle; chosen on validation scenes of training-range seeds (shifts of 3–9 px compared)."""
TIP_CLEARANCE = 0.002
"""Heightmap pixels this far above the planned fingertip height count as in the fingers' way (m)."""


def closing_run(heightmap: np.ndarray, pixel, theta: float, cfg: SimConfig) -> tuple[int, int]:
    """(t_minus, t_plus): the run of in-the-way pixels through pixel along the closing axis,
    as signed offsets in pixel steps; (0, 0) if the pixel itself is below the fingertips."""
    g = cfg.gripper
    h0 = float(heightmap[int(pixel[0]), int(pixel[1])])
    tip = max(h0 - g.grasp_depth, g.min_tip_height)
    reach = int(np.ceil((g.max_opening / 2 + g.finger_thickness) / cfg.pixel_size))
    d = direction_in_pixels(theta)
    n = heightmap.shape[0]
    steps = np.arange(-reach - 1, reach + 2)
    # every pixel the scan below may visit, at once (the same rounding as one at a time)
    r, c = np.rint(np.asarray(pixel, dtype=np.float64) + steps[:, None] * d).astype(np.int64).T
    inside = (r >= 0) & (r < n) & (c >= 0) & (c < n)
    high = np.zeros(len(steps), dtype=bool)
    high[inside] = heightmap[r[inside], c[inside]] > tip + TIP_CLEARANCE
    blocked = dict(zip(steps.tolist(), high.tolist()))

    if not blocked[0]:
        return 0, 0
    ends = []
    for sign in (-1, 1):
        t = 0
        while abs(t) <= reach and blocked[t + sign]:
            t += sign
        ends.append(t)
    return ends[0], ends[1]


def centre_grasp(heightmap: np.ndarray, pixel, theta: float, cfg: SimConfig,
                 max_shift_px: float = MAX_SHIFT_PX) -> np.ndarray:
    """The grasp pixel moved along the closing axis to the middle of the run the fingers would
    close on, when that run fits between the open fingers; else pixel unchanged."""
    pixel = np.asarray(pixel, dtype=np.int64)
    t_minus, t_plus = closing_run(heightmap, pixel, theta, cfg)
    width = (t_plus - t_minus + 1) * cfg.pixel_size
    if width >= cfg.gripper.max_opening:
        return pixel
    mid = 0.5 * (t_minus + t_plus)
    if mid == 0 or abs(mid) > max_shift_px:
        return pixel
    moved = np.rint(pixel + mid * direction_in_pixels(theta)).astype(np.int64)
    return np.clip(moved, 0, heightmap.shape[0] - 1)
