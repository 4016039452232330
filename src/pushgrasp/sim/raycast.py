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

import dataclasses
from dataclasses import dataclass

import numpy as np

HULL, ELLIPSOID, CYLINDER, CAPSULE = range(4)
"""Part kinds of the caster: face planes (box, mesh), quadrics (sphere, ellipsoid), and the two
swept primitives."""
_KIND = {"box": HULL, "mesh": HULL, "sphere": ELLIPSOID, "ellipsoid": ELLIPSOID,
         "cylinder": CYLINDER, "capsule": CAPSULE}
_EPS = 1e-12
_MARGIN = 1e-9
"""m a part's x-y box is widened by before choosing the pixels it may cover."""


@dataclass(frozen=True, eq=False)
class _Parts:
    """Arrays of P parts: kind (P,), obj (P,) the object index, pos (P, 3) and rot (P, 3, 3),
    size (P, 3) (ellipsoid radii; cylinder/capsule radius and half length), planes (P, F, 4)
    padded with planes that hold everywhere, radius (P,) about the part's origin, vertices
    (P, V, 3) of a hull in its part frame (padded with repeats of its first)."""

    kind: np.ndarray
    obj: np.ndarray
    pos: np.ndarray
    rot: np.ndarray
    size: np.ndarray
    planes: np.ndarray
    radius: np.ndarray
    vertices: np.ndarray


class PartTable(_Parts):
    """Every part of a scene's objects, pos and rot in their object frames (built once per
    scene)."""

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
        local = [p.points() - np.asarray(p.pos) if p.type in ("box", "mesh") else np.zeros((1, 3))
                 for _, p in parts]  # points() is in the object frame: back to the part's
        local = [v @ p.rot for v, (_, p) in zip(local, parts)]
        nv = max([len(v) for v in local] + [1])
        verts = np.stack([np.concatenate([v, np.repeat(v[:1], nv - len(v), 0)]) for v in local]
                         ) if parts else np.zeros((0, 1, 3))
        return PartTable(np.array([_KIND[p.type] for _, p in parts], dtype=np.int64),
                         np.array([i for i, _ in parts], dtype=np.int64),
                         np.array([p.pos for _, p in parts], dtype=np.float64).reshape(-1, 3),
                         np.array([p.rot for _, p in parts]).reshape(-1, 3, 3), size, planes,
                         np.array([p.radius for _, p in parts], dtype=np.float64), verts)

    def posed(self, body_pos: np.ndarray, body_rot: np.ndarray, active: np.ndarray) -> Posed:
        """The parts of the active objects in the world, objects at body_pos (K, 3) and
        body_rot (K, 3, 3)."""
        keep = np.asarray(active)[self.obj]
        obj = self.obj[keep]
        rb = body_rot[obj]
        return Posed(self.kind[keep], obj, np.einsum("pij,pj->pi", rb, self.pos[keep])
                     + body_pos[obj], rb @ self.rot[keep], self.size[keep], self.planes[keep],
                     self.radius[keep], self.vertices[keep])


