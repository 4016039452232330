"""The ``shape-clusters`` family: a few of VPG's toy shapes pressed together, plus loose ones.

VPG's 11 simulated test cases (``scenes/vpg_cases``, the ``vpg-cases`` suite) are arrangements
of 3–6 toy shapes, most of them laid side by side with no gap and one or two apart, built so that
a grasp alone struggles. Those 11 cases are a test suite, so nothing may be tuned on them. This
family draws new arrangements of the same kind from every seed, so that rules and thresholds for
them can be chosen on validation seeds (900 000+):

* 1–2 clusters (`CLUSTERS`), each a row of 2–5 shapes (`CLUSTER_SIZES`) or two such rows side
  by side, every neighbour 0–`TIGHT_MAX_GAP` (2 mm, as in VPG's and DIPN's hard cases) away;
* 0–2 loose shapes (`MAX_LOOSE`), at least one object in all and at most ``num_objects``;
* shapes from `sim.shapes.sample_shapes` (each fits the opening one way) in the proportions of
  VPG's cases (`KIND_WEIGHTS`), most of them turned so
  that their narrowest width lies along the row (`ACROSS_SHARE`), plus a few degrees
  (`YAW_JITTER`), and each cluster by a random yaw;
* a shape on its side (`SIDE_SHARE`) settles to whatever face it can rest on;
* placed exactly on the table, `TIGHT_EDGE_CLEARANCE` (6 cm) inside its edge, then settled.

Neighbours in a row are separated by a plane across the row (each object's extent along the row
comes from its hull's support function), so no two objects interpenetrate. Every draw comes from
the generator given: a seed fixes the scene.
"""

from __future__ import annotations

import mujoco
import numpy as np

from pushgrasp.config import SimConfig
from pushgrasp.sim import shapes
from pushgrasp.sim.families import CLUSTER_CLEARANCE, TIGHT_EDGE_CLEARANCE, TIGHT_MAX_GAP
from pushgrasp.sim.objects import ObjectSpec, parse_object

CLUSTERS = (1, 2)
"""Fewest and most clusters of a scene."""
CLUSTER_SIZES = (2, 5)
"""Fewest and most shapes in one row of a cluster."""
MAX_LOOSE = 2
"""Most loose shapes of a scene."""
TWO_ROWS_SHARE = 0.5
"""Chance that a cluster is two rows pressed side by side rather than one."""
ACROSS_SHARE = 0.25
"""Chance that a shape lies with its narrowest width across its row rather than along it. Along
the row (the rest), its neighbours press the faces a grasp would close on, as in VPG's cases."""
KIND_WEIGHTS = (10, 0, 9, 4, 11, 10, 1, 2)
"""How often each of shapes.SHAPE_KINDS (cube, brick, bar, slab, prism, arch, half-cylinder,
cylinder) appears in VPG's 11 test cases (their files' mesh ids; scenes/vpg_cases): the family
draws its shapes in the same proportions. Only the cases' make-up is used, not any result."""
TWIN_SHARE = 0.5
"""Chance that a shape's neighbour in its row is its twin (same kind and size), as the pairs of
arches, bars and prisms in VPG's cases; never three alike in a row."""
SIDE_SHARE = 0.3
"""Chance that a shape lies on its side (`ON_SIDE`), as the arches of VPG's first case."""
YAW_JITTER = np.radians(4.0)
"""Standard deviation of each shape's yaw about its quarter turn (rad): hand-laid, not exact."""
ROW_OFFSET = 0.01
"""Largest sideways offset (m) of a shape from its row's line."""
MAX_MISSES = 50
"""Clusters drawn anew, at most, when one finds no room on the table."""
LIFT = 0.0005
"""Height (m) above the table at which each object is placed before settling."""


