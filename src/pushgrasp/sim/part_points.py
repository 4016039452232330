"""Points that span each part of a format-2 object, and the widths the gripper cares about.

A part is used as its convex hull, so a finite set of points whose hull is (or closely bounds)
the part is enough to measure an object: its bounding box, and its narrowest horizontal width
over all yaws (the widest side it can still be grasped across is the narrowest one). The shape
families use these to size what they draw; nothing here needs SciPy or MuJoCo.
"""

from __future__ import annotations

import numpy as np

from pushgrasp.sim.objects import quat_to_rot

ROUND_SEGMENTS = 24
"""Points per circle when a round part is turned into points (a 24-gon is within 0.9 % of the
circle's radius)."""


def matrix_to_quat(m) -> np.ndarray:
    """Unit quaternion (w, x, y, z) with w >= 0 of a rotation matrix."""
    m = np.asarray(m, dtype=np.float64)
    t = np.trace(m)
    if t > 0:
        s = 2.0 * np.sqrt(t + 1.0)
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
        q = [0.0] * 4
        q[0] = (m[k, j] - m[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (m[j, i] + m[i, j]) / s
        q[1 + k] = (m[k, i] + m[i, k]) / s
    q = np.asarray(q)
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def _circle(radius: float, n: int = ROUND_SEGMENTS) -> np.ndarray:
    a = 2 * np.pi * np.arange(n) / n
    return np.stack([radius * np.cos(a), radius * np.sin(a)], axis=1)


def _local_points(part: dict) -> np.ndarray:
    """Points of one part in its own frame (before its pos and quat)."""
    kind, size = part["type"], np.asarray(part.get("size", ()), dtype=np.float64)
    if kind == "box":
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        return signs * size
    if kind == "cylinder":
        ring = _circle(size[0])
        return np.concatenate([np.c_[ring, np.full(len(ring), z)] for z in (-size[1], size[1])])
    if kind == "capsule":
        ball = _unit_sphere() * size[0]
        top, bottom = ball[ball[:, 2] >= 0], ball[ball[:, 2] <= 0]
        return np.concatenate([top + (0, 0, size[1]), bottom - (0, 0, size[1])])
    if kind in ("sphere", "ellipsoid"):
        radii = np.broadcast_to(size, (3,)) if kind == "ellipsoid" else np.repeat(size[0], 3)
        return _unit_sphere() * radii
    if kind == "mesh":
        if "vertices" not in part:
            raise ValueError("a mesh part from a file has no points here; inline its vertices")
        return np.asarray(part["vertices"], dtype=np.float64) * part.get("scale", (1, 1, 1))
    raise ValueError(f"unknown part type {kind!r}")


def _unit_sphere() -> np.ndarray:
    """Points on the unit sphere: rings of latitude plus the poles."""
    rings = [np.c_[_circle(np.cos(lat)), np.full(ROUND_SEGMENTS, np.sin(lat))]
             for lat in np.linspace(-np.pi / 2, np.pi / 2, 9)[1:-1]]
    return np.concatenate(rings + [np.array([[0.0, 0, -1], [0.0, 0, 1]])])


def part_points(part: dict) -> np.ndarray:
    """(N, 3) points of one part in the object frame, its pos and quat applied."""
    pts = _local_points(part)
    if "quat" in part:
        pts = pts @ quat_to_rot(part["quat"]).T
    return pts + np.asarray(part.get("pos", (0, 0, 0)), dtype=np.float64)


def object_points(obj: dict) -> np.ndarray:
    """(N, 3) points of every part of an object, in the object frame."""
    return np.concatenate([part_points(p) for p in obj["parts"]])


def hull_2d(xy: np.ndarray) -> np.ndarray:
    """Vertices of the convex hull of (N, 2) points, counter-clockwise (monotone chain)."""
    pts = np.unique(np.round(np.asarray(xy, dtype=np.float64), 12), axis=0)
    if len(pts) < 3:
        return pts

    def turns_left(o, a, b) -> bool:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]) > 0

    def half(points):
        out = []
        for p in points:
            while len(out) >= 2 and not turns_left(out[-2], out[-1], p):
                out.pop()
            out.append(p)
        return out[:-1]

    return np.array(half(pts) + half(pts[::-1]))


def narrowest_width(points: np.ndarray) -> float:
    """Narrowest horizontal width of points over all yaws (m): the smallest distance between two
    parallel vertical planes enclosing them, found along the edge normals of the footprint hull."""
    hull = hull_2d(np.asarray(points)[:, :2])
    if len(hull) < 3:
        return 0.0
    edges = np.roll(hull, -1, axis=0) - hull
    normals = np.stack([-edges[:, 1], edges[:, 0]], axis=1)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    proj = hull @ normals.T
    return float((proj.max(axis=0) - proj.min(axis=0)).min())


def extent(points: np.ndarray) -> np.ndarray:
    """(3,) side lengths of the axis-aligned bounding box of points."""
    p = np.asarray(points)
    return p.max(axis=0) - p.min(axis=0)
