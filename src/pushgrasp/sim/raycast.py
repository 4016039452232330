"""Exact ray casting against objects of any convex parts, vectorised over rays and parts.

MuJoCo collides a mesh geom as the convex hull of its vertices and ray-casts its triangles;
every mesh part here *is* such a hull (sim.objects), so casting against the hull's face planes
meets exactly what MuJoCo collides with and what `mujoco.mj_ray` reports. Boxes are hulls of
six planes; spheres, ellipsoids, cylinders and capsules are cast as the exact primitives MuJoCo
simulates. tests/test_objects.py checks the maps against `mj_ray` at every pixel.

Why not MuJoCo's own casters: a `rangefinder` on an orthographic camera gives the same map but
tests every ray against every geom (≈15 ms for 25 objects of 8 parts on this machine), and
`mj_multiRay` casts from one point (a pinhole, not the top-down grid). Here each part is cast
only on the pixels under its bounding sphere, in one NumPy pass per part kind.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

HULL, ELLIPSOID, CYLINDER, CAPSULE = range(4)
"""Part kinds of the caster: face planes (box, mesh), quadrics (sphere, ellipsoid), and the two
swept primitives."""
_KIND = {"box": HULL, "mesh": HULL, "sphere": ELLIPSOID, "ellipsoid": ELLIPSOID,
         "cylinder": CYLINDER, "capsule": CAPSULE}
_EPS = 1e-12


@dataclass(frozen=True, eq=False)
class PartTable:
    """Every part of a scene's objects, in their object frames (built once per scene).

    kind (P,), obj (P,) the object index, pos (P, 3) and rot (P, 3, 3) in the object frame,
    size (P, 3) (ellipsoid radii; cylinder/capsule radius and half length), planes (P, F, 4)
    padded with planes that hold everywhere, radius (P,) about the part's origin."""

    kind: np.ndarray
    obj: np.ndarray
    pos: np.ndarray
    rot: np.ndarray
    size: np.ndarray
    planes: np.ndarray
    radius: np.ndarray

    @staticmethod
    def from_objects(specs) -> PartTable:
        parts = [(i, p) for i, s in enumerate(specs) for p in s.parts]
        hull = [p.planes() if p.type in ("box", "mesh") else np.zeros((0, 4)) for _, p in parts]
        nf = max([len(h) for h in hull] + [1])
        planes = np.zeros((len(parts), nf, 4))
        planes[..., 3] = 1.0  # padding: 0·x ≤ 1 holds everywhere
        for k, h in enumerate(hull):
            planes[k, :len(h)] = h
        size = np.zeros((len(parts), 3))
        for k, (_, p) in enumerate(parts):
            s = p.size * 3 if p.type == "sphere" else p.size
            size[k, :len(s)] = s
        return PartTable(np.array([_KIND[p.type] for _, p in parts], dtype=np.int64),
                         np.array([i for i, _ in parts], dtype=np.int64),
                         np.array([p.pos for _, p in parts], dtype=np.float64).reshape(-1, 3),
                         np.array([p.rot for _, p in parts]).reshape(-1, 3, 3), size, planes,
                         np.array([p.radius for _, p in parts], dtype=np.float64))

    def posed(self, body_pos: np.ndarray, body_rot: np.ndarray, active: np.ndarray) -> Posed:
        """The parts of the active objects in the world, objects at body_pos (K, 3) and
        body_rot (K, 3, 3)."""
        keep = np.asarray(active)[self.obj]
        obj = self.obj[keep]
        rb = body_rot[obj]
        return Posed(self.kind[keep], obj, np.einsum("pij,pj->pi", rb, self.pos[keep])
                     + body_pos[obj], rb @ self.rot[keep], self.size[keep], self.planes[keep],
                     self.radius[keep])


