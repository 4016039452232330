"""The object data of issue 19: VPG's shapes, the VPG test cases and the novel objects.

Checked with a small geometry of its own (SciPy hulls of each part's vertices), not with the
helpers the data was made with: every object fits the 6.5 cm opening one way and has volume, the
arch is hollow, the VPG cases hold the published objects inside the workspace without
interpenetrating, and the novel split keeps numbers ending in 0 held out.
"""

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linprog
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

from pushgrasp.sim import novel, shapes

ROOT = Path(__file__).resolve().parents[1]
CASES_DIR = ROOT / "src" / "pushgrasp" / "scenes" / "vpg_cases"
OPENING = 0.065
FITS = OPENING - 0.004  # a few mm of margin
HALF_WORKSPACE = 0.25
# VPG's case files: blocks whose centre lies in VPG's workspace (the others are parked outside)
PUBLISHED_COUNTS = {"00": 4, "01": 5, "02": 3, "03": 5, "04": 5, "05": 6, "06": 3, "07": 6,
                    "08": 6, "09": 5, "10": 4}


def rotation(quat) -> np.ndarray:
    w, x, y, z = quat
    return Rotation.from_quat([x, y, z, w]).as_matrix()


def part_vertices(part: dict) -> np.ndarray:
    """Vertices whose hull is the part (round parts: a 32-gon / latitude rings), object frame."""
    kind, size = part["type"], np.asarray(part.get("size", ()), dtype=float)
    a = np.linspace(0, 2 * np.pi, 32, endpoint=False)
    ring = np.c_[np.cos(a), np.sin(a)]
    if kind == "box":
        v = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)]) * size
    elif kind == "cylinder":
        v = np.r_[np.c_[ring * size[0], -size[1] + 0 * a], np.c_[ring * size[0], size[1] + 0 * a]]
    elif kind in ("sphere", "ellipsoid", "capsule"):
        lat = np.linspace(-np.pi / 2, np.pi / 2, 11)
        ball = np.concatenate([np.c_[ring * np.cos(t), np.full(32, np.sin(t))] for t in lat])
        if kind == "capsule":
            v = np.r_[ball[ball[:, 2] >= 0] * size[0] + (0, 0, size[1]),
                      ball[ball[:, 2] <= 0] * size[0] - (0, 0, size[1])]
        else:
            v = ball * (size if kind == "ellipsoid" else size[0])
    else:
        assert kind == "mesh" and "vertices" in part, part
        v = np.asarray(part["vertices"], dtype=float) * part.get("scale", (1, 1, 1))
    if "quat" in part:
        v = v @ rotation(part["quat"]).T
    return v + part.get("pos", (0, 0, 0))


def placed(obj: dict) -> list[np.ndarray]:
    """Each part's vertices in the world, by the object's pose (none: its own frame)."""
    pose = obj.get("pose", [0, 0, 0, 1, 0, 0, 0])
    r = rotation(pose[3:])
    return [part_vertices(p) @ r.T + pose[:3] for p in obj["parts"]]


def hull_width(points: np.ndarray) -> float:
    """Narrowest horizontal width over all yaws: calipers on the footprint's hull edges."""
    xy = points[:, :2]
    hull = xy[ConvexHull(xy).vertices]
    edges = np.roll(hull, -1, axis=0) - hull
    normals = np.c_[-edges[:, 1], edges[:, 0]] / np.linalg.norm(edges, axis=1, keepdims=True)
    proj = hull @ normals.T
    return float((proj.max(axis=0) - proj.min(axis=0)).min())


def overlap_depth(a: np.ndarray, b: np.ndarray) -> float:
    """Largest t with a point at least t inside every face of both hulls (< 0: apart)."""
    eq = np.r_[ConvexHull(a).equations, ConvexHull(b).equations]
    res = linprog([0, 0, 0, -1], A_ub=np.c_[eq[:, :3], np.ones(len(eq))], b_ub=-eq[:, 3],
                  bounds=[(None, None)] * 3 + [(None, 1)], method="highs")
    return -res.fun


def check_object(obj: dict, max_vertices: int = 255) -> None:
    """Finite, every part a hull with volume, and graspable one way."""
    assert all(math.isfinite(v) for v in np.ravel(json.loads(json.dumps(obj)).get("rgb", [])))
    parts = placed(obj)
    for part, pts in zip(obj["parts"], parts):
        assert np.isfinite(pts).all(), part
        assert ConvexHull(pts).volume > 1e-9, part
        if part["type"] == "mesh":
            assert len(part["vertices"]) <= max_vertices
    assert hull_width(np.concatenate(parts)) <= FITS


@pytest.mark.parametrize("kind", shapes.SHAPE_KINDS)
def test_every_shape_kind_fits_the_opening_one_way_and_has_volume(kind):
    for seed in range(20):
        obj = shapes.sample_shape(kind, np.random.default_rng(seed))
        check_object(obj)
        pts = np.concatenate(placed(obj))
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        assert np.allclose((lo + hi) / 2, 0, atol=2e-4), "origin at the bounding-box centre"
        assert (hi - lo).max() <= 0.1 + 1e-6, "at most 10 cm long"
        assert (hi - lo).min() >= 0.01


