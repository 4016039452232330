"""The memory of failures a greedy policy keeps until the scene changes: pixels where a grasp
failed (our grasp agent and VPG) or a push changed nothing (VPG), whose neighbourhood the next
decisions avoid, so that a greedy policy on an unchanged heightmap does not repeat a failure."""

from __future__ import annotations

import numpy as np

from pushgrasp.config import CHANGE_HEIGHT
from pushgrasp.geometry import wrap_half_turn


class FailureMemory:
    """Pixels (row, col) of failed actions since the memory was last forgotten, with the grasp
    yaw of each where one was given, and the heightmap seen after it where one was given (for
    forget_changed)."""

    def __init__(self):
        self.pixels: list[tuple[int, int]] = []
        self.yaws: list[float | None] = []
        self.views: list[np.ndarray | None] = []

    def remember(self, pixel, yaw: float | None = None, heightmap=None) -> None:
        self.pixels.append(tuple(int(x) for x in pixel))
        self.yaws.append(None if yaw is None else float(yaw))
        self.views.append(None if heightmap is None else np.asarray(heightmap))

    def forget(self) -> None:
        self.pixels = []
        self.yaws = []
        self.views = []

    def forget_changed(self, heightmap, radius: int, min_pixels: int) -> None:
        """Forget the failures around which the scene changed: at least min_pixels pixels
        within radius (Chebyshev) of the failed pixel moved by more than CHANGE_HEIGHT since the
        heightmap remembered with it (a failure remembered without one is forgotten)."""
        hm = np.asarray(heightmap)
        keep = []
        for i, ((r, c), view) in enumerate(zip(self.pixels, self.views)):
            if view is None or view.shape != hm.shape:
                continue
            window = (slice(max(r - radius, 0), r + radius + 1),
                      slice(max(c - radius, 0), c + radius + 1))
            if (np.abs(hm[window] - view[window]) > CHANGE_HEIGHT).sum() < min_pixels:
                keep.append(i)
        self.pixels = [self.pixels[i] for i in keep]
        self.yaws = [self.yaws[i] for i in keep]
        self.views = [self.views[i] for i in keep]

    def yaws_near(self, pixel, radius: int, same_block=None) -> list[float]:
        """Yaws of the failures within radius pixels (Chebyshev) of pixel, or, with
        same_block(failed_pixel, pixel) → bool, on the same block as pixel."""
        r, c = int(pixel[0]), int(pixel[1])
        return [y for (pr, pc), y in zip(self.pixels, self.yaws)
                if y is not None and (max(abs(pr - r), abs(pc - c)) <= radius or (
                    same_block is not None and same_block((pr, pc), (r, c))))]

    def failed_near(self, pixel, yaw: float, radius: int, turn: float, same_block=None) -> bool:
        """Whether a grasp within radius pixels of pixel (or on its block: yaws_near) failed at
        a yaw less than turn (rad) from yaw, the closing axis taken modulo a half turn."""
        return any(abs(float(wrap_half_turn(yaw - f))) < turn
                   for f in self.yaws_near(pixel, radius, same_block))

    def __iter__(self):
        return iter(self.pixels)

    def __len__(self) -> int:
        return len(self.pixels)

    def __eq__(self, other) -> bool:
        return list(self) == list(other)

    def __repr__(self) -> str:
        return f"FailureMemory({self.pixels})"


def avoid_all(mask: np.ndarray, points, r: int) -> np.ndarray:
    """mask without the (2r + 1)² squares around every point, unless that leaves nothing: then
    mask as it was (our grasp agent's rule)."""
    points = list(points)
    if not points:
        return mask
    m2 = mask.copy()
    for pr, pc in points:
        m2[max(pr - r, 0): pr + r + 1, max(pc - r, 0): pc + r + 1] = False
    return m2 if m2.any() else mask


def avoid_each(mask: np.ndarray, points, r: int) -> np.ndarray:
    """mask without the square around each point in turn, skipping a point whose square would
    leave nothing (VPG's rule: the earlier failures keep being avoided)."""
    for pr, pc in points:
        m2 = mask.copy()
        m2[max(pr - r, 0): pr + r + 1, max(pc - r, 0): pc + r + 1] = False
        if m2.any():
            mask = m2
    return mask
