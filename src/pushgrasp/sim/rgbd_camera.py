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
Scenes of other objects use `depth_image_parts`: the same camera cast against every part
(sim.raycast, what MuJoCo collides with and `mj_ray` reports).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from pushgrasp.sim.raycast import Posed, entry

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
        """(height·width, 3) ray directions in the camera frame, z component 1, row-major
        (computed once per camera: read-only)."""
        return _rays(self)


@lru_cache(maxsize=8)
def _rays(k: Intrinsics) -> np.ndarray:
    v, u = np.mgrid[0:k.height, 0:k.width].astype(np.float64)
    rays = np.stack([(u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones_like(u)], axis=-1)
    rays = rays.reshape(-1, 3)
    rays.flags.writeable = False
    return rays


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


@dataclass(frozen=True)
class DepthNoise:
    """A real depth camera's faults, on by option (``SimConfig.camera = "projected-noisy"``).

    * per-pixel Gaussian noise whose std grows with range, σ(z) = base + quad·(z − 0.4 m)²
      (the shape measured for structured-light sensors by Nguyen et al. 2012);
    * dropouts (0 = no reading) with probability ``dropout`` on depth edges, where the depth
      jumps by more than ``edge_jump`` to a neighbour (sensors lose the returns there);
    * a calibration error: the true pose differs from the one the user gives the projection by
      a rotation of ``calib_rot_deg`` about a random axis and ``calib_shift`` (m) in a random
      direction, drawn once per episode.
    """

    base: float = 0.0012
    quad: float = 0.0019
    dropout: float = 0.5
    edge_jump: float = 0.01
    calib_rot_deg: float = 0.5
    calib_shift: float = 0.002

    def miscalibrate(self, camera_to_world: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The true pose of a camera believed to be at camera_to_world."""
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        a = np.radians(self.calib_rot_deg)
        k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        r = np.eye(3) + np.sin(a) * k + (1 - np.cos(a)) * k @ k
        shift = rng.normal(size=3)
        t = np.array(camera_to_world, dtype=np.float64)
        t[:3, :3] = r @ t[:3, :3]
        t[:3, 3] += self.calib_shift * shift / np.linalg.norm(shift)
        return t

    def apply(self, depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """depth with range noise and edge dropouts."""
        d = depth.astype(np.float64)
        noisy = d + rng.normal(size=d.shape) * (self.base + self.quad * (d - 0.4) ** 2)
        jump = np.zeros(d.shape, dtype=bool)  # both pixels on either side of an edge
        jx = np.abs(np.diff(d, axis=1)) > self.edge_jump
        jy = np.abs(np.diff(d, axis=0)) > self.edge_jump
        jump[:, 1:] |= jx
        jump[:, :-1] |= jx
        jump[1:, :] |= jy
        jump[:-1, :] |= jy
        noisy[jump & (rng.uniform(size=d.shape) < self.dropout)] = 0.0
        noisy[d <= 0] = 0.0
        return noisy.astype(np.float32)


def depth_image(intrinsics: Intrinsics, camera_to_world: np.ndarray, pos: np.ndarray,
                rot: np.ndarray, half: np.ndarray) -> np.ndarray:
    """float32 (height, width) z-depth of boxes at pos (B, 3), rot (B, 3, 3), half (B, 3) and
    the table plane, seen by the camera."""
    t = np.asarray(camera_to_world, dtype=np.float64)
    origin, rot_cw = t[:3, 3], t[:3, :3]
    w, hgt = intrinsics.width, intrinsics.height
    d = (intrinsics.rays() @ rot_cw.T).reshape(hgt, w, 3)  # world directions; parameter = z-depth
    best = np.full((hgt, w), np.inf)
    down = d[..., 2] < -1e-12
    best[down] = -origin[2] / d[..., 2][down]  # the table, z = 0
    signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], float)
    for c, r, h in zip(pos, rot, half):
        # only the rays inside the image rectangle that bounds the box's projected corners
        corners = (c + (signs * h) @ r.T - origin) @ rot_cw  # camera frame
        if np.all(corners[:, 2] > 1e-6):
            u = intrinsics.fx * corners[:, 0] / corners[:, 2] + intrinsics.cx
            v = intrinsics.fy * corners[:, 1] / corners[:, 2] + intrinsics.cy
            u0, u1 = max(int(np.floor(u.min())) - 1, 0), min(int(np.ceil(u.max())) + 2, w)
            v0, v1 = max(int(np.floor(v.min())) - 1, 0), min(int(np.ceil(v.max())) + 2, hgt)
            if u0 >= u1 or v0 >= v1:
                continue
        else:  # the box reaches behind the camera: test every ray
            u0, u1, v0, v1 = 0, w, 0, hgt
        dd = d[v0:v1, u0:u1].reshape(-1, 3)
        o_local = r.T @ (origin - c)
        d_local = dd @ r
        d_local = np.where(np.abs(d_local) < 1e-12, 1e-12, d_local)
        t1 = (-h - o_local) / d_local
        t2 = (h - o_local) / d_local
        near = np.minimum(t1, t2).max(axis=1)
        far = np.maximum(t1, t2).min(axis=1)
        hit = (near <= far) & (near > 0)
        window = best[v0:v1, u0:u1].reshape(-1)
        best[v0:v1, u0:u1] = np.where(hit & (near < window), near, window).reshape(v1 - v0, u1 - u0)
    best[~np.isfinite(best)] = 0.0
    return best.astype(np.float32)


def _window(intrinsics: Intrinsics, t: np.ndarray, centre: np.ndarray, radius: float):
    """(u0, u1, v0, v1) image rectangle that holds a sphere's projection (the whole image
    when the sphere reaches behind the camera), or None when it lies outside the image."""
    w, hgt = intrinsics.width, intrinsics.height
    signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], float)
    corners = (centre + radius * signs - t[:3, 3]) @ t[:3, :3]  # a cube about the sphere
    if not np.all(corners[:, 2] > 1e-6):
        return 0, w, 0, hgt
    u = intrinsics.fx * corners[:, 0] / corners[:, 2] + intrinsics.cx
    v = intrinsics.fy * corners[:, 1] / corners[:, 2] + intrinsics.cy
    u0, u1 = max(int(np.floor(u.min())) - 1, 0), min(int(np.ceil(u.max())) + 2, w)
    v0, v1 = max(int(np.floor(v.min())) - 1, 0), min(int(np.ceil(v.max())) + 2, hgt)
    return None if u0 >= u1 or v0 >= v1 else (u0, u1, v0, v1)


def depth_image_parts(intrinsics: Intrinsics, camera_to_world: np.ndarray,
                      parts: Posed) -> np.ndarray:
    """float32 (height, width) z-depth of placed parts (Scene.active_parts) and the table
    plane, seen by the camera: `depth_image` for objects of any parts."""
    t = np.asarray(camera_to_world, dtype=np.float64)
    origin = t[:3, 3]
    w, hgt = intrinsics.width, intrinsics.height
    d = (intrinsics.rays() @ t[:3, :3].T).reshape(hgt, w, 3)  # parameter = z-depth
    best = np.full((hgt, w), np.inf)
    down = d[..., 2] < -1e-12
    best[down] = -origin[2] / d[..., 2][down]  # the table, z = 0
    for k in range(len(parts.kind)):
        box = _window(intrinsics, t, parts.pos[k], float(parts.radius[k]))
        if box is None:
            continue
        u0, u1, v0, v1 = box
        rays = d[v0:v1, u0:u1].reshape(1, -1, 3)
        near, _, hit = entry(parts.subset(np.arange(k, k + 1)), origin[None, None, :], rays)
        window = best[v0:v1, u0:u1].reshape(-1)
        closer = hit[0] & (near[0] > 0) & (near[0] < window)
        best[v0:v1, u0:u1] = np.where(closer, near[0], window).reshape(v1 - v0, u1 - u0)
    best[~np.isfinite(best)] = 0.0
    return best.astype(np.float32)