def _rot_z(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


ON_SIDE = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
"""A quarter turn about the object's x axis: a shape on its side (an arch or a bar on a long
side face, a prism on its triangular end, a cylinder lying down)."""


def _extent(spec: ObjectSpec, rot: np.ndarray, axis: int) -> tuple[float, float]:
    """(lowest, highest) coordinate along world axis 0 (x) or 1 (y) of the hull turned by rot."""
    u = np.zeros((2, 3))
    u[0, axis], u[1, axis] = 1.0, -1.0
    s = spec.support(u @ rot)  # world directions in the object frame
    return float(-s[1]), float(s[0])


def _resting(rng: np.random.Generator) -> np.ndarray:
    """How a shape rests before its yaw: as built (resting face down) or on its side."""
    return ON_SIDE if rng.random() < SIDE_SHARE else np.eye(3)


def _spec(d: dict, i: int) -> ObjectSpec:
    return parse_object({**d, "name": f"shape {i}"}, where=f"shape-clusters object {i}")


def _row(specs: list[ObjectSpec], rng: np.random.Generator, y0: float) -> list[tuple]:
    """(spec, x, y, rot) of shapes laid along x from x = 0, each touching the last within the gap;
    a twin (the same spec as the last) lies as the last did, or turned half round, face to face."""
    out, x = [], 0.0
    for spec in specs:
        if out and spec is out[-1][0]:
            flip = np.pi if rng.random() < 0.5 else 0.0
            rot = _rot_z(flip + rng.normal(0.0, YAW_JITTER)) @ out[-1][3]
        else:
            rest = _resting(rng)
            turn = np.pi / 2 if rng.random() < ACROSS_SHARE else 0.0
            rot = _rot_z(turn - spec.narrowest_width(rest)[1] + rng.normal(0.0, YAW_JITTER)) @ rest
        lo, hi = _extent(spec, rot, 0)
        if out:
            x += rng.uniform(0.0, TIGHT_MAX_GAP)
        out.append((spec, x - lo, y0 + rng.uniform(-ROW_OFFSET, ROW_OFFSET), rot))
        x += hi - lo
    return out


def _cluster(n: int, rng: np.random.Generator, first: int) -> list[tuple]:
    """One cluster in its own frame, centred: (spec, x, y, rot) per shape."""
    two_rows = n >= 3 and rng.random() < TWO_ROWS_SHARE
    k = (n + 1) // 2 if two_rows else n
    specs = []
    for i, d in enumerate(shapes.sample_shapes(n, rng, KIND_WEIGHTS)):
        twin = bool(specs) and specs[-1] is not (specs[-2] if len(specs) > 1 else None)
        specs.append(specs[-1] if twin and rng.random() < TWIN_SHARE else _spec(d, first + i))
    laid = _row(specs[:k], rng, 0.0)
    if two_rows:  # the second row's lowest y just beyond the first row's highest
        top = max(y + _extent(s, r, 1)[1] for s, _, y, r in laid)
        second = _row(specs[k:], rng, 0.0)
        bottom = min(y + _extent(s, r, 1)[0] for s, _, y, r in second)
        shift = top - bottom + rng.uniform(0.0, TIGHT_MAX_GAP)
        laid += [(s, x, y + shift, r) for s, x, y, r in second]
    centre = np.mean([[x, y] for _, x, y, _ in laid], axis=0)
    return [(s, x - centre[0], y - centre[1], r) for s, x, y, r in laid]


def _pose(spec: ObjectSpec, xy, rot: np.ndarray) -> np.ndarray:
    """(x, y, z, qw, qx, qy, qz): its lowest point LIFT above the table."""
    low, _ = spec.extent_z(rot)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rot, dtype=np.float64).ravel())
    return np.array([xy[0], xy[1], LIFT - low, *quat])


def _free_spot(rng, limit: float, radius: float, discs: list) -> np.ndarray | None:
    """A centre for a disc of this radius inside ±limit and clear of every disc, or None."""
    if radius > limit:
        return None
    for _ in range(200):
        xy = rng.uniform(-(limit - radius), limit - radius, size=2)
        if all(np.hypot(*(xy - d[:2])) > radius + d[2] + CLUSTER_CLEARANCE for d in discs):
            return xy
    return None


def shape_cluster_scene(cfg: SimConfig, rng: np.random.Generator
                        ) -> tuple[list[ObjectSpec], np.ndarray]:
    """The objects of one scene and their poses (K, 7); see the module docstring."""
    limit = cfg.workspace_size / 2 - TIGHT_EDGE_CLEARANCE
    cap = max(1, cfg.num_objects)
    n_clusters = int(rng.integers(CLUSTERS[0], CLUSTERS[1] + 1))
    loose = int(rng.integers(0, MAX_LOOSE + 1))
    specs, poses, discs = [], [], []
    misses = 0
    while len(discs) < n_clusters and misses < MAX_MISSES:
        n = min(int(rng.integers(CLUSTER_SIZES[0], CLUSTER_SIZES[1] + 1)), cap - len(specs))
        if n < 2:
            break
        laid = _cluster(n, rng, len(specs))
        radius = max(np.hypot(x, y) + s.radius for s, x, y, _ in laid)
        xy = _free_spot(rng, limit, radius, discs)
        if xy is None:  # no room for this cluster: draw another
            misses += 1
            continue
        turn = rng.uniform(-np.pi, np.pi)
        r2 = _rot_z(turn)[:2, :2]
        for s, x, y, r in laid:
            specs.append(s)
            poses.append(_pose(s, xy + r2 @ np.array([x, y]), _rot_z(turn) @ r))
        discs.append(np.array([*xy, radius]))
    loose = max(loose, 1 - len(specs))  # never an empty table
    for d in shapes.sample_shapes(min(loose, cap - len(specs)), rng, KIND_WEIGHTS):
        s = _spec(d, len(specs))
        xy = _free_spot(rng, limit, s.radius, discs)
        if xy is None:
            continue
        specs.append(s)
        poses.append(_pose(s, xy, _rot_z(rng.uniform(-np.pi, np.pi)) @ _resting(rng)))
        discs.append(np.array([*xy, s.radius]))
    return specs, np.asarray(poses, dtype=np.float64).reshape(-1, 7)


__all__ = ["shape_cluster_scene"]
