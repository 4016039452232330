"""A pinhole depth camera in the simulator (the paper's RGB-D camera, depth only).

Frames and units (the same contract as ``pushgrasp act``):

* world = the workspace frame: origin at the workspace centre on the table surface, z up, metres;
* camera = OpenCV axes: x right, y down, z forward (the optical axis); pixel (u, v) = (column, row);
* ``Intrinsics`` fx, fy, cx, cy in pixels, image width × height; a pixel's ray is
  ((u − cx) / fx, (v − cy) / fy, 1) in the camera frame;
* ``camera_to_world`` a 4 × 4 rigid transform; depth = z-depth along the optical axis, metres,
  0 where a ray meets nothing.

Depth is ray-cast analytically against the blocks' boxes and the table plane z = 0 (no OpenGL),
the same boxes the top-down heightmap camera casts against, so the two can be compared exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

CAMERA_HEIGHT = 0.5
"""The paper's camera: 0.5 m above the workspace centre, looking straight down."""


@dataclass(frozen=True)
class Intrinsics:
    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def rays(self) -> np.ndarray:
        """(height·width, 3) ray directions in the camera frame, z component 1, row-major."""
        v, u = np.mgrid[0:self.height, 0:self.width].astype(np.float64)
        return np.stack([(u - self.cx) / self.fx, (v - self.cy) / self.fy,
                         np.ones_like(u)], axis=-1).reshape(-1, 3)


def default_intrinsics(width: int = 640, height: int = 480, fov_deg: float = 70.0) -> Intrinsics:
    """A 640 × 480 camera with a 70° horizontal field of view: from 0.5 m it sees 0.70 × 0.52 m,
    the whole 0.5 m workspace."""
    f = (width / 2) / np.tan(np.radians(fov_deg) / 2)
    return Intrinsics(f, f, (width - 1) / 2, (height - 1) / 2, width, height)


def look_at(eye, target=(0.0, 0.0, 0.0), up_hint=(0.0, 1.0, 0.0)) -> np.ndarray:
    """4 × 4 camera_to_world of a camera at `eye` looking at `target` (OpenCV axes; image
    "up" (−y) as close to `up_hint` as the view allows)."""
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    z = target - eye
    z /= np.linalg.norm(z)
    y = -np.asarray(up_hint, float)
    y = y - z * (y @ z)
    if np.linalg.norm(y) < 1e-9:
        y = np.array([0.0, -1.0, 0.0]) - z * (-z[1])
    y /= np.linalg.norm(y)
    x = np.cross(y, z)
    t = np.eye(4)
    t[:3, 0], t[:3, 1], t[:3, 2], t[:3, 3] = x, y, z, eye
    return t


def overhead_pose(height: float = CAMERA_HEIGHT) -> np.ndarray:
    """The paper's pose: straight down from `height` above the workspace centre; image right is
    world +x, image down is world −y, so the image looks like the heightmap."""
    return look_at((0.0, 0.0, height), (0.0, 0.0, 0.0), up_hint=(0.0, 1.0, 0.0))


def depth_image(intrinsics: Intrinsics, camera_to_world: np.ndarray, pos: np.ndarray,
                rot: np.ndarray, half: np.ndarray) -> np.ndarray:
    """float32 (height, width) z-depth of boxes at pos (B, 3), rot (B, 3, 3), half (B, 3) and
    the table plane, seen by the camera."""
    t = np.asarray(camera_to_world, dtype=np.float64)
    origin = t[:3, 3]
    d = intrinsics.rays() @ t[:3, :3].T  # world directions; the ray parameter is the z-depth
    best = np.full(len(d), np.inf)
    down = d[:, 2] < -1e-12
    best[down] = -origin[2] / d[down, 2]  # the table, z = 0
    for c, r, h in zip(pos, rot, half):
        o_local = r.T @ (origin - c)
        d_local = d @ r
        d_local = np.where(np.abs(d_local) < 1e-12, 1e-12, d_local)
        t1 = (-h - o_local) / d_local
        t2 = (h - o_local) / d_local
        near = np.minimum(t1, t2).max(axis=1)
        far = np.maximum(t1, t2).min(axis=1)
        hit = (near <= far) & (near > 0)
        best = np.where(hit & (near < best), near, best)
    best[~np.isfinite(best)] = 0.0
    return best.reshape(intrinsics.height, intrinsics.width).astype(np.float32)