@pytest.mark.parametrize("kind", shapes.SHAPE_KINDS)
def test_every_kind_at_vpgs_own_dimensions_fits_the_opening_and_spans_them(kind):
    obj = shapes.BUILDERS[kind](*shapes.VPG_DIMENSIONS[kind])
    check_object(obj)
    pts = np.concatenate(placed(obj))
    extent = np.sort(pts.max(axis=0) - pts.min(axis=0))
    assert extent[-1] == pytest.approx(0.10 if kind in ("brick", "bar", "prism", "arch")
                                       else 0.05, abs=1e-6)  # docs/objects.md's table


def test_sampling_is_deterministic_per_seed():
    def draw(seed):
        return json.dumps(shapes.sample_shapes(16, np.random.default_rng(seed)))

    assert draw(3) == draw(3) and draw(3) != draw(4)
    gen = [json.dumps(novel.sample_generated(np.random.default_rng(s))) for s in (5, 5, 6)]
    assert gen[0] == gen[1] != gen[2]


def _inside(points: np.ndarray, hulls: list[ConvexHull]) -> np.ndarray:
    """Which points lie inside any of the hulls."""
    return np.any([np.all(points @ h.equations[:, :3].T + h.equations[:, 3] <= 1e-9, axis=1)
                   for h in hulls], axis=0)


def test_the_arch_has_a_hollow_a_finger_and_a_heightmap_notice():
    for seed in range(20):
        obj = shapes.sample_shape("arch", np.random.default_rng(seed))
        parts = placed(obj)
        hulls = [ConvexHull(p) for p in parts]
        pts = np.concatenate(parts)
        bottom, top = pts[:, 2].min(), pts[:, 2].max()
        band = bottom + np.linspace(0.001, 0.4 * (top - bottom), 20)
        for x in (-0.015, 0.0, 0.015):  # the hollow is at least 3 cm wide
            ray = np.c_[np.full(20, x), np.zeros(20), band]
            assert not _inside(ray, hulls).any(), "the lower band under the crown is empty"
        assert _inside(np.array([[0, 0, top - 0.002]]), hulls).all(), "the crown is there"


def case_files():
    return sorted(CASES_DIR.glob("*.json"))


def test_there_is_one_file_per_vpg_case():
    assert [p.stem for p in case_files()] == [f"vpg_case_{c}" for c in PUBLISHED_COUNTS]


@pytest.mark.parametrize("path", case_files(), ids=lambda p: p.stem)
def test_vpg_case_holds_the_published_objects_in_the_workspace_apart(path):
    scene = json.loads(path.read_text())
    assert scene["format"] == 2 and scene["name"] == path.stem and scene["description"]
    objects = scene["objects"]
    assert len(objects) == PUBLISHED_COUNTS[path.stem[-2:]]
    parts = []
    for obj in objects:
        assert len(obj["pose"]) == 7 and abs(np.linalg.norm(obj["pose"][3:]) - 1) < 1e-4
        check_object(obj)
        world = placed(obj)
        pts = np.concatenate(world)
        assert np.abs(pts[:, :2]).max() < HALF_WORKSPACE and pts[:, 2].min() > 0
        parts.append(world)
    for i in range(len(parts)):
        for j in range(i):
            depth = max(overlap_depth(p, q) for p in parts[i] for q in parts[j])
            assert depth < 0, f"objects {i} and {j} interpenetrate by {depth * 1000:.2f} mm"


def test_the_novel_split_holds_out_every_number_ending_in_0():
    train, held = novel.train_objects(), novel.heldout_objects()
    assert len(train) > 700 and len(held) > 80
    assert all(k.endswith("0") for k in held) and not any(k.endswith("0") for k in train)
    assert not set(train) & set(held)
    assert all(len(k) == 3 and k.isdigit() for k in [*train, *held])


def test_every_novel_object_is_finite_graspable_and_small():
    for obj in [*novel.train_objects().values(), *novel.heldout_objects().values()]:
        check_object(obj, max_vertices=64)
        pts = np.concatenate(placed(obj))
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        assert (hi - lo).max() <= 0.1 + 1e-4 and np.abs(lo + hi).max() < 1e-3


def test_generated_novel_objects_are_finite_graspable_and_small():
    for seed in range(50):
        obj = novel.sample_generated(np.random.default_rng(seed))
        check_object(obj)
        assert np.ptp(np.concatenate(placed(obj)), axis=0).max() <= 0.1 + 1e-3


def test_the_vendored_data_is_a_few_megabytes_and_shipped_with_the_package():
    data = list((ROOT / "src" / "pushgrasp" / "objects" / "novel").iterdir())
    assert sum(p.stat().st_size for p in data) < 6e6
    assert any(p.name == "LICENSE-random_urdfs.txt" for p in data)
    pyproject = (ROOT / "pyproject.toml").read_text()
    assert '"scenes/vpg_cases/*.json"' in pyproject and '"objects/novel/*"' in pyproject
