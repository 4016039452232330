"""Finger clearance: can both open fingers come down beside what they should close on?

A top-down grasp at pixel p and yaw θ sends the fingertips to ``tip(p) = max(h(p) −
grasp_depth, min_tip_height)``. The two open fingers (finger_thickness along the closing axis,
finger_width across it, centred max_opening / 2 + finger_thickness / 2 from p) sweep their
footprints on the way down; anything in a footprint higher than the tip stops that finger on
its top, and the grasp closes on nothing. This is how packed blocks defeat a grasp aimed at a
block's centre: a finger lands on the neighbour.

So the grasp is *clear* when every heightmap pixel under both footprints, widened by
``MARGIN_PX`` for the grasp's own error, is at least ``TIP_CLEARANCE`` below the tip. Pixels at
or below ``OCCUPIED_HEIGHT`` (5 mm) are bare table, as everywhere else in the agent: a depth
camera's noise and calibration error lift the table by a few millimetres, which would otherwise
block every grasp on a small block (its tips stop 4 mm above the table). It is a
heightmap-only test (what a robot's depth camera gives), computed for every pixel and
``NUM_ANGLES`` yaws at once by taking maxima of shifted copies of the heightmap.

Its uses: the free-side oracle labels grasps that keep both fingers clear (train/collect), and
the grasp agent, at evaluation, moves a proposal that is not clear to the best clear one near
the top of its own ranking (agents/grasp.py). A corner of a block in a touching grid is clear
when the closing axis runs across the corner, which is how such grids are emptied without a push.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from pushgrasp.config import OCCUPIED_HEIGHT, SimConfig
from pushgrasp.geometry import direction_in_pixels, zero_pad

NUM_ANGLES = 16
"""Yaws tested, every 180° / 16 = 11.25° (the closing axis is symmetric mod π)."""
MARGIN_PX = 0.5
"""Footprints are widened by this many pixels on every side (2.5 mm): the grasp's own error."""
TIP_CLEARANCE = 0.003
"""Metres a footprint pixel must lie below the fingertips to count as free."""


def angles() -> np.ndarray:
    """(NUM_ANGLES,) the yaws tested, in [−π/2, π/2)."""
    return -np.pi / 2 + np.pi * np.arange(NUM_ANGLES) / NUM_ANGLES


@lru_cache(maxsize=8)
def _footprint_grid(pixel_size: float, opening: float, thickness: float,
                    width: float) -> tuple[np.ndarray, np.ndarray]:
    """(M, 1) coordinates along and across the closing axis (pixels) of points sampled over
    both finger footprints, the same at every yaw."""
    centre = (opening / 2 + thickness / 2) / pixel_size
    half_t = thickness / 2 / pixel_size + MARGIN_PX
    half_w = width / 2 / pixel_size + MARGIN_PX
    s = np.linspace(-half_t, half_t, max(2, int(np.ceil(4 * half_t)) + 1))
    t = np.linspace(-half_w, half_w, max(2, int(np.ceil(4 * half_w)) + 1))
    sign, a, b = (g.ravel()[:, None] for g in np.meshgrid([-1, 1], s, t, indexing="ij"))
    return sign * centre + a, b


def _footprint(theta: float, pixel_size: float, opening: float, thickness: float,
               width: float) -> np.ndarray:
    """(M, 2) integer (row, col) offsets of points sampled over both finger footprints at yaw
    theta, repeats included (a maximum over them is the same without)."""
    along_px, across_px = _footprint_grid(pixel_size, opening, thickness, width)
    along, across = direction_in_pixels(theta), direction_in_pixels(theta + np.pi / 2)
    return np.rint(along_px * along + across_px * across).astype(np.int64)


@lru_cache(maxsize=256)  # the 16 tested yaws plus the exact yaws of recent proposals
def _offsets(theta: float, pixel_size: float, opening: float, thickness: float,
             width: float) -> np.ndarray:
    """(M, 2) integer (row, col) offsets covered by both finger footprints at yaw theta."""
    return np.unique(_footprint(theta, pixel_size, opening, thickness, width), axis=0)


