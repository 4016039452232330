"""Scene families: how one episode's blocks are made, chosen by ``SimConfig.scene_family``.

* ``pile`` — blocks: ``num_objects`` (25) boxes, sides 2–5 cm; how they reach the table: dropped one
  by one within ``drop_radius`` (6 cm) of the centre; they spread over the 0.5 m table (today's
  scenes, unchanged)
* ``dense`` — blocks: ``num_objects`` boxes, sides 2–8 cm, at most one side > 5 cm (so every resting
  face has a side that fits the 6.5 cm opening); how they reach the table: dropped at random points
  of a ``dense_square`` (25 cm) square, as VPG's test piles
* ``packed`` — blocks: 10–``num_objects`` (≤ 25) boxes in packed clusters — rows, grids and slabs
  (some longer than the opening) laid edge to edge with gaps of 0–``packed_max_gap`` (5 mm, narrower
  than a finger), each cluster at a random yaw — plus 0–3 loose blocks; how they reach the table:
  placed exactly on the table, then settled
* ``tight`` — blocks: 2–4 flush clusters in which no block has a clear antipodal grasp
  (`tight_layout`): grids of cubes whose diagonal is wider than the opening, rows of "books" longer
  than the opening laid face to face, and a grid pressed against a row of books; gaps
  0–``TIGHT_MAX_GAP`` (2 mm), random yaws, plus 0–2 loose blocks; how they reach the table: placed
  exactly on the table, then settled
* ``shapes`` — objects: VPG's eight toy-block shapes (cube, brick, bar, slab, triangular prism,
  arch, half-cylinder, cylinder) with randomised dimensions (`sim.shapes.sample_shapes`), each
  kind equally likely; how they reach the table: dropped into a pile as the ``pile`` blocks
* ``novel`` — objects: training objects only, each one half the time a vendored random_urdfs
  object whose number does not end in 0 (`sim.novel.train_objects`) and otherwise a generated
  polytope or compound (`sim.novel.sample_generated`); how they reach the table: as ``shapes``
* ``novel-heldout`` — objects: distinct held-out random_urdfs objects (numbers ending in 0,
  `sim.novel.heldout_objects`), for evaluation only (config.check_training_family refuses it in
  every training stage); how they reach the table: as ``shapes``
* ``shape-clusters`` — objects: 1–2 clusters of VPG's toy shapes laid side by side 0–2 mm apart,
  plus 0–2 loose ones, at most 8 (`sim.shape_clusters`; the validation twin of the ``vpg-cases``
  suite); how they reach the table: placed exactly on the table, then settled
* ``mixture`` — one of pile, dense, packed, tight, shapes and novel per episode, drawn with
  ``mixture_weights`` (shapes and novel have weight 0 by default); as that family

The three object families hold ``num_objects`` objects; chosen by name (a Gymnasium id,
``--family``, a table suite) they default to config.OBJECT_FAMILY_OBJECTS (12;
config.family_num_objects).

Every family is deterministic per seed: all randomness comes from the generator `reset` is given.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from pushgrasp.config import GENERATED_FAMILIES, SCENE_FAMILIES, SimConfig
from pushgrasp.sim import novel, shapes
from pushgrasp.sim.objects import ObjectSpec, parse_object

PACKED_MIN_BLOCKS = 10
PACKED_MAX_BLOCKS = 25
PACKED_MAX_LOOSE = 3
CLUSTER_CLEARANCE = 0.03
"""Free space (m) kept between two clusters and between a cluster and a loose block, so that a
finger fits between them."""
EDGE_CLEARANCE = 0.03
"""Every block of a packed scene lies at least this far inside the workspace edge (m)."""


@dataclass(frozen=True)
class Layout:
    """Blocks placed exactly: half sizes (K, 3), poses (K, 7) = (x, y, z, qw, qx, qy, qz), and
    for packed scenes the cluster each block belongs to (−1 = loose) and the gaps laid."""

    half_sizes: np.ndarray
    poses: np.ndarray
    cluster: np.ndarray
    gaps: np.ndarray
    kinds: tuple[str, ...] = ()
    """Kind of each cluster, by cluster id (tight scenes: "cubes", "books" or "pressed")."""


def choose_family(cfg: SimConfig, rng: np.random.Generator) -> str:
    """The family of this episode: cfg.scene_family, or a draw from mixture_weights."""
    if cfg.scene_family != "mixture":
        return cfg.scene_family
    w = np.asarray(cfg.mixture_weights, dtype=np.float64)
    return GENERATED_FAMILIES[int(rng.choice(len(w), p=w / w.sum()))]


def dense_half_sizes(cfg: SimConfig, rng: np.random.Generator) -> np.ndarray:
    """(K, 3) half sizes for a dense scene: sides in [block_min_side, dense_max_side], at most one
    side longer than block_max_side (the others are redrawn within [min, block_max_side])."""
    k = cfg.num_objects
    sides = rng.uniform(cfg.block_min_side, cfg.dense_max_side, size=(k, 3))
    small = rng.uniform(cfg.block_min_side, cfg.block_max_side, size=(k, 3))
    for i in range(k):
        long = np.flatnonzero(sides[i] > cfg.block_max_side)
        for j in long[1:]:  # keep the first long side only
            sides[i, j] = small[i, j]
    return sides / 2


# --------------------------------------------------------------------------- packed
def _yaw_quat(yaw: float) -> np.ndarray:
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def _cluster(rng: np.random.Generator, cfg: SimConfig) -> tuple[np.ndarray, np.ndarray, list]:
    """One cluster in its own frame: half sizes (n, 3), centres (n, 2), gaps laid (m,)."""
    lo, hi, g = cfg.block_min_side, cfg.block_max_side, cfg.packed_max_gap
    kind = rng.choice(["row", "grid", "slabs"])
    halves, centres, gaps = [], [], []
    if kind == "row":  # blocks side by side along x, one shared depth
        n = int(rng.integers(2, 7))
        depth = rng.uniform(lo, hi)
        x = 0.0
        for i in range(n):
            w, h = rng.uniform(lo, hi), rng.uniform(lo, hi)
            if i:
                gap = rng.uniform(0, g)
                gaps.append(gap)
                x += gap
            halves.append([w / 2, depth / 2, h / 2])
            centres.append([x + w / 2, 0.0])
            x += w
    elif kind == "grid":  # r × c cells of one cube-like size
        r, c = int(rng.integers(2, 4)), int(rng.integers(2, 5))
        s = rng.uniform(max(lo, 0.03), hi)
        h = rng.uniform(lo, hi)
        gx, gy = rng.uniform(0, g, size=c - 1), rng.uniform(0, g, size=r - 1)
        gaps += list(gx) + list(gy)
        xs = np.concatenate([[0.0], np.cumsum(s + gx)])
        ys = np.concatenate([[0.0], np.cumsum(s + gy)])
        for yy in ys:
            for xx in xs:
                halves.append([s / 2, s / 2, h / 2])
                centres.append([xx, yy])
    else:  # long slabs side by side across their width
        n = int(rng.integers(2, 5))
        length = rng.uniform(0.06, 0.12)
        y = 0.0
        for i in range(n):
            w, h = rng.uniform(lo, 0.045), rng.uniform(lo, 0.04)
            if i:
                gap = rng.uniform(0, g)
                gaps.append(gap)
                y += gap
            halves.append([length / 2, w / 2, h / 2])
            centres.append([0.0, y + w / 2])
            y += w
    halves, centres = np.asarray(halves), np.asarray(centres)
    centres -= centres.mean(axis=0)
    return halves, centres, gaps


def _radius(halves: np.ndarray, centres: np.ndarray) -> float:
    return float(np.max(np.linalg.norm(centres, axis=1) + np.linalg.norm(halves[:, :2], axis=1)))


class _Placement:
    """Clusters and loose blocks laid on the table so far, and the discs (x, y, radius) they
    take; every draw comes from rng, in the order the calls are made."""

    def __init__(self, rng: np.random.Generator, limit: float):
        self.rng, self.limit = rng, limit
        self.halves, self.poses, self.cluster, self.gaps, self.discs = [], [], [], [], []

    def free_spot(self, radius: float):
        """A centre for a disc of this radius clear of every disc laid, or None after 200 tries."""
        for _ in range(200):
            xy = self.rng.uniform(-(self.limit - radius), self.limit - radius, size=2)
            if all(np.hypot(*(xy - d[:2])) > radius + d[2] + CLUSTER_CLEARANCE
                   for d in self.discs):
                return xy
        return None

    def add_cluster(self, halves: np.ndarray, centres: np.ndarray, gaps, xy, radius: float):
        """Lay a cluster (its own frame) at xy, turned by a random yaw."""
        yaw = self.rng.uniform(-np.pi, np.pi)
        rot = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
        k = len(self.discs)
        for hh, cc in zip(halves, centres):
            self.halves.append(hh)
            self.poses.append(np.concatenate([xy + rot @ cc, [hh[2]], _yaw_quat(yaw)]))
            self.cluster.append(k)
        self.gaps += list(gaps)
        self.discs.append(np.array([*xy, radius]))

    def add_loose(self, count: int, cfg: SimConfig) -> None:
        """Up to count loose blocks at free spots (fewer if the table is full)."""
        for _ in range(count):
            hh = self.rng.uniform(cfg.block_min_side, cfg.block_max_side, size=3) / 2
            radius = float(np.linalg.norm(hh[:2]))
            xy = self.free_spot(radius)
            if xy is None:
                break
            self.halves.append(hh)
            self.poses.append(np.concatenate([xy, [hh[2]],
                                              _yaw_quat(self.rng.uniform(-np.pi, np.pi))]))
            self.cluster.append(-1)
            self.discs.append(np.array([*xy, radius]))

    def layout(self, kinds: tuple[str, ...] = ()) -> Layout:
        return Layout(np.asarray(self.halves), np.asarray(self.poses), np.asarray(self.cluster),
                      np.asarray(self.gaps, dtype=np.float64), kinds)


def packed_layout(cfg: SimConfig, rng: np.random.Generator) -> Layout:
    """Packed clusters at random yaws and places, plus loose blocks; see the module table."""
    top = min(PACKED_MAX_BLOCKS, cfg.num_objects)
    target = int(rng.integers(min(PACKED_MIN_BLOCKS, top), top + 1))
    loose = int(rng.integers(0, PACKED_MAX_LOOSE + 1)) if target > 1 else 0
    laid = _Placement(rng, cfg.workspace_size / 2 - EDGE_CLEARANCE)
    misses = 0
    while len(laid.halves) < target - loose and misses < 50:
        h, c, gp = _cluster(rng, cfg)
        keep = target - loose - len(laid.halves)
        h, c = h[:keep], c[:keep]
        radius = _radius(h, c)
        xy = laid.free_spot(radius) if radius <= laid.limit / 2 else None
        if xy is None:
            misses += 1  # no room for this cluster: draw another
            continue
        laid.add_cluster(h, c, gp, xy, radius)
    laid.add_loose(loose, cfg)
    return laid.layout()


# --------------------------------------------------------------------------- tight
TIGHT_MAX_GAP = 0.002
"""Widest gap between neighbours in a tight cluster (m): VPG's and DIPN's hard cases use 0–2 mm."""
TIGHT_CLUSTERS = (2, 4)
"""Fewest and most clusters of a tight scene."""
TIGHT_MAX_LOOSE = 2
TIGHT_EDGE_CLEARANCE = 0.06
"""Every block of a tight scene lies at least this far inside the workspace edge (m): a flush
cluster needs pushes, and a 10 cm push or a failed grasp's nudge must not carry its blocks off
(at 3 cm, failed grasps on validation tight scenes squeezed a block off the table every episode)."""
TIGHT_HEIGHT_SPREAD = 0.01
"""Tops within a cluster differ by at most this (m), less than a grasp's depth below the top
(2 cm), so a finger always lands on a neighbour rather than passing over it."""
BOOK_THICKNESS = (0.034, 0.045)
"""Thickness of a "book" (m): one fits the opening, two side by side (≥ 6.8 cm) do not."""
FIT_MARGIN = 0.0025
"""Free space (m) the check of `blocked` asks for on each side of a finger, and the least by which
a block must be narrower than the opening to fit (the clearance margin of the grasp agent)."""


def cube_min_side(cfg: SimConfig) -> float:
    """Side of a cube whose diagonal is wider than the opening (no grasp across its corners)."""
    return cfg.gripper.max_opening / np.sqrt(2) + 0.002


def _tight_cluster(rng: np.random.Generator, cfg: SimConfig) -> tuple[np.ndarray, np.ndarray, list,
                                                                     str]:
    """One flush cluster in its own frame: half sizes (n, 3), centres (n, 2), gaps laid, kind."""
    g, opening = TIGHT_MAX_GAP, cfg.gripper.max_opening
    s_lo = cube_min_side(cfg)
    s_hi = max(cfg.block_max_side, s_lo + 0.001)
    kind = rng.choice(["cubes", "books", "pressed"])
    h0 = rng.uniform(0.03, 0.045)
    halves, centres, gaps = [], [], []

    def grid(rows, cols, s, x_start=0.0):
        gx, gy = rng.uniform(0, g, size=cols - 1), rng.uniform(0, g, size=rows - 1)
        gaps.extend(list(gx) + list(gy))
        xs = x_start + np.concatenate([[0.0], np.cumsum(s + gx)])
        ys = np.concatenate([[0.0], np.cumsum(s + gy)])
        ys -= ys.mean()
        for yy in ys:
            for xx in xs:
                halves.append([s / 2, s / 2, h0 / 2])
                centres.append([xx + s / 2, yy])
        return xs[-1] + s

    def books(n, length, x):
        for i in range(n):
            if i or x > 0:
                gap = rng.uniform(0, g)
                gaps.append(gap)
                x += gap
            w = rng.uniform(*BOOK_THICKNESS)
            h = rng.uniform(h0, h0 + TIGHT_HEIGHT_SPREAD)
            halves.append([w / 2, length / 2, h / 2])
            centres.append([x + w / 2, 0.0])
            x += w
        return x

    if kind == "cubes":
        grid(int(rng.integers(2, 4)), int(rng.integers(2, 4)), rng.uniform(s_lo, s_hi))
    elif kind == "books":
        books(int(rng.integers(3, 6)), rng.uniform(opening + 0.008, 0.10), 0.0)
    else:  # a 2 × 2 grid with books pressed against its side, no longer than the grid
        s = rng.uniform(s_lo, s_hi)
        end = grid(2, 2, s)
        books(int(rng.integers(2, 4)), rng.uniform(opening + 0.008, 2 * s), end)
    halves, centres = np.asarray(halves), np.asarray(centres)
    centres -= centres.mean(axis=0)
    return halves, centres, gaps, str(kind)


def blocked(halves: np.ndarray, centres: np.ndarray, i: int, cfg: SimConfig) -> bool:
    """Whether block i of one cluster (axis-aligned in the cluster frame) has no clear antipodal
    grasp: closing along either of its faces' axes, it is wider than the opening, or every
    placement of the two fingers (centre and lateral position in 1 mm steps, both fingers outside
    the block) puts a finger, widened by FIT_MARGIN, over a neighbour whose top is within the
    grasp's depth of block i's top."""
    gr = cfg.gripper
    o, t, w, m = gr.max_opening, gr.finger_thickness, gr.finger_width, FIT_MARGIN
    lo, hi = centres - halves[:, :2], centres + halves[:, :2]
    tops = 2 * halves[:, 2]
    others = [k for k in range(len(halves))
              if k != i and tops[k] > tops[i] - gr.grasp_depth - 0.003]
    if not others:
        return not any(hi[i, ax] - lo[i, ax] <= o - 2 * m for ax in (0, 1))
    ok, ko = np.asarray(others), None
    for ax in (0, 1):
        if hi[i, ax] - lo[i, ax] > o - 2 * m:
            continue
        lat = 1 - ax
        c = np.arange(hi[i, ax] - o / 2, lo[i, ax] + o / 2 + 1e-9, 0.001)[:, None, None]
        y = np.arange(lo[i, lat], hi[i, lat] + 1e-9, 0.001)[None, :, None]
        ko = (lo[ok, lat] < y + w / 2 + m) & (y - w / 2 - m < hi[ok, lat])  # (1, Y, K)
        left = (c - o / 2 - t - m < hi[ok, ax]) & (lo[ok, ax] < c - o / 2 + m)  # (C, 1, K)
        right = (c + o / 2 - m < hi[ok, ax]) & (lo[ok, ax] < c + o / 2 + t + m)
        if not ((left | right) & ko).any(axis=2).all():
            return False
    return True


def tight_layout(cfg: SimConfig, rng: np.random.Generator) -> Layout:
    """2–4 tight clusters at random yaws and places, plus 0–2 loose blocks; see the module
    table. Every clustered block is `blocked` (checked here; a cluster that fails is drawn anew)."""
    n_clusters = int(rng.integers(TIGHT_CLUSTERS[0], TIGHT_CLUSTERS[1] + 1))
    loose = int(rng.integers(0, TIGHT_MAX_LOOSE + 1))
    laid, kinds = _Placement(rng, cfg.workspace_size / 2 - TIGHT_EDGE_CLEARANCE), []
    misses = 0
    while len(laid.discs) < n_clusters and misses < 50 and len(laid.halves) < cfg.num_objects:
        h, c, gp, kind = _tight_cluster(rng, cfg)
        if (len(laid.halves) + len(h) > cfg.num_objects
                or not all(blocked(h, c, i, cfg) for i in range(len(h)))):
            misses += 1
            continue
        radius = _radius(h, c)
        xy = laid.free_spot(radius)
        if xy is None:
            misses += 1
            continue
        laid.add_cluster(h, c, gp, xy, radius)
        kinds.append(kind)
    if not laid.halves:  # fewer blocks allowed than any cluster holds: loose blocks only
        loose = max(loose, 1)
    laid.add_loose(min(loose, cfg.num_objects - len(laid.halves)), cfg)
    return laid.layout(tuple(kinds))


# --------------------------------------------------------------------------- objects
OBJECT_FAMILIES = ("shapes", "novel", "novel-heldout")
"""Families of objects other than boxes (sim.objects), dropped into a pile."""
NOVEL_VENDORED_SHARE = 0.5
"""Chance that an object of a ``novel`` scene is a vendored random_urdfs training object (else
a generated one)."""


@functools.cache
def _table(split: str) -> dict[str, dict]:
    """The vendored objects of one split ("train" or "heldout"), read once per process."""
    return novel.train_objects() if split == "train" else novel.heldout_objects()


@functools.cache
def _vendored(split: str, key: str) -> ObjectSpec:
    """One vendored random_urdfs object, parsed once per process (its hulls are the slow part)."""
    return _parse(_table(split)[key], f"random_urdfs {key}", f"novel {split} object {key}")


def _vendored_keys(split: str) -> tuple[str, ...]:
    return tuple(sorted(_table(split)))


def _parse(d: dict, name: str, where: str) -> ObjectSpec:
    return parse_object({**d, "name": name}, where=where)


def object_specs(family: str, cfg: SimConfig, rng: np.random.Generator) -> list[ObjectSpec]:
    """The cfg.num_objects objects (without poses) of one scene of an object family; every
    draw comes from rng."""
    n = cfg.num_objects
    if family == "shapes":
        return [_parse(d, f"shape {i}", f"shapes object {i}")
                for i, d in enumerate(shapes.sample_shapes(n, rng))]
    if family == "novel":
        keys, out = _vendored_keys("train"), []
        for i in range(n):
            if rng.random() < NOVEL_VENDORED_SHARE:
                out.append(_vendored("train", keys[int(rng.integers(len(keys)))]))
            else:
                out.append(_parse(novel.sample_generated(rng), f"generated {i}",
                                  f"novel generated object {i}"))
        return out
    if family == "novel-heldout":
        keys = _vendored_keys("heldout")
        picked = rng.choice(len(keys), size=min(n, len(keys)), replace=False)
        return [_vendored("heldout", keys[int(k)]) for k in picked]
    raise ValueError(f"{family!r} is not an object family; those are "
                     f"{', '.join(OBJECT_FAMILIES)}")


__all__ = ["OBJECT_FAMILIES", "SCENE_FAMILIES", "Layout", "blocked", "choose_family",
           "dense_half_sizes", "object_specs", "packed_layout", "tight_layout"]
