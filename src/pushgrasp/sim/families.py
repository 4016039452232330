"""Scene families: how one episode's blocks are made, chosen by ``SimConfig.scene_family``.

| family | blocks | how they reach the table |
|---|---|---|
| ``pile`` | ``num_objects`` (25) boxes, sides 2–5 cm | dropped one by one within ``drop_radius`` (6 cm) of the centre; they spread over the 0.5 m table (today's scenes, unchanged) |
| ``dense`` | ``num_objects`` boxes, sides 2–8 cm, at most one side > 5 cm (so every resting face has a side that fits the 6.5 cm opening) | dropped at random points of a ``dense_square`` (25 cm) square, as VPG's test piles |
| ``packed`` | 10–``num_objects`` (≤ 25) boxes in packed clusters — rows, grids and slabs (some longer than the opening) laid edge to edge with gaps of 0–``packed_max_gap`` (5 mm, narrower than a finger), each cluster at a random yaw — plus 0–3 loose blocks | placed exactly on the table, then settled |
| ``mixture`` | one of the three above per episode, drawn with ``mixture_weights`` (pile, dense, packed) | as that family |

Every family is deterministic per seed: all randomness comes from the generator `reset` is given.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pushgrasp.config import SCENE_FAMILIES, SimConfig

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


def choose_family(cfg: SimConfig, rng: np.random.Generator) -> str:
    """The family of this episode: cfg.scene_family, or a draw from mixture_weights."""
    if cfg.scene_family != "mixture":
        return cfg.scene_family
    w = np.asarray(cfg.mixture_weights, dtype=np.float64)
    return ("pile", "dense", "packed")[int(rng.choice(3, p=w / w.sum()))]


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


def packed_layout(cfg: SimConfig, rng: np.random.Generator) -> Layout:
    """Packed clusters at random yaws and places, plus loose blocks; see the module table."""
    top = min(PACKED_MAX_BLOCKS, cfg.num_objects)
    target = int(rng.integers(min(PACKED_MIN_BLOCKS, top), top + 1))
    loose = int(rng.integers(0, PACKED_MAX_LOOSE + 1)) if target > 1 else 0
    limit = cfg.workspace_size / 2 - EDGE_CLEARANCE
    halves, poses, cluster, gaps, discs = [], [], [], [], []  # discs: (x, y, radius) taken

    def free_spot(radius: float):
        for _ in range(200):
            xy = rng.uniform(-(limit - radius), limit - radius, size=2)
            if all(np.hypot(*(xy - d[:2])) > radius + d[2] + CLUSTER_CLEARANCE for d in discs):
                return xy
        return None

    misses = 0
    while len(halves) < target - loose and misses < 50:
        h, c, gp = _cluster(rng, cfg)
        keep = target - loose - len(halves)
        h, c = h[:keep], c[:keep]
        radius = _radius(h, c)
        xy = free_spot(radius) if radius <= limit / 2 else None
        if xy is None:
            misses += 1  # no room for this cluster: draw another
            continue
        yaw = rng.uniform(-np.pi, np.pi)
        rot = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
        k = len(discs)
        for hh, cc in zip(h, c):
            p = xy + rot @ cc
            halves.append(hh)
            poses.append(np.concatenate([p, [hh[2]], _yaw_quat(yaw)]))
            cluster.append(k)
        gaps += gp
        discs.append(np.array([*xy, radius]))
    for _ in range(loose):
        hh = rng.uniform(cfg.block_min_side, cfg.block_max_side, size=3) / 2
        radius = float(np.linalg.norm(hh[:2]))
        xy = free_spot(radius)
        if xy is None:
            break
        halves.append(hh)
        poses.append(np.concatenate([xy, [hh[2]], _yaw_quat(rng.uniform(-np.pi, np.pi))]))
        cluster.append(-1)
        discs.append(np.array([*xy, radius]))
    return Layout(np.asarray(halves), np.asarray(poses), np.asarray(cluster),
                  np.asarray(gaps, dtype=np.float64))


__all__ = ["SCENE_FAMILIES", "Layout", "choose_family", "dense_half_sizes", "packed_layout"]