@dataclass(frozen=True, eq=False)
class Posed:
    """Parts placed in the world: the same fields as PartTable, pos and rot in the world."""

    kind: np.ndarray
    obj: np.ndarray
    pos: np.ndarray
    rot: np.ndarray
    size: np.ndarray
    planes: np.ndarray
    radius: np.ndarray

    def subset(self, mask: np.ndarray) -> Posed:
        return Posed(*(getattr(self, f)[mask] for f in
                       ("kind", "obj", "pos", "rot", "size", "planes", "radius")))


def _hull(o, d, planes):
    """Entry t, local normal and hit of rays o + t d (P, M, 3) into convex polytopes."""
    n, b = planes[..., :3], planes[..., 3]
    nt = np.swapaxes(n, 1, 2)
    num = b[:, None, :] - o @ nt
    nd = d @ nt  # (P, 1, F) for rays of one direction per part
    enter, leave = nd < -_EPS, nd > _EPS
    with np.errstate(divide="ignore", invalid="ignore"):
        t = num / nd
    t_in = np.where(enter, t, -np.inf)
    t_near = t_in.max(axis=-1)
    t_far = np.where(leave, t, np.inf).min(axis=-1)
    inside = ((num >= 0) | enter | leave).all(axis=-1)
    face = t_in.argmax(axis=-1)
    normal = np.take_along_axis(n, face[..., None], axis=1)  # (P, M, 3): the entry face's
    return t_near, normal, inside & (t_near <= t_far) & (t_far > 0)


def _quadric(o, d, radii):
    """Entry t, local normal and hit of rays into ellipsoids of the given radii (P, 3)."""
    r = radii[:, None, :]
    os_, ds = o / r, d / r
    a = (ds * ds).sum(-1)
    b = (os_ * ds).sum(-1)
    c = (os_ * os_).sum(-1) - 1
    disc = b * b - a * c
    root = np.sqrt(np.maximum(disc, 0))
    t_near = (-b - root) / a
    hit = (disc >= 0) & ((-b + root) / a > 0)
    return t_near, (o + t_near[..., None] * d) / (r * r), hit


def _cylinder(o, d, size, caps: bool = True):
    """Entry t, local normal and hit of rays into cylinders (radius, half length); without caps
    the side only, between the end planes (a capsule's middle)."""
    r, h = size[:, None, 0], size[:, None, 1]
    a = d[..., 0] ** 2 + d[..., 1] ** 2
    b = o[..., 0] * d[..., 0] + o[..., 1] * d[..., 1]
    c = o[..., 0] ** 2 + o[..., 1] ** 2 - r * r
    disc = b * b - a * c
    root = np.sqrt(np.maximum(disc, 0))
    along = a > _EPS
    with np.errstate(divide="ignore", invalid="ignore"):
        s_near = np.where(along, (-b - root) / a, np.where(c <= 0, -np.inf, np.inf))
        s_far = np.where(along, (-b + root) / a, np.where(c <= 0, np.inf, -np.inf))
        tz1, tz2 = (-h - o[..., 2]) / d[..., 2], (h - o[..., 2]) / d[..., 2]
    flat = np.abs(d[..., 2]) < _EPS
    inz = np.abs(o[..., 2]) <= h
    z_near = np.where(flat, np.where(inz, -np.inf, np.inf), np.minimum(tz1, tz2))
    z_far = np.where(flat, np.where(inz, np.inf, -np.inf), np.maximum(tz1, tz2))
    side_ok = (disc >= 0) | ~along
    if not caps:  # the side surface itself, where it lies between the end planes
        zs = o[..., 2] + np.where(np.isfinite(s_near), s_near, 0.0) * d[..., 2]
        hit = side_ok & along & (np.abs(zs) <= h) & (s_far > 0)
        p = o + np.where(np.isfinite(s_near), s_near, 0.0)[..., None] * d
        return s_near, p * [1.0, 1.0, 0.0], hit
    t_near = np.maximum(s_near, z_near)
    t_far = np.minimum(s_far, z_far)
    hit = side_ok & (t_near <= t_far) & (t_far > 0)
    p = o + np.where(np.isfinite(t_near), t_near, 0.0)[..., None] * d
    cap = z_near >= s_near
    normal = np.where(cap[..., None], np.stack([0 * p[..., 0], 0 * p[..., 1],
                                                np.sign(p[..., 2])], -1), p * [1.0, 1.0, 0.0])
    return t_near, normal, hit


