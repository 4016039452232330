"""From a depth image to the agents' heightmap: back-project, move to the workspace frame, grid.

Conventions (the contract of ``pushgrasp act``; see sim/rgbd_camera.py for the simulated camera):
depth is z-depth along the optical axis in metres, 0 = no reading, any resolution; intrinsics
fx, fy, cx, cy in pixels; camera_to_world a 4 × 4 transform with OpenCV camera axes (x right,
y down, z forward) into the workspace frame (origin at the workspace centre on the table, z up,
metres). The workspace (xmin, xmax, ymin, ymax) is cut into the agents' heightmap_size grid,
row ↔ −y and col ↔ +x as everywhere in pushgrasp (geometry.py).

Each cell takes the height of the point nearest its centre (not the highest point in it): the
top-down map samples heights at cell centres, and the maximum would widen every block by up to a
cell on each side, which is enough to close a finger's gap. Cells no point falls in (hidden
behind a block from a tilted camera, or with no reading) are reported in ``seen`` and set to
the table height 0, as VPG's pipeline does; heights are clipped to [0, ∞).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from pushgrasp.config import WORKSPACE_BOUNDS, SimConfig


@dataclass(frozen=True)
class Projection:
    heightmap: np.ndarray
    """float32 (n, n) metres above the table."""
    seen: np.ndarray
    """bool (n, n): at least one depth reading fell in the cell."""


def check_inputs(depth, intrinsics, camera_to_world) -> tuple[np.ndarray, np.ndarray]:
    """(depth as float64, 4 × 4 transform) or ValueError naming what is wrong."""
    d = np.asarray(depth)
    if d.ndim != 2 or d.size == 0:
        raise ValueError(f"depth must be a 2-D image, got shape {d.shape}")
    if not np.issubdtype(d.dtype, np.floating) and not np.issubdtype(d.dtype, np.integer):
        raise ValueError(f"depth must hold numbers, got dtype {d.dtype}")
    if (d.shape[1], d.shape[0]) != (int(intrinsics.width), int(intrinsics.height)):
        raise ValueError(f"depth is {d.shape[1]} × {d.shape[0]} but the intrinsics say "
                         f"{intrinsics.width} × {intrinsics.height}")
    t = np.asarray(camera_to_world, dtype=np.float64)
    if t.shape != (4, 4) or not np.all(np.isfinite(t)):
        raise ValueError("camera_to_world must be a finite 4 × 4 matrix")
    r = t[:3, :3]
    if not np.allclose(r.T @ r, np.eye(3), atol=1e-4) or np.linalg.det(r) < 0:
        raise ValueError("camera_to_world's rotation (top-left 3 × 3) must be orthonormal and "
                         "right-handed")
    if not np.allclose(t[3], [0, 0, 0, 1]):
        raise ValueError("camera_to_world's last row must be [0, 0, 0, 1]")
    return d.astype(np.float64), t


def heightmap_from_depth(depth, intrinsics, camera_to_world, workspace=WORKSPACE_BOUNDS,
                         size: int = SimConfig.heightmap_size) -> Projection:
    """The size × size heightmap of `workspace` (xmin, xmax, ymin, ymax, metres) seen in `depth`."""
    d, t = check_inputs(depth, intrinsics, camera_to_world)
    xmin, xmax, ymin, ymax = (float(w) for w in workspace)
    if not (xmax > xmin and ymax > ymin):
        raise ValueError(f"workspace must satisfy xmin < xmax and ymin < ymax, got {workspace}")
    # A pixel's point is z · (R · ray) + o, and R · ray depends only on the camera: cached, so
    # each call is a few multiply-adds per pixel and one scatter-min (640 × 480 in a few ms).
    z = d.reshape(-1)
    valid = (z > 0) & (z < np.inf)
    a_x, a_y, a_z = _rotated_rays(intrinsics, tuple(t[:3, :3].ravel()))
    sx, sy = (xmax - xmin) / size, (ymax - ymin) / size
    fcol = z * (a_x / sx) + (t[0, 3] - xmin) / sx  # cell coordinates, continuous
    frow = z * (-a_y / sy) + (ymax - t[1, 3]) / sy
    inside = valid & (fcol >= 0) & (fcol < size) & (frow >= 0) & (frow < size)
    idx = np.flatnonzero(inside)
    fcol, frow = fcol[idx], frow[idx]
    col, row = fcol.astype(np.int64), frow.astype(np.int64)  # floor: both are ≥ 0
    cell = row * size + col
    off = ((fcol - col - 0.5) * sx) ** 2 + ((frow - row - 0.5) * sy) ** 2
    # the nearest point of each cell: the smallest offset per cell, ties to the first pixel
    best = np.full(size * size, np.inf)
    np.minimum.at(best, cell, off)
    win = np.flatnonzero(off == best[cell])[::-1]  # the first pixel written last
    height = z[idx[win]] * a_z[idx[win]] + t[2, 3]
    hm = np.zeros(size * size)
    hm[cell[win]] = np.maximum(height, 0.0)
    seen = np.isfinite(best)
    return Projection(hm.reshape(size, size).astype(np.float32), seen.reshape(size, size))


@lru_cache(maxsize=8)
def _rotated_rays(intrinsics, rotation: tuple) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each pixel's ray (z component 1) rotated into the world frame: three (N,) arrays."""
    rays = intrinsics.rays()
    xn, yn = rays[:, 0], rays[:, 1]
    r = np.asarray(rotation).reshape(3, 3)
    out = tuple(r[i, 0] * xn + r[i, 1] * yn + r[i, 2] for i in range(3))
    for a in out:
        a.flags.writeable = False
    return out


