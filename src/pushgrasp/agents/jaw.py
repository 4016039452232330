"""Does a neighbour stand across the jaw, between the open fingers and the block to be grasped?

A parallel-jaw grasp is held only when one block touches both fingers (`sim.primitives.grasp`).
When a neighbour stands in the jaw above the fingertips across a finger's whole width, closing
presses that finger flat on the neighbour's face and squeezes it against the target: each block
touches one finger, and the pair slips, at any friction. The free-side oracle avoids every
neighbour in the jaw with ground truth (`agents.antipodal.alone_between_fingers`); the grasp
agent has only the heightmap, where two flush blocks meet without a gap.

So the jaw (the strip between the open fingers' inner faces, finger_width wide) is sampled every
SAMPLE_PX, and the surface under the grasp pixel is grown through it while neighbouring samples
differ by at most STEP and stay above the fingertips. Another object stands across the jaw when,
at some distance along the closing axis, every sample across the finger's width is above the
fingertips and off that surface: a flush neighbour whose top is a step higher or lower, or one
beyond a gap. A corner that pokes into part of the jaw is not counted: the closing finger pushes
it aside. Two flush blocks of the same height read as one surface (the heightmap cannot tell).

Such a corner is still a risk: on the full system's grasps over 20 validation scenes each
(seeds 900 000+), a corner in the jaw (:func:`anything_in_jaw`) came with 6 of 9 failures and 5
of 319 successes on packed scenes at μ = 1.5, and with 16 of 24 failures and 77 of 239
successes on shapes. The grasp agent's ``clean_jaw`` option prefers a grasp with nothing else
in the jaw; it did not gain on enough validation seeds to be on by default (docs/results.md,
"Nothing else in the jaw").

Measured on validation scenes (seeds 900 000+, 20 each, the full system without this check):
on packed scenes at μ = 1.5, 15 of 347 grasps had such a neighbour and all 15 failed, while
grasps with any other object in part of the jaw held 6 times in 29; on piles 14 of 512 had one
(12 held), against 91 of 101 with any object in part of the jaw.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from pushgrasp.agents.clearance import MARGIN_PX, TIP_CLEARANCE, obstacles, tip_heights
from pushgrasp.config import SimConfig
from pushgrasp.geometry import direction_in_pixels

SAMPLE_PX = 0.5
"""Spacing (pixels) of the samples over the jaw."""
STEP = 0.004
"""Metres between neighbouring samples beyond which they lie on different objects: a top
tilted up to 38° (5 mm pixels) stays one surface, while flush blocks differ by more."""


@lru_cache(maxsize=8)
def _jaw_grid(pixel_size: float, opening: float, width: float) -> tuple[np.ndarray, np.ndarray]:
    """(S, T) coordinates along and across the closing axis (pixels) of the jaw's samples: up
    to the open fingers' inner faces, less MARGIN_PX, and finger_width across."""
    reach = opening / 2 / pixel_size - MARGIN_PX
    half_w = width / 2 / pixel_size
    s = np.arange(-np.floor(reach / SAMPLE_PX), np.floor(reach / SAMPLE_PX) + 1) * SAMPLE_PX
    t = np.arange(-np.floor(half_w / SAMPLE_PX), np.floor(half_w / SAMPLE_PX) + 1) * SAMPLE_PX
    along, across = np.meshgrid(s, t, indexing="ij")
    return along, across


def jaw_heights(heightmap: np.ndarray, pixel, theta: float, cfg: SimConfig) -> np.ndarray:
    """(S, T) heights (obstacles: table is 0, as off the map) of the jaw's samples for a grasp
    at pixel closing along yaw θ, rows along the closing axis; the grasp pixel is the middle
    sample."""
    g = cfg.gripper
    along, across = _jaw_grid(cfg.pixel_size, g.max_opening, g.finger_width)
    a, b = direction_in_pixels(theta), direction_in_pixels(theta + np.pi / 2)
    rows = np.rint(pixel[0] + along * a[0] + across * b[0]).astype(np.int64)
    cols = np.rint(pixel[1] + along * a[1] + across * b[1]).astype(np.int64)
    hm = np.asarray(heightmap, dtype=np.float32)
    n = hm.shape[0]
    on = (rows >= 0) & (rows < n) & (cols >= 0) & (cols < n)
    return np.where(on, obstacles(hm[np.clip(rows, 0, n - 1), np.clip(cols, 0, n - 1)]),
                    np.float32(0))


def own_surface(h: np.ndarray, above: np.ndarray) -> np.ndarray:
    """(S, T) bool: the samples of jaw heights h reached from the middle one through steps of
    at most STEP, all of them `above` the fingertips."""
    mine = np.zeros_like(above)
    centre = (h.shape[0] // 2, h.shape[1] // 2)
    mine[centre] = above[centre]
    down = np.abs(np.diff(h, axis=0)) <= STEP  # sample i and i + 1 along the axis: one surface
    side = np.abs(np.diff(h, axis=1)) <= STEP
    while True:
        grown = mine.copy()
        grown[1:] |= mine[:-1] & down
        grown[:-1] |= mine[1:] & down
        grown[:, 1:] |= mine[:, :-1] & side
        grown[:, :-1] |= mine[:, 1:] & side
        grown &= above
        if np.array_equal(grown, mine):
            return mine
        mine = grown


def others_in_jaw(heightmap: np.ndarray, pixel, theta: float, cfg: SimConfig) -> np.ndarray:
    """(S, T) bool: the jaw's samples (rows along the closing axis) above the fingertips of the
    grasp (pixel, θ) and off the surface under its pixel: another object."""
    h = jaw_heights(heightmap, pixel, theta, cfg)
    tip = float(tip_heights(np.asarray(heightmap)[int(pixel[0]), int(pixel[1])], cfg))
    above = h > tip + TIP_CLEARANCE
    return above & ~own_surface(h, above)


def neighbour_in_jaw(heightmap: np.ndarray, pixel, theta: float, cfg: SimConfig) -> bool:
    """Whether another object stands above the fingertips across the whole jaw width somewhere
    between the open fingers of the grasp (pixel, θ)."""
    return bool(others_in_jaw(heightmap, pixel, theta, cfg).all(axis=1).any())


def anything_in_jaw(heightmap: np.ndarray, pixel, theta: float, cfg: SimConfig) -> bool:
    """Whether any part of another object stands above the fingertips between the open fingers
    of the grasp (pixel, θ): a corner poking into the jaw counts too."""
    return bool(others_in_jaw(heightmap, pixel, theta, cfg).any())
