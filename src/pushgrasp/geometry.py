"""Pixel ↔ world conversions, angle encodings and patch crops — the only place they are defined.

Heightmap convention (fixed here, tested both ways):
    pixel = (row, col); col grows with world x, row grows with *decreasing* world y, so that
    ``imshow(heightmap)`` shows the table as seen from above with x to the right and y up.
    Pixel (r, c) covers the square whose centre is
        x = -W/2 + (c + 0.5)·s,   y = +W/2 - (r + 0.5)·s
    with W the workspace side and s the pixel size.

Angles are world yaws measured counter-clockwise from +x. A grasp yaw θ is the direction of the
finger-closing axis and is symmetric mod π, so it is encoded as [sin2θ, cos2θ]; a push direction
φ is the direction of travel, encoded as [sinφ, cosφ].
"""

from __future__ import annotations

import numpy as np

from pushgrasp.config import SimConfig


def pixel_to_world(pixel, cfg: SimConfig) -> np.ndarray:
    """(row, col) → (x, y) of the pixel centre; accepts (..., 2) arrays of floats or ints."""
    p = np.asarray(pixel, dtype=np.float64)
    s, half = cfg.pixel_size, cfg.workspace_size / 2
    x = -half + (p[..., 1] + 0.5) * s
    y = half - (p[..., 0] + 0.5) * s
    return np.stack([x, y], axis=-1)


def world_to_pixel(xy, cfg: SimConfig) -> np.ndarray:
    """(x, y) → continuous (row, col); round and clip with :func:`world_to_pixel_index`."""
    q = np.asarray(xy, dtype=np.float64)
    s, half = cfg.pixel_size, cfg.workspace_size / 2
    col = (q[..., 0] + half) / s - 0.5
    row = (half - q[..., 1]) / s - 0.5
    return np.stack([row, col], axis=-1)


def world_to_pixel_index(xy, cfg: SimConfig) -> np.ndarray:
    """(x, y) → nearest integer (row, col), clipped into the heightmap."""
    rc = np.rint(world_to_pixel(xy, cfg)).astype(np.int64)
    return np.clip(rc, 0, cfg.heightmap_size - 1)


def pixel_centres(cfg: SimConfig) -> np.ndarray:
    """World (x, y) of every pixel centre, shape (H, W, 2)."""
    n = cfg.heightmap_size
    rows, cols = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    return pixel_to_world(np.stack([rows, cols], axis=-1), cfg)


def wrap_angle(a):
    """Wrap to [-π, π)."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def wrap_half_turn(a):
    """Wrap a π-symmetric angle to [-π/2, π/2)."""
    return (np.asarray(a) + np.pi / 2) % np.pi - np.pi / 2


def encode_grasp_angle(theta) -> np.ndarray:
    """θ → [sin2θ, cos2θ]; θ and θ + π give the same code."""
    t = np.asarray(theta, dtype=np.float64)
    return np.stack([np.sin(2 * t), np.cos(2 * t)], axis=-1)


def decode_grasp_angle(code) -> np.ndarray:
    """[sin2θ, cos2θ] → θ in [-π/2, π/2); the code need not be normalized."""
    c = np.asarray(code, dtype=np.float64)
    return np.arctan2(c[..., 0], c[..., 1]) / 2


def encode_push_angle(phi) -> np.ndarray:
    """φ → [sinφ, cosφ]."""
    p = np.asarray(phi, dtype=np.float64)
    return np.stack([np.sin(p), np.cos(p)], axis=-1)


def decode_push_angle(code) -> np.ndarray:
    """[sinφ, cosφ] → φ in [-π, π]."""
    c = np.asarray(code, dtype=np.float64)
    return np.arctan2(c[..., 0], c[..., 1])


def direction_in_pixels(angle) -> np.ndarray:
    """World yaw → unit step (d_row, d_col) in the heightmap (rows run along -y)."""
    a = np.asarray(angle, dtype=np.float64)
    return np.stack([-np.sin(a), np.cos(a)], axis=-1)


def zero_pad(a: np.ndarray, pad: int) -> np.ndarray:
    """a (H, W) with pad zeros on every side (np.pad's constant mode, several times faster on
    the small maps of a decision)."""
    out = np.zeros((a.shape[0] + 2 * pad, a.shape[1] + 2 * pad), dtype=a.dtype)
    out[pad:pad + a.shape[0], pad:pad + a.shape[1]] = a
    return out


def crop_patch(heightmap: np.ndarray, pixel, size: int) -> np.ndarray:
    """size × size window centred on pixel (row, col), zero-padded (table height) off the map.

    For even sizes the pixel sits at index (size // 2, size // 2) of the patch.
    """
    r, c = int(pixel[0]), int(pixel[1])
    half = size // 2
    padded = zero_pad(np.asarray(heightmap), half)
    return padded[r : r + size, c : c + size].copy()


def line_pixels(pixel, angle: float, length_px: float, num: int | None = None) -> np.ndarray:
    """Integer (row, col) samples on the segment of length_px pixels centred on pixel along
    world yaw angle; duplicates removed, order kept."""
    num = num or max(2, int(np.ceil(length_px)) + 1)
    t = np.linspace(-length_px / 2, length_px / 2, num)
    d = direction_in_pixels(angle)
    pts = np.rint(np.asarray(pixel, dtype=np.float64) + t[:, None] * d).astype(np.int64)
    _, first = np.unique(pts, axis=0, return_index=True)
    return pts[np.sort(first)]


def gripper_rectangle(pixel, theta: float, cfg: SimConfig) -> np.ndarray:
    """Corners (4, 2) in (row, col) of the open gripper's footprint at pixel and yaw θ,
    for drawing: long side along the closing axis."""
    g = cfg.gripper
    half_long = (g.max_opening / 2 + g.finger_thickness) / cfg.pixel_size
    half_short = (g.finger_width / 2) / cfg.pixel_size
    along = direction_in_pixels(theta)
    across = direction_in_pixels(theta + np.pi / 2)
    p = np.asarray(pixel, dtype=np.float64)
    signs = [(1, 1), (1, -1), (-1, -1), (-1, 1)]
    return np.array([p + a * half_long * along + b * half_short * across for a, b in signs])
