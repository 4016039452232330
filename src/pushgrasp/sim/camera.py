"""Top-down orthographic heightmap and colour image, ray-cast against the blocks' boxes.

Every pixel casts a vertical ray; the height is the highest box surface it meets (the table is
z = 0). Casting analytically against the boxes (slab test, vectorized over blocks) is exact,
needs no OpenGL, and is what training, tests and evaluation use. The gripper is never seen
because only blocks are cast against.

Scenes of other objects go through the `*_parts` methods: the same maps, cast against every
part of the objects on the table (sim.raycast: hulls and MuJoCo's primitives, exactly what the
physics collides with). On a box scene the two paths agree to float precision; the box path
stays for box scenes because it is what the shipped weights saw.
"""

from __future__ import annotations

import numpy as np

from pushgrasp.config import SimConfig
from pushgrasp.geometry import pixel_centres
from pushgrasp.sim.raycast import Posed, cast_down

_RAY_TOP = 10.0  # ray origin height; far above anything on the table


class HeightmapCamera:
    """Precomputes the pixel grid for one SimConfig and casts rays against box lists."""

    def __init__(self, cfg: SimConfig):
        self.cfg = cfg
        self.n = cfg.heightmap_size
        self._centres = pixel_centres(cfg)  # (H, W, 2)
        self._x0 = -cfg.workspace_size / 2
        self._y0 = cfg.workspace_size / 2

    def _cast(self, pos: np.ndarray, rot: np.ndarray, half: np.ndarray):
        """Return (flat pixel index, height, box index, normal z) of every ray–box hit."""
        s, n = self.cfg.pixel_size, self.n
        if len(pos) == 0:
            empty = np.zeros(0)
            return empty.astype(np.int64), empty, empty.astype(np.int64), empty
        radius = np.linalg.norm(half, axis=1)
        k = int(np.ceil(2 * radius.max() / s)) + 2
        col0 = np.floor((pos[:, 0] - radius - self._x0) / s).astype(np.int64)
        row0 = np.floor((self._y0 - pos[:, 1] - radius) / s).astype(np.int64)
        offs = np.arange(k)
        rows = row0[:, None, None] + offs[None, :, None] + 0 * offs[None, None, :]
        cols = col0[:, None, None] + 0 * offs[None, :, None] + offs[None, None, :]
        rows, cols = rows.reshape(len(pos), -1), cols.reshape(len(pos), -1)
        inside = (rows >= 0) & (rows < n) & (cols >= 0) & (cols < n)
        rows_c, cols_c = np.clip(rows, 0, n - 1), np.clip(cols, 0, n - 1)
        xy = self._centres[rows_c, cols_c]  # (B, M, 2)
        origin = np.concatenate([xy, np.full(xy.shape[:2] + (1,), _RAY_TOP)], axis=-1)
        # Into each box frame: o' = Rᵀ(o − c); the ray direction (0, 0, −1) becomes −R[2, :].
        local = np.einsum("bji,bmj->bmi", rot, origin - pos[:, None, :])
        direction = -rot[:, 2, :]
        direction = np.where(np.abs(direction) < 1e-12, 1e-12, direction)
        inv = 1.0 / direction[:, None, :]
        t1 = (-half[:, None, :] - local) * inv
        t2 = (half[:, None, :] - local) * inv
        tmin = np.minimum(t1, t2)
        t_near = tmin.max(axis=-1)
        t_far = np.maximum(t1, t2).min(axis=-1)
        hit = inside & (t_near <= t_far) & (t_far > 0)
        face = tmin.argmax(axis=-1)  # box axis whose slab the ray entered last: the face hit
        normal_z = np.abs(np.take_along_axis(rot[:, 2, :][:, None, :].repeat(face.shape[1], 1),
                                             face[..., None], axis=-1)[..., 0])
        box = np.broadcast_to(np.arange(len(pos))[:, None], hit.shape)
        flat = (rows_c * n + cols_c)[hit]
        return flat, (_RAY_TOP - t_near)[hit], box[hit], normal_z[hit]

    def heightmap(self, pos: np.ndarray, rot: np.ndarray, half: np.ndarray) -> np.ndarray:
        """float32 (H, W) metres above the table for boxes at pos (B,3), rot (B,3,3), half (B,3)."""
        flat, height, _, _ = self._cast(pos, rot, half)
        hm = np.zeros(self.n * self.n)
        np.maximum.at(hm, flat, np.maximum(height, 0.0))
        return hm.reshape(self.n, self.n).astype(np.float32)

    def top_boxes(self, pos: np.ndarray, rot: np.ndarray, half: np.ndarray) -> np.ndarray:
        """int (H, W): index into the given boxes of the topmost box each pixel sees, −1 for
        bare table (ground truth for oracles)."""
        flat, height, box, _ = self._cast(pos, rot, half)
        n = self.n
        best = np.zeros(n * n)
        np.maximum.at(best, flat, height)
        top = height >= best[flat] - 1e-9
        ids = np.full(n * n, -1, dtype=np.int64)
        ids[flat[top]] = box[top]
        return ids.reshape(n, n)

    def color_image(self, pos, rot, half, rgb: np.ndarray, table_rgb=(0.55, 0.55, 0.58)):
        """uint8 (H, W, 3) top view: each pixel takes the colour of the topmost box, shaded by
        how squarely its face looks up, and darkened with depth for legibility."""
        flat, height, box, normal_z = self._cast(pos, rot, half)
        n = self.n
        best = np.zeros(n * n)
        np.maximum.at(best, flat, height)
        top = height >= best[flat] - 1e-9
        image = np.tile(np.asarray(table_rgb, dtype=np.float64), (n * n, 1))
        shade = 0.55 + 0.45 * normal_z[top]
        image[flat[top]] = rgb[box[top]] * shade[:, None]
        return (np.clip(image, 0, 1).reshape(n, n, 3) * 255).astype(np.uint8)

    # ----------------------------------------------------------- objects of any parts
    def _cast_parts(self, parts: Posed):
        return cast_down(parts, self._centres, self._x0, self._y0, self.cfg.pixel_size, _RAY_TOP)

    def heightmap_parts(self, parts: Posed) -> np.ndarray:
        """float32 (H, W) metres above the table of the placed parts (Scene.active_parts)."""
        flat, height, _, _ = self._cast_parts(parts)
        hm = np.zeros(self.n * self.n)
        np.maximum.at(hm, flat, np.maximum(height, 0.0))
        return hm.reshape(self.n, self.n).astype(np.float32)

    def _topmost(self, parts: Posed):
        """(flat pixel, object index, |normal z|) of the topmost hit of each pixel seen."""
        flat, height, obj, normal_z = self._cast_parts(parts)
        order = np.lexsort((-height, flat))  # per pixel, highest first
        flat, obj, normal_z = flat[order], obj[order], normal_z[order]
        first = np.ones(len(flat), dtype=bool)
        first[1:] = flat[1:] != flat[:-1]
        return flat[first], obj[first], normal_z[first]

    def top_objects(self, parts: Posed, ids: np.ndarray) -> np.ndarray:
        """int (H, W): index into `ids` (the objects on the table, ascending) of the topmost
        object each pixel sees, −1 for bare table (the object-scene `top_boxes`)."""
        flat, obj, _ = self._topmost(parts)
        out = np.full(self.n * self.n, -1, dtype=np.int64)
        out[flat] = np.searchsorted(ids, obj)
        return out.reshape(self.n, self.n)

    def color_image_parts(self, parts: Posed, rgb: np.ndarray, table_rgb=(0.55, 0.55, 0.58)):
        """uint8 (H, W, 3) top view of the placed parts, rgb (K, 3) per object (all objects,
        indexed as Posed.obj), shaded as `color_image`."""
        flat, obj, normal_z = self._topmost(parts)
        image = np.tile(np.asarray(table_rgb, dtype=np.float64), (self.n * self.n, 1))
        image[flat] = np.asarray(rgb)[obj] * (0.55 + 0.45 * normal_z)[:, None]
        return (np.clip(image, 0, 1).reshape(self.n, self.n, 3) * 255).astype(np.uint8)
