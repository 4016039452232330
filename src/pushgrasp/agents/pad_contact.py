"""Where a closing finger pad first touches an object of convex parts, and the normals there.

A top-down parallel-jaw grasp closes its two flat pads along the horizontal closing axis u. A
pad covers a rectangle across u (finger_width wide, from the fingertips up finger_length) and
sweeps in along −u from the open position; it first touches the object at the points of the
union of the object's convex hulls, cut to the pad's slab (|t − t₀| ≤ w/2 across u, z in the
pad's band), that lie furthest along u. That maximum of a linear function over a convex part
cut by four planes is attained at a vertex of the cut polytope, so checking these candidates is
exact: the hull's vertices inside the slab, its edges' crossings of the slab's four planes, and
the four corner lines of the slab (along u) where they leave the hull. The contact's normals are
the outward normals of the hull facets that meet the contact (for a vertex or an edge, those of
every facet at it, not the whole normal cone between them: the conservative choice).

Parts are hulls: a box or mesh part exactly (the hull MuJoCo collides), a sphere, ellipsoid,
cylinder or capsule as the hull of CURVE_SEGMENTS points per ring (its facet normals within
180° / CURVE_SEGMENTS of the true surface normal, and the hull inside the true surface by
under 0.2 mm at 3 cm radius).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

CURVE_SEGMENTS = 32
"""Points per ring (and rings per half turn of a sphere) of a curved part's hull sample."""
TIE = 1e-7
"""Metres: candidates this close to the furthest one touch the pad together (face contacts)."""
_EPS = 1e-12


@dataclass(frozen=True, eq=False)
class Hull:
    """A convex hull: vertices (V, 3); facet normals (F, 3) and offsets (F,) with n·x ≤ b
    inside; edges (E, 2) as vertex pairs with the two facets on them (E, 2); each vertex's
    facets (V, D), padded with F (a facet that does not exist)."""

    vertices: np.ndarray
    normals: np.ndarray
    offsets: np.ndarray
    edges: np.ndarray
    edge_faces: np.ndarray
    vertex_faces: np.ndarray

    @staticmethod
    def of_points(points) -> Hull:
        from scipy.spatial import ConvexHull

        h = ConvexHull(np.asarray(points, dtype=np.float64))
        index = np.full(len(h.points), -1)
        index[h.vertices] = np.arange(len(h.vertices))
        tri = index[h.simplices]
        pairs = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
        faces = np.tile(np.arange(len(tri)), 3)
        edges, inverse = np.unique(pairs, axis=0, return_inverse=True)
        order = np.argsort(inverse.ravel(), kind="stable")
        edge_faces = faces[order].reshape(len(edges), 2)  # a closed hull: two facets per edge
        deg = np.bincount(tri.ravel(), minlength=len(h.vertices))
        vf = np.full((len(h.vertices), deg.max()), len(tri))
        slot = np.zeros(len(h.vertices), dtype=np.int64)
        for f, row in enumerate(tri):
            for v in row:
                vf[v, slot[v]] = f
                slot[v] += 1
        return Hull(h.points[h.vertices], h.equations[:, :3], -h.equations[:, 3], edges,
                    edge_faces, vf)

    def moved(self, pos, rot) -> Hull:
        """The hull placed by rotation rot (3, 3) and then translation pos (3,)."""
        rot, pos = np.asarray(rot, dtype=np.float64), np.asarray(pos, dtype=np.float64)
        n = self.normals @ rot.T
        return Hull(self.vertices @ rot.T + pos, n, self.offsets + n @ pos, self.edges,
                    self.edge_faces, self.vertex_faces)

    def centroid_volume(self) -> tuple[np.ndarray, float]:
        """(centroid (3,), volume) of the solid hull."""
        from scipy.spatial import ConvexHull

        h = ConvexHull(self.vertices)
        c0 = self.vertices.mean(axis=0)
        a, b, c = (self.vertices[h.simplices[:, k]] for k in range(3))
        vol = np.abs(np.einsum("ij,ij->i", a - c0, np.cross(b - c0, c - c0))) / 6
        cent = (a + b + c + c0) / 4
        return (vol[:, None] * cent).sum(axis=0) / vol.sum(), float(vol.sum())


def _ring(n: int) -> np.ndarray:
    a = 2 * np.pi * np.arange(n) / n
    return np.c_[np.cos(a), np.sin(a)]