# --------------------------------------------------------------------------- file formats
def load_depth(path) -> np.ndarray:
    """A depth image file: .npy of float metres, or a 16-bit PNG of millimetres; 0 = no reading."""
    import os

    path = str(path)
    if not os.path.isfile(path):
        raise ValueError(f"depth file {path!r} does not exist")
    if path.endswith(".npy"):
        try:
            d = np.load(path, allow_pickle=False)
        except Exception as err:  # ValueError, OSError, EOFError ...
            raise ValueError(f"depth file {path!r} is not a valid .npy array: {err}") from None
        if not np.issubdtype(d.dtype, np.floating):
            raise ValueError(f"depth file {path!r} must hold float metres, got dtype {d.dtype}")
        return d.astype(np.float64)
    if path.endswith(".png"):
        from PIL import Image

        try:
            img = Image.open(path)
            mode = img.mode
            d = np.asarray(img)
        except Exception as err:
            raise ValueError(f"depth file {path!r} is not a readable PNG: {err}") from None
        if mode not in ("I;16", "I;16B", "I") or d.ndim != 2:
            raise ValueError(f"depth file {path!r} must be a 16-bit single-channel PNG of "
                             f"millimetres, got mode {mode}")
        return d.astype(np.float64) / 1000.0
    raise ValueError(f"depth file {path!r} must be .npy (metres) or .png (16-bit millimetres)")


def _load_json(path, what: str) -> dict:
    import json
    import os

    if not os.path.isfile(str(path)):
        raise ValueError(f"{what} file {str(path)!r} does not exist")
    try:
        with open(path) as f:
            data = json.load(f)
    except (OSError, ValueError) as err:
        raise ValueError(f"{what} file {str(path)!r} is not valid JSON: {err}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{what} file {str(path)!r} must hold a JSON object")
    return data


def load_intrinsics(path):
    """K.json: {"fx", "fy", "cx", "cy", "width", "height"} in pixels → Intrinsics."""
    return parse_intrinsics(_load_json(path, "intrinsics"), f"intrinsics file {str(path)!r}")


def parse_intrinsics(k, where: str = "intrinsics"):
    """K.json's object (already parsed) → Intrinsics, or ValueError starting with `where`."""
    from pushgrasp.sim.rgbd_camera import Intrinsics

    if not isinstance(k, dict):
        raise ValueError(f"{where} must be a JSON object")
    values = {}
    for key in ("fx", "fy", "cx", "cy", "width", "height"):
        if key not in k:
            raise ValueError(f"{where}: missing field {key!r}")
        v = k[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
            raise ValueError(f"{where}: {key} must be a finite number")
        values[key] = v
    for key in ("fx", "fy", "width", "height"):
        if values[key] <= 0:
            raise ValueError(f"{where}: {key} must be positive")
    for key in ("width", "height"):
        if int(values[key]) != values[key]:
            raise ValueError(f"{where}: {key} must be an integer")
        values[key] = int(values[key])
    return Intrinsics(**values)


def load_pose(path) -> np.ndarray:
    """T.json: {"camera_to_world": 4 × 4} (OpenCV camera axes, workspace frame) → array."""
    return parse_pose(_load_json(path, "camera pose"), f"camera pose file {str(path)!r}")


def parse_pose(data, where: str = "camera pose") -> np.ndarray:
    """T.json's object (already parsed) → 4 × 4 array, or ValueError starting with `where`."""
    if not isinstance(data, dict):
        raise ValueError(f"{where} must be a JSON object")
    if "camera_to_world" not in data:
        raise ValueError(f"{where}: missing field 'camera_to_world'")
    try:
        t = np.asarray(data["camera_to_world"], dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: camera_to_world must be a 4 × 4 matrix of numbers") from None
    if t.shape != (4, 4):
        raise ValueError(f"{where}: camera_to_world must be 4 × 4, got shape {t.shape}")
    return t