class Posed(_Parts):
    """Parts placed in the world: the fields of PartTable, pos and rot in the world."""

    def subset(self, mask: np.ndarray) -> Posed:
        return Posed(*(getattr(self, f.name)[mask] for f in dataclasses.fields(self)))

    def xy_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi), each (P, 2): the world x-y box that holds each part, exactly (from the
        support function of each kind along world x and y)."""
        r = self.rot[:, :2, :]  # world x and y in each part frame: rows of R
        half = np.zeros((len(self.kind), 2))
        lo, hi = np.zeros_like(half), np.zeros_like(half)
        hull = self.kind == HULL
        if hull.any():
            w = self.vertices[hull] @ np.swapaxes(r[hull], 1, 2)  # (P, V, 2) about the centre
            lo[hull], hi[hull] = w.min(axis=1), w.max(axis=1)
        s = self.size[:, None, :]
        axial = np.abs(r[..., 2])  # |cos| between world x/y and a cylinder's axis
        half = np.select([(self.kind == ELLIPSOID)[:, None], (self.kind == CYLINDER)[:, None]],
                         [np.linalg.norm(r * s, axis=-1),
                          s[..., 0] * np.sqrt(np.maximum(1 - axial ** 2, 0)) + s[..., 1] * axial],
                         s[..., 0] + s[..., 1] * axial)
        lo[~hull], hi[~hull] = -half[~hull], half[~hull]
        return self.pos[:, :2] + lo, self.pos[:, :2] + hi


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


def _pairs(lo, hi, x0: float, y0: float, pixel: float, n: int):
    """(part index, row, col) of every grid pixel whose centre lies in each part's x-y box
    (widened by _MARGIN against rounding), as flat arrays."""
    lo, hi = lo - _MARGIN, hi + _MARGIN
    c0 = np.clip(np.ceil((lo[:, 0] - x0) / pixel - 0.5).astype(np.int64), 0, n)
    c1 = np.clip(np.floor((hi[:, 0] - x0) / pixel - 0.5).astype(np.int64), -1, n - 1)
    r0 = np.clip(np.ceil((y0 - hi[:, 1]) / pixel - 0.5).astype(np.int64), 0, n)
    r1 = np.clip(np.floor((y0 - lo[:, 1]) / pixel - 0.5).astype(np.int64), -1, n - 1)
    w, h = np.maximum(c1 - c0 + 1, 0), np.maximum(r1 - r0 + 1, 0)
    counts = w * h
    part = np.repeat(np.arange(len(counts)), counts)
    idx = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    wp = np.maximum(w[part], 1)
    return part, r0[part] + idx // wp, c0[part] + idx % wp


def _hull_down(parts: Posed, part: np.ndarray, xy: np.ndarray, top: float):
    """(height, hit, |normal z|) of vertical rays at xy (N, 2) down into hull parts[part]: the
    top of a convex polytope over (x, y) is the lowest of its upward faces' planes there."""
    n_w = parts.planes[..., :3] @ np.swapaxes(parts.rot, 1, 2)  # world normals (P, F, 3)
    b_w = parts.planes[..., 3] + np.einsum("pfi,pi->pf", n_w, parts.pos)
    nz = n_w[..., 2]
    up, down = nz > _EPS, nz < -_EPS
    with np.errstate(divide="ignore"):
        inv = 1.0 / nz
    q = b_w[part] - xy[:, :1] * n_w[part, :, 0] - xy[:, 1:] * n_w[part, :, 1]
    z_up = q * np.where(up, inv, 0.0)[part] + np.where(up, 0.0, np.inf)[part]
    z_top = z_up.min(axis=-1)
    z_bot = (q * np.where(down, inv, 0.0)[part] + np.where(down, 0.0, -np.inf)[part]).max(-1)
    level = (q + np.where(up | down, np.inf, 0.0)[part]).min(axis=-1) >= 0
    hit = level & (z_top >= z_bot) & (z_top < top)
    normal_z = np.abs(np.take_along_axis(nz[part], z_up.argmin(axis=-1)[:, None], 1)[:, 0])
    return z_top, hit, normal_z


def cast_down(parts: Posed, centres: np.ndarray, x0: float, y0: float, pixel: float,
              top: float):
    """Vertical rays from height `top` down through every pixel centre (centres (H, W, 2), the
    grid's corner x0, y0, pixel side): (flat pixel index, height, object index, |normal z|) of
    every ray–part hit, each part cast only on the pixels over its exact x-y box."""
    n = centres.shape[0]
    lo, hi = parts.xy_bounds()
    part, rows, cols = _pairs(lo, hi, x0, y0, pixel, n)
    xy = centres[rows, cols]
    height = np.zeros(len(part))
    normal_z, hit = np.zeros(len(part)), np.zeros(len(part), dtype=bool)
    hull = parts.kind[part] == HULL
    if hull.any():
        height[hull], hit[hull], normal_z[hull] = _hull_down(parts, part[hull], xy[hull], top)
    rest = np.flatnonzero(~hull)
    for kind in np.unique(parts.kind[part[rest]]):
        sel = rest[parts.kind[part[rest]] == kind]
        p = part[sel]
        group = Posed(parts.kind[p], parts.obj[p], parts.pos[p], parts.rot[p], parts.size[p],
                      parts.planes[:0], parts.radius[p], parts.vertices[:0])
        origins = np.concatenate([xy[sel], np.full((len(sel), 1), top)], axis=1)[:, None, :]
        t, normal, ok = entry(group, origins, np.array([[[0.0, 0.0, -1.0]]]))
        height[sel], hit[sel], normal_z[sel] = top - t[:, 0], ok[:, 0], np.abs(normal[:, 0, 2])
    return (rows * n + cols)[hit], height[hit], parts.obj[part][hit], normal_z[hit]


__all__ = ["PartTable", "Posed", "cast_down", "entry"]