def part_points(part) -> np.ndarray:
    """(N, 3) points whose hull is the part (curved parts sampled), in the part's own frame."""
    s, n = np.asarray(part.size, dtype=np.float64), CURVE_SEGMENTS
    if part.type == "mesh":
        return part.vertices
    if part.type == "box":
        return np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)]) * s
    ring = _ring(n)
    if part.type == "cylinder":
        return np.concatenate([np.c_[ring * s[0], np.full(n, z)] for z in (-s[1], s[1])])
    el = np.linspace(-np.pi / 2, np.pi / 2, n // 2 + 1)[1:-1]
    sphere = np.concatenate([np.c_[ring * np.cos(e), np.full(n, np.sin(e))] for e in el]
                            + [[[0, 0, -1], [0, 0, 1]]])
    if part.type in ("sphere", "ellipsoid"):
        return sphere * (s[0] if part.type == "sphere" else s)
    cap = sphere * s[0]  # capsule: two half-spheres at ±half length
    return np.concatenate([cap[cap[:, 2] <= 0] - [0, 0, s[1]], cap[cap[:, 2] >= 0] + [0, 0, s[1]]])


@lru_cache(maxsize=1024)
def object_hulls(spec) -> tuple[Hull, ...]:
    """The hulls of an ObjectSpec's parts in its object frame (cached per spec)."""
    return tuple(Hull.of_points(part_points(p)).moved(p.pos, p.rot) for p in spec.parts)


@lru_cache(maxsize=1024)
def object_centroid(spec) -> np.ndarray:
    """(3,) the volume centroid of the object's parts, object frame: its centre of mass at a
    uniform density (parts taken as disjoint)."""
    cv = [h.centroid_volume() for h in object_hulls(spec)]
    w = np.array([v for _, v in cv])
    return (np.array([c for c, _ in cv]) * w[:, None]).sum(axis=0) / w.sum()


def posed_hulls(spec, pos, rot) -> list[Hull]:
    """The object's hulls in the world, its frame at pos (3,) and rot (3, 3)."""
    return [h.moved(pos, rot) for h in object_hulls(spec)]


def _crossings(a, b, c, other_a, other_b, lo, hi, sa, sb):
    """(P, E) S at which edges a→b (coordinate values a, b (E,)) cross the planes c (P, 1), kept
    where the other slab coordinate there lies in [lo, hi] (P, 1); −inf elsewhere."""
    d = b - a
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = (c - a) / np.where(np.abs(d) > _EPS, d, np.nan)
    other = other_a + lam * (other_b - other_a)
    ok = (lam >= 0) & (lam <= 1) & (other >= lo) & (other <= hi)
    return np.where(ok, sa + lam * (sb - sa), -np.inf)


def first_contact(hull: Hull, d: np.ndarray, v: np.ndarray, t_lo, t_hi, z_lo, z_hi):
    """(S (P,), cos (P,)): for a pad sweeping along −d over the slab t ∈ [t_lo, t_hi] across
    (t = x·v) and z ∈ [z_lo, z_hi] (each (P,)), the furthest reach S = x·d of the hull there
    (−inf where the slab misses it) and the largest cosine between d and a facet normal at the
    contact (the nearest normal; −inf where missed)."""
    x, nrm = hull.vertices, hull.normals
    S, T, Z = x @ d, x @ v, x[:, 2]
    cf = np.append(nrm @ d, -np.inf)  # facet cosines; index F is "no facet"
    t_lo, t_hi, z_lo, z_hi = (np.asarray(q, dtype=np.float64)[:, None]
                              for q in (t_lo, t_hi, z_lo, z_hi))
    inside = (T >= t_lo) & (T <= t_hi) & (Z >= z_lo) & (Z <= z_hi)
    vals = [np.where(inside, S, -np.inf)]
    coss = [np.broadcast_to(cf[hull.vertex_faces].max(axis=1), inside.shape)]
    ea, eb = hull.edges[:, 0], hull.edges[:, 1]
    ecos = cf[hull.edge_faces].max(axis=1)
    for c in (t_lo, t_hi):
        vals.append(_crossings(T[ea], T[eb], c, Z[ea], Z[eb], z_lo, z_hi, S[ea], S[eb]))
        coss.append(np.broadcast_to(ecos, vals[-1].shape))
    for c in (z_lo, z_hi):
        vals.append(_crossings(Z[ea], Z[eb], c, T[ea], T[eb], t_lo, t_hi, S[ea], S[eb]))
        coss.append(np.broadcast_to(ecos, vals[-1].shape))
    a = cf[:-1]  # the slab's corner lines x = s d + t v + z ẑ, leaving the hull at n·x = b
    for t in (t_lo, t_hi):
        for z in (z_lo, z_hi):
            r = hull.offsets - t * (nrm @ v) - z * nrm[:, 2]  # (P, F): s·a ≤ r
            with np.errstate(divide="ignore", invalid="ignore"):
                q = r / np.where(np.abs(a) > _EPS, a, np.nan)
            hi = np.where(a > _EPS, q, np.inf).min(axis=1)
            lo = np.where(a < -_EPS, q, -np.inf).max(axis=1)
            par = np.where(np.abs(a) <= _EPS, r, np.inf).min(axis=1) >= -TIE
            hit = (lo <= hi + TIE) & par & np.isfinite(hi)
            vals.append(np.where(hit, hi, -np.inf)[:, None])
            at = (a > _EPS) & (q <= hi[:, None] + TIE)
            coss.append(np.where(at, a, -np.inf).max(axis=1)[:, None])
    val = np.concatenate(vals, axis=1)
    cos = np.concatenate([np.broadcast_to(c, (len(val), c.shape[1])) for c in coss], axis=1)
    best = val.max(axis=1)
    tied = val >= best[:, None] - TIE
    return best, np.where(tied & np.isfinite(val), cos, -np.inf).max(axis=1)


def object_contact(hulls, d, v, t_lo, t_hi, z_lo, z_hi):
    """`first_contact` on the union of an object's hulls: the furthest reach over them, and the
    nearest normal among the hulls that reach it."""
    res = [first_contact(h, d, v, t_lo, t_hi, z_lo, z_hi) for h in hulls]
    s = np.stack([r[0] for r in res])
    c = np.stack([r[1] for r in res])
    best = s.max(axis=0)
    return best, np.where(s >= best - TIE, c, -np.inf).max(axis=0)
