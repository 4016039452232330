"""Novel objects: pybullet's random_urdfs (vendored) and generated polytopes and compounds.

The vendored objects (src/pushgrasp/objects/novel, made by scripts/vendor_random_urdfs.py) are
split by their number: those ending in 0 are the held-out novel test suite, which no training or
tuning may see; the rest are for training. `sample_generated` makes further training objects:
random convex polytopes and compounds of two to four primitives. Every object is a format-2
object dict without a pose, centred on its bounding box and sized like VPG's blocks: its
narrowest horizontal width at most 5.5 cm (the 6.5 cm opening less a margin), its largest
dimension at most 10 cm.
"""

from __future__ import annotations

import copy
import functools
import json
from pathlib import Path

import numpy as np

from pushgrasp.sim.part_points import extent, matrix_to_quat, narrowest_width, object_points
from pushgrasp.sim.shapes import PALETTE

DATA_DIR = Path(__file__).resolve().parents[1] / "objects" / "novel"
MAX_WIDTH = 0.055
"""Generated objects are scaled so that their narrowest horizontal width is at most this (m)."""
MAX_DIMENSION = 0.10
PRIMITIVES = ("box", "cylinder", "capsule", "sphere", "ellipsoid")


@functools.cache
def _load(split: str) -> dict[str, dict]:
    return json.loads((DATA_DIR / f"{split}.json").read_text())["objects"]


def train_objects() -> dict[str, dict]:
    """The training random_urdfs objects (numbers not ending in 0), by three-digit number.
    Read once; each call returns fresh copies, so callers may change them."""
    return copy.deepcopy(_load("novel_train"))


def heldout_objects() -> dict[str, dict]:
    """The held-out novel test suite (random_urdfs numbers ending in 0), by number."""
    return copy.deepcopy(_load("novel_heldout"))


def _rotation(rng: np.random.Generator) -> np.ndarray:
    """A uniformly random rotation matrix."""
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def _fit_scale(points: np.ndarray, rng: np.random.Generator) -> float:
    """A scale that brings the narrowest width to a random 3.5–5.5 cm, capped by MAX_DIMENSION."""
    width = rng.uniform(0.035, MAX_WIDTH)
    return min(width / narrowest_width(points), MAX_DIMENSION / extent(points).max())


def random_polytope(rng: np.random.Generator) -> dict:
    """A convex polytope: 8–24 random points on a random ellipsoid (each one a hull vertex),
    turned at random and scaled to fit."""
    n = int(rng.integers(8, 25))
    dirs = rng.normal(size=(n, 3))
    pts = dirs / np.linalg.norm(dirs, axis=1, keepdims=True) * rng.uniform(0.5, 1.5, size=3)
    pts = pts @ _rotation(rng).T
    pts -= (pts.max(axis=0) + pts.min(axis=0)) / 2
    pts *= _fit_scale(pts, rng)
    rgb = PALETTE[int(rng.integers(len(PALETTE)))]
    return {"rgb": list(rgb), "parts": [{"type": "mesh", "vertices": np.round(pts, 4).tolist()}]}


def _primitive(kind: str, rng: np.random.Generator) -> tuple[dict, float]:
    """One primitive part at the origin (sizes in arbitrary units) and the radius of a ball
    about its centre that lies inside it."""
    if kind == "box":
        size = rng.uniform(0.3, 1.0, size=3)
    elif kind in ("cylinder", "capsule"):
        size = rng.uniform(0.2, 0.6, size=2)
    elif kind == "sphere":
        size = rng.uniform(0.3, 0.7, size=1)
    else:
        size = rng.uniform(0.3, 0.8, size=3)
    radius = float(size[0] if kind == "capsule" else size.min())
    quat = matrix_to_quat(_rotation(rng)).tolist()
    return {"type": kind, "size": size.tolist(), "quat": quat}, radius


def random_compound(rng: np.random.Generator) -> dict:
    """Two to four primitives, each centred inside the one before it (so the compound is one
    piece), scaled to fit."""
    parts, centre, last_radius = [], np.zeros(3), 0.0
    for i in range(int(rng.integers(2, 5))):
        part, radius = _primitive(PRIMITIVES[int(rng.integers(len(PRIMITIVES)))], rng)
        if i:
            step = rng.normal(size=3)
            centre = centre + step / np.linalg.norm(step) * 0.9 * last_radius
        part["pos"] = centre.tolist()
        parts.append(part)
        last_radius = radius
    obj = {"rgb": list(PALETTE[int(rng.integers(len(PALETTE)))]), "parts": parts}
    pts = object_points(obj)
    offset = (pts.max(axis=0) + pts.min(axis=0)) / 2
    scale = _fit_scale(pts - offset, rng)
    for part in parts:
        part["pos"] = np.round((np.asarray(part["pos"]) - offset) * scale, 5).tolist()
        part["size"] = np.round(np.asarray(part["size"]) * scale, 5).tolist()
        part["quat"] = np.round(part["quat"], 6).tolist()
    return obj


def sample_generated(rng: np.random.Generator) -> dict:
    """A generated training object: a random polytope or a compound of primitives, half and
    half; the same rng state gives the same object."""
    return random_polytope(rng) if rng.random() < 0.5 else random_compound(rng)
