"""Drawing on a top view in heightmap pixels: the executed action's gripper (ClutterEnv.render
draws it on the colour view), from the polygon and segment primitives below."""

from __future__ import annotations

import numpy as np

from pushgrasp.config import GRASP, SimConfig
from pushgrasp.geometry import direction_in_pixels

GRIPPER_RGB = (255, 255, 255)
"""Colour render() draws the gripper in (blocks are saturated colours, the table grey)."""


def fill_polygon(image: np.ndarray, corners: np.ndarray, rgb) -> None:
    """Colour the pixels of image whose centres lie inside the convex polygon corners (k, 2)
    in (row, col), edges included."""
    n_rows, n_cols = image.shape[:2]
    lo = np.clip(np.floor(corners.min(0)).astype(int), 0, [n_rows - 1, n_cols - 1])
    hi = np.clip(np.ceil(corners.max(0)).astype(int), 0, [n_rows - 1, n_cols - 1])
    rows, cols = np.mgrid[lo[0]:hi[0] + 1, lo[1]:hi[1] + 1]
    pts = np.stack([rows.ravel(), cols.ravel()], axis=1).astype(np.float64)
    edges = np.roll(corners, -1, axis=0) - corners
    rel = pts[:, None, :] - corners[None, :, :]
    cross = edges[None, :, 0] * rel[:, :, 1] - edges[None, :, 1] * rel[:, :, 0]
    inside = np.all(cross >= -1e-9, axis=1) | np.all(cross <= 1e-9, axis=1)
    image[pts[inside, 0].astype(int), pts[inside, 1].astype(int)] = rgb


def draw_segment(image: np.ndarray, start, end, rgb) -> None:
    """Colour the pixels along the segment start → end (row, col), clipped to the image."""
    start, end = np.asarray(start, dtype=np.float64), np.asarray(end, dtype=np.float64)
    steps = max(2, int(np.ceil(4 * np.linalg.norm(end - start))) + 1)
    pts = np.rint(start + np.linspace(0, 1, steps)[:, None] * (end - start)).astype(int)
    keep = np.all((pts >= 0) & (pts < image.shape[:2]), axis=1)
    image[pts[keep, 0], pts[keep, 1]] = rgb


def draw_gripper(image: np.ndarray, primitive: int, pixel, angle: float, cfg: SimConfig,
                 rgb=GRIPPER_RGB) -> np.ndarray:
    """Draw an executed action on a top view (H, W, 3) in place, in heightmap pixels.

    A grasp (0) draws the open gripper's two finger footprints at ``pixel``: each finger
    ``finger_thickness`` along the closing axis (world yaw ``angle``) by ``finger_width``
    across it, its inner face ``max_opening / 2`` from the centre (at least one pixel each way,
    so fingers stay visible on coarse grids). A push (1) draws an arrow from ``pixel``,
    ``push_length`` along ``angle``. Returns image.
    """
    g, s = cfg.gripper, cfg.pixel_size
    p = np.asarray(pixel, dtype=np.float64)
    along, across = direction_in_pixels(angle), direction_in_pixels(angle + np.pi / 2)
    if int(primitive) == GRASP:
        half_t = max(g.finger_thickness / 2 / s, 0.5)
        half_w = max(g.finger_width / 2 / s, 1.0)
        offset = g.max_opening / 2 / s + half_t
        for side in (1, -1):
            c = p + side * offset * along
            corners = np.array([c + a * half_t * along + b * half_w * across
                                for a, b in ((1, 1), (1, -1), (-1, -1), (-1, 1))])
            fill_polygon(image, corners, rgb)
    else:
        end = p + along * g.push_length / s
        draw_segment(image, p, end, rgb)
        head = max(2.0, 0.25 * g.push_length / s)
        for turn in (np.pi * 5 / 6, -np.pi * 5 / 6):
            draw_segment(image, end, end + head * direction_in_pixels(angle + turn), rgb)
    return image