def obstacles(heightmap: np.ndarray) -> np.ndarray:
    """The heightmap as the fingers meet it: pixels at or below OCCUPIED_HEIGHT are table (0)."""
    hm = np.asarray(heightmap, dtype=np.float32)
    return np.where(hm > OCCUPIED_HEIGHT, hm, np.float32(0))


def finger_max(heightmap: np.ndarray, theta: float, cfg: SimConfig) -> np.ndarray:
    """(H, W) highest obstacle under either open finger for a grasp at each pixel (heightmap
    is taken as it is: pass `obstacles(hm)`)."""
    g = cfg.gripper
    offs = _offsets(round(float(theta), 6), cfg.pixel_size, g.max_opening, g.finger_thickness,
                    g.finger_width)
    n = heightmap.shape[0]
    pad = int(np.abs(offs).max()) + 1
    padded = zero_pad(heightmap, pad)  # off the map is bare table
    out = np.zeros_like(heightmap)
    for dr, dc in offs:
        np.maximum(out, padded[pad + dr: pad + dr + n, pad + dc: pad + dc + n], out=out)
    return out


def tip_heights(heightmap: np.ndarray, cfg: SimConfig) -> np.ndarray:
    """(H, W) fingertip height of a grasp at each pixel (primitives.grasp's rule)."""
    g = cfg.gripper
    return np.maximum(heightmap - g.grasp_depth, g.min_tip_height)


def clear_maps(heightmap: np.ndarray, cfg: SimConfig) -> np.ndarray:
    """(NUM_ANGLES, H, W) bool: the grasp at each yaw of `angles()` and pixel is clear."""
    hm = np.asarray(heightmap, dtype=np.float32)
    tip, obs = tip_heights(hm, cfg), obstacles(hm)
    return np.stack([finger_max(obs, th, cfg) < tip - TIP_CLEARANCE for th in angles()])


def _flat_offsets(n: int, cfg: SimConfig) -> tuple[int, np.ndarray, np.ndarray]:
    """(pad, flat offsets of every tested yaw's footprint into the map padded by pad, one yaw
    after another, and where each yaw's run starts) for one gather over all yaws."""
    g = cfg.gripper
    return _flat_offsets_for(n, cfg.pixel_size, g.max_opening, g.finger_thickness, g.finger_width)


@lru_cache(maxsize=8)
def _flat_offsets_for(n: int, pixel_size: float, opening: float, thickness: float,
                      width: float) -> tuple[int, np.ndarray, np.ndarray]:
    offs = [_offsets(round(float(th), 6), pixel_size, opening, thickness, width)
            for th in angles()]
    pad = max(int(np.abs(o).max()) for o in offs) + 1
    flat = [o[:, 0] * (n + 2 * pad) + o[:, 1] for o in offs]
    starts = np.cumsum([0] + [len(f) for f in flat[:-1]])
    return pad, np.concatenate(flat), starts


def clear_at(heightmap: np.ndarray, rows: np.ndarray, cols: np.ndarray,
             cfg: SimConfig) -> np.ndarray:
    """(NUM_ANGLES, P) bool: `clear_maps` at P pixels only (False off the map), for a search
    that needs a few pixels of the maps; the same numbers as the whole maps give."""
    hm = np.asarray(heightmap, dtype=np.float32)
    n = hm.shape[0]
    rows, cols = np.asarray(rows, dtype=np.int64), np.asarray(cols, dtype=np.int64)
    on = (rows >= 0) & (rows < n) & (cols >= 0) & (cols < n)
    r, c = np.where(on, rows, 0), np.where(on, cols, 0)
    pad, flat, starts = _flat_offsets(n, cfg)
    padded = zero_pad(obstacles(hm), pad).ravel()  # off the map is bare table
    base = (r + pad) * (n + 2 * pad) + (c + pad)
    limit = tip_heights(hm[r, c], cfg) - TIP_CLEARANCE
    under = np.maximum.reduceat(padded[base[:, None] + flat[None, :]], starts, axis=1)  # (P, A)
    return (np.maximum(under, np.float32(0)) < limit[:, None]).T & on