def _capsule(o, d, size):
    """A capsule is the union of its side and two end spheres: the first entry of the three."""
    r, h = size[:, 0], size[:, 1]
    best = _cylinder(o, d, size, caps=False)
    for end in (-1.0, 1.0):
        shift = np.zeros_like(o)
        shift[..., 2] = end * h[:, None]
        t, n, hit = _quadric(o - shift, d, np.stack([r, r, r], -1))
        better = hit & (~best[2] | (t < best[0]))
        best = (np.where(better, t, best[0]), np.where(better[..., None], n, best[1]),
                best[2] | hit)
    return best


def entry(parts: Posed, origins: np.ndarray, dirs: np.ndarray):
    """(t, world normal, hit), each (P, M), of rays origins (P, M, 3) + t·dirs ((P, M, 3) or
    (P, 1, 3)) into each of the parts (all of one kind)."""
    o = (origins - parts.pos[:, None, :]) @ parts.rot  # into the part frame: Rᵀ(x − c)
    d = dirs @ parts.rot
    kind = int(parts.kind[0])
    if kind == HULL:
        t, n, hit = _hull(o, d, parts.planes)
    elif kind == ELLIPSOID:
        t, n, hit = _quadric(o, d, parts.size)
    elif kind == CYLINDER:
        t, n, hit = _cylinder(o, d, parts.size)
    else:
        t, n, hit = _capsule(o, d, parts.size)
    n = n @ np.swapaxes(parts.rot, 1, 2)
    n /= np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), _EPS)
    return t, n, hit


def cast_down(parts: Posed, centres: np.ndarray, x0: float, y0: float, pixel: float,
              top: float):
    """Vertical rays from height `top` down through every pixel centre (centres (H, W, 2), the
    grid's corner x0, y0, pixel side): (flat pixel index, height, object index, |normal z|) of
    every ray–part hit, each part cast on the pixels under its bounding circle."""
    n = centres.shape[0]
    out = [], [], [], []
    for kind in np.unique(parts.kind):
        group = parts.subset(parts.kind == kind)
        k = int(np.ceil(2 * group.radius.max() / pixel)) + 2
        col0 = np.floor((group.pos[:, 0] - group.radius - x0) / pixel).astype(np.int64)
        row0 = np.floor((y0 - group.pos[:, 1] - group.radius) / pixel).astype(np.int64)
        offs = np.arange(k)
        rows = (row0[:, None, None] + offs[None, :, None] + 0 * offs).reshape(len(col0), -1)
        cols = (col0[:, None, None] + 0 * offs[None, :, None] + offs).reshape(len(col0), -1)
        inside = (rows >= 0) & (rows < n) & (cols >= 0) & (cols < n)
        rows, cols = np.clip(rows, 0, n - 1), np.clip(cols, 0, n - 1)
        xy = centres[rows, cols]
        origins = np.concatenate([xy, np.full(xy.shape[:2] + (1,), top)], axis=-1)
        t, normal, hit = entry(group, origins, np.array([[[0.0, 0.0, -1.0]]]))
        hit &= inside
        out[0].append((rows * n + cols)[hit])
        out[1].append((top - t)[hit])
        out[2].append(np.broadcast_to(group.obj[:, None], hit.shape)[hit])
        out[3].append(np.abs(normal[..., 2])[hit])
    if not out[0]:
        empty = np.zeros(0)
        return empty.astype(np.int64), empty, empty.astype(np.int64), empty
    return tuple(np.concatenate(a) for a in out)


__all__ = ["PartTable", "Posed", "cast_down", "entry"]
