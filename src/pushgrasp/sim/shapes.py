"""VPG's eight toy-block shapes as format-2 objects, at given or randomised dimensions.

VPG (Zeng et al. 2018) clears tables of wooden-block shapes built on a 5 cm module, up to 10 cm
long: a cube, a 1:2 brick, a long bar, a square slab, a triangular prism, an arch, a
half-cylinder and a cylinder (docs/objects.md gives the measured dimensions and their source).
Each builder here returns an object dict without a pose: ``{"rgb": [r, g, b], "parts": [...]}``,
in the object's own frame, whose origin is the centre of its bounding box and whose resting
face points down (−z). `sample_shape` draws the dimensions around VPG's so that every shape
still fits the gripper one way: its narrowest horizontal width is at most `FIT_WIDTH`.
"""

from __future__ import annotations

import numpy as np

OPENING = 0.065
"""The gripper's maximum opening (m)."""
FIT_MARGIN = 0.005
FIT_WIDTH = OPENING - FIT_MARGIN
"""Every shape has a horizontal width of at most this (m) at some yaw, so it can be grasped."""

SHAPE_KINDS = ("cube", "brick", "bar", "slab", "prism", "arch", "half_cylinder", "cylinder")

PALETTE = (
    (0.306, 0.475, 0.655), (0.349, 0.631, 0.310), (0.612, 0.459, 0.373), (0.949, 0.557, 0.169),
    (0.929, 0.788, 0.282), (0.729, 0.690, 0.675), (1.000, 0.341, 0.349), (0.690, 0.478, 0.631),
    (0.463, 0.718, 0.698), (1.000, 0.616, 0.655),
)
"""The ten Tableau colours VPG paints its blocks with."""

HALF_DISC_SEGMENTS = 12
"""Straight pieces of the half-cylinder's arc (a 12-gon half-disc: 26 vertices)."""


def _r(values) -> list[float]:
    """Numbers as plain floats rounded to 0.01 mm, so that files are short and stable."""
    return [round(float(v), 5) for v in values]


def _box(size, pos=(0.0, 0.0, 0.0)) -> dict:
    """A box part from its full side lengths (m), centred at pos."""
    part = {"type": "box", "size": _r(np.asarray(size) / 2)}
    if any(pos):
        part["pos"] = _r(pos)
    return part


def _object(parts: list[dict], rgb=PALETTE[0]) -> dict:
    return {"rgb": _r(rgb), "parts": parts}


def cube(side: float, rgb=PALETTE[0]) -> dict:
    """A cube with sides `side` (m)."""
    return _object([_box((side, side, side))], rgb)


def brick(length: float, width: float, height: float, rgb=PALETTE[0]) -> dict:
    """A cuboid lying on its largest face: length along x, width along y, height along z."""
    return _object([_box((length, width, height))], rgb)


def bar(length: float, width: float, height: float, rgb=PALETTE[0]) -> dict:
    """A long cuboid lying on its side; the same box as `brick`, named for what it is drawn as."""
    return brick(length, width, height, rgb)


def slab(side: float, thickness: float, rgb=PALETTE[0]) -> dict:
    """A square slab lying flat: side × side in the plane, thickness along z."""
    return _object([_box((side, side, thickness))], rgb)


def prism(base: float, height: float, depth: float, rgb=PALETTE[0]) -> dict:
    """A triangular prism resting on its base: an isosceles triangle (base along x, apex up)
    extruded `depth` along y. It has no pair of parallel faces across its triangle."""
    tri = [(-base / 2, -height / 2), (base / 2, -height / 2), (0.0, height / 2)]
    verts = [_r((x, y, z)) for y in (-depth / 2, depth / 2) for x, z in tri]
    return _object([{"type": "mesh", "vertices": verts}], rgb)


def arch(length: float, depth: float, height: float, hollow_width: float, hollow_height: float,
         rgb=PALETTE[0]) -> dict:
    """An arch of three boxes: two legs and a crown, with a hollow `hollow_width` × `hollow_height`
    under the crown, open along y. Length along x, depth along y."""
    leg = (length - hollow_width) / 2
    crown = height - hollow_height
    legs = [_box((leg, depth, hollow_height),
                 (s * (length - leg) / 2, 0.0, (hollow_height - height) / 2)) for s in (-1, 1)]
    top = _box((length, depth, crown), (0.0, 0.0, (height - crown) / 2))
    return _object(legs + [top], rgb)