NEIGHBOURS = [(dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1)]
"""The 3 × 3 neighbourhood of `robustness`, in its order of summation."""
_NEIGHBOUR_ROWS = np.array([dr for dr, _ in NEIGHBOURS])
_NEIGHBOUR_COLS = np.array([dc for _, dc in NEIGHBOURS])
_PREVIOUS_YAW = (np.arange(NUM_ANGLES) - 1) % NUM_ANGLES
_NEXT_YAW = (np.arange(NUM_ANGLES) + 1) % NUM_ANGLES


def robustness_at(heightmap: np.ndarray, rows: np.ndarray, cols: np.ndarray,
                  cfg: SimConfig) -> np.ndarray:
    """(NUM_ANGLES, P) float32: `robustness(clear) * clear` at P pixels only, bit for bit."""
    rows, cols = np.asarray(rows, dtype=np.int64), np.asarray(cols, dtype=np.int64)
    nr = (rows[:, None] + _NEIGHBOUR_ROWS).ravel()
    nc = (cols[:, None] + _NEIGHBOUR_COLS).ravel()
    n = np.asarray(heightmap).shape[0]
    key = (nr + 1) * (n + 2) + (nc + 1)  # neighbourhoods overlap: each pixel tested once
    uniq, back = np.unique(key, return_inverse=True)
    u = clear_at(heightmap, uniq // (n + 2) - 1, uniq % (n + 2) - 1, cfg)
    c = u[:, back].astype(np.float32).reshape(NUM_ANGLES, len(rows), 9)
    c3 = (c[_PREVIOUS_YAW] + c + c[_NEXT_YAW]) / 3  # np.roll by ±1 along the yaws
    robust = sum(c3[:, :, j] for j in range(9)) / 9
    return robust * c[:, :, NEIGHBOURS.index((0, 0))]


def angle_index(theta: float) -> int:
    """Index in `angles()` of the tested yaw nearest to theta (mod π)."""
    k = np.rint((np.mod(theta + np.pi / 2, np.pi)) / (np.pi / NUM_ANGLES))
    return int(k) % NUM_ANGLES


def is_clear(heightmap: np.ndarray, pixel, theta: float, cfg: SimConfig,
             ignore: np.ndarray | None = None) -> bool:
    """Whether one grasp (pixel, θ) keeps both fingers clear (θ taken exactly, not binned).
    ignore: (H, W) bool, pixels that do not count (the top of a block nearly as wide as the
    opening, whose edge pixels the widened footprints meet wherever the grasp is)."""
    hm = np.asarray(heightmap, dtype=np.float32)
    r, c = int(pixel[0]), int(pixel[1])
    g = cfg.gripper
    offs = _footprint(round(float(theta), 6), cfg.pixel_size, g.max_opening, g.finger_thickness,
                      g.finger_width)
    n = hm.shape[0]
    rr, cc = r + offs[:, 0], c + offs[:, 1]
    ok = (rr >= 0) & (rr < n) & (cc >= 0) & (cc < n)
    if ignore is not None:
        ok[ok] &= ~ignore[rr[ok], cc[ok]]
    under = obstacles(hm[rr[ok], cc[ok]]).max(initial=0.0)
    return bool(under < tip_heights(hm[r:r + 1, c:c + 1], cfg)[0, 0] - TIP_CLEARANCE)


def robustness(clear: np.ndarray) -> np.ndarray:
    """(NUM_ANGLES, H, W) in [0, 1]: the fraction of grasps within ±1 pixel and ±1 yaw step of
    each one that are clear too, so that a small error in execution still leaves it clear."""
    c = clear.astype(np.float32)
    c = (np.roll(c, 1, 0) + c + np.roll(c, -1, 0)) / 3  # yaw wraps around (mod π)
    p = np.pad(c, ((0, 0), (1, 1), (1, 1)))
    n = clear.shape[1]
    return sum(p[:, 1 + dr: 1 + dr + n, 1 + dc: 1 + dc + n]
               for dr in (-1, 0, 1) for dc in (-1, 0, 1)) / 9