def half_cylinder(radius: float, length: float, rgb=PALETTE[0]) -> dict:
    """Half a cylinder lying on its flat face: the half-disc in the xz plane (diameter along x),
    extruded `length` along y. A convex mesh of a `HALF_DISC_SEGMENTS`-gon half-disc."""
    a = np.linspace(0.0, np.pi, HALF_DISC_SEGMENTS + 1)
    arc = np.stack([radius * np.cos(a), radius * np.sin(a) - radius / 2], axis=1)
    verts = [_r((x, y, z)) for y in (-length / 2, length / 2) for x, z in arc]
    return _object([{"type": "mesh", "vertices": verts}], rgb)


def cylinder(radius: float, height: float, rgb=PALETTE[0]) -> dict:
    """A cylinder standing on one end: axis along z."""
    return _object([{"type": "cylinder", "size": _r((radius, height / 2))}], rgb)


def _dimensions(kind: str, rng: np.random.Generator) -> tuple:
    """Random dimensions (m) for one shape kind, around VPG's 5 cm module."""
    u = rng.uniform
    if kind == "cube":
        return (u(0.035, 0.06),)
    if kind == "brick":
        w = u(0.035, 0.05)
        return (min(0.10, 2 * w * u(0.9, 1.1)), w, w / 2 * u(0.8, 1.25))
    if kind == "bar":
        w = u(0.035, 0.055)
        return (u(0.08, 0.10), w, w * u(0.8, 1.1))
    if kind == "slab":
        return (u(0.04, 0.06), u(0.015, 0.03))
    if kind == "prism":
        base = u(0.06, 0.10)
        return (base, base / 2 * u(0.8, 1.2), u(0.035, 0.055))
    if kind == "arch":
        length, height = u(0.08, 0.10), u(0.04, 0.06)
        return (length, u(0.035, 0.055), height, length * u(0.45, 0.55), height * u(0.45, 0.6))
    if kind == "half_cylinder":
        return (u(0.02, 0.03), u(0.035, 0.06))
    if kind == "cylinder":
        return (u(0.018, 0.03), u(0.03, 0.08))
    raise ValueError(f"unknown shape kind {kind!r}; known: {', '.join(SHAPE_KINDS)}")


VPG_DIMENSIONS = {
    "cube": (0.05,), "brick": (0.10, 0.05, 0.025), "bar": (0.10, 0.05, 0.05),
    "slab": (0.05, 0.025), "prism": (0.10, 0.05, 0.05),
    "arch": (0.10, 0.05, 0.05, 0.05, 0.025), "half_cylinder": (0.025, 0.05),
    "cylinder": (0.0224, 0.05),
}
"""VPG's own dimensions of each kind (m; its meshes 0–8.obj, docs/objects.md), as the builders'
arguments: the arch's half-disc hollow of radius 2.5 cm becomes a 5 × 2.5 cm rectangle."""


BUILDERS = {"cube": cube, "brick": brick, "bar": bar, "slab": slab, "prism": prism, "arch": arch,
            "half_cylinder": half_cylinder, "cylinder": cylinder}


def sample_shape(kind: str, rng: np.random.Generator) -> dict:
    """One shape of `kind` with random dimensions and colour; the same rng state gives the same
    object."""
    dims = _dimensions(kind, rng)
    rgb = PALETTE[int(rng.integers(len(PALETTE)))]
    return BUILDERS[kind](*dims, rgb=rgb)


def sample_shapes(n: int, rng: np.random.Generator, weights=None) -> list[dict]:
    """n shapes, each of a kind drawn from SHAPE_KINDS uniformly or with these weights (one per
    kind, in SHAPE_KINDS' order)."""
    if weights is None:
        kinds = rng.integers(len(SHAPE_KINDS), size=n)
    else:
        w = np.asarray(weights, dtype=np.float64)
        kinds = rng.choice(len(SHAPE_KINDS), size=n, p=w / w.sum())
    return [sample_shape(SHAPE_KINDS[int(k)], rng) for k in kinds]
