"""Vendor pybullet's random_urdfs as format-2 objects: src/pushgrasp/objects/novel/novel_*.json.

    python scripts/vendor_random_urdfs.py [WHEEL_OR_PYBULLET_DATA]

The source is the pybullet wheel (a .whl is read as the zip it is; nothing is installed) or an
unpacked pybullet_data folder; by default the wheel under /opt/pypi-more/files. Its
pybullet_data/random_urdfs holds 1000 procedurally generated objects (zlib licence, notice in
LICENSE-random_urdfs.txt), each an OBJ already split into convex pieces (``o convex_N``) and a
URDF giving its scale. For each object this script

* scales the pieces as the URDF does, then takes each piece's convex hull;
* drops the object if a vertex is not finite (168 is all NaN) or a piece has no volume, and
  keeps only objects of at most `MAX_PIECES` pieces (the 65 others, of 17 to 127 pieces, are
  slow to simulate and would double the vendored size);
* recentres it on its bounding-box centre and rescales it uniformly so that its narrowest
  horizontal width is `TARGET_WIDTH` (the 6.5 cm opening less a margin), or less where that
  is needed to keep its largest dimension at most `MAX_DIMENSION`;
* keeps at most `MAX_HULL_VERTICES` hull vertices per piece (farthest-point order, which is
  deterministic), rounded to 0.1 mm; a piece left under 1 mm³ (a sliver, or flat after
  rounding) is left out, as below what the physics resolves.

Objects whose number ends in 0 go to the held-out novel test suite (novel_heldout.json), the
others to training (novel_train.json). Rerunning gives identical files.
"""

from __future__ import annotations

import json
import re
import sys
import zipfile
from pathlib import Path

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from pushgrasp.sim.part_points import extent, narrowest_width

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "src" / "pushgrasp" / "objects" / "novel"
DEFAULT_SOURCE = Path("/opt/pypi-more/files/pybullet-3.2.7-cp311-cp311-manylinux_2_17_x86_64"
                      ".manylinux2014_x86_64.whl")
PREFIX = "pybullet_data/random_urdfs/"
TARGET_WIDTH = 0.05
"""Narrowest horizontal width (m) an object is scaled to: 1.5 cm inside the 6.5 cm opening."""
MAX_DIMENSION = 0.10
MAX_HULL_VERTICES = 64
MAX_PIECES = 16
MIN_PIECE_VOLUME = 1e-9
"""A piece smaller than 1 mm³ after rescaling and rounding is left out (m³)."""
DECIMALS = 4


class Source:
    """Text files of pybullet_data, from a wheel (zip) or a folder."""

    def __init__(self, path: Path):
        self.zip = zipfile.ZipFile(path) if path.is_file() else None
        self.root = path

    def names(self) -> list[str]:
        if self.zip:
            return self.zip.namelist()
        return [f"{PREFIX}{p.relative_to(self.root / 'random_urdfs')}"
                for p in (self.root / "random_urdfs").rglob("*")]

    def read(self, name: str) -> str:
        if self.zip:
            return self.zip.read(name).decode()
        return (self.root / name.removeprefix("pybullet_data/")).read_text()


def object_numbers(src: Source) -> list[str]:
    found = {m.group(1) for n in src.names() if (m := re.match(PREFIX + r"(\d{3})/\1\.obj$", n))}
    return sorted(found)


def pieces(obj_text: str) -> list[np.ndarray]:
    """The vertices of each convex piece (``o`` block) of an OBJ."""
    out: list[list] = []
    for line in obj_text.splitlines():
        if line.startswith("o ") or (line.startswith("v ") and not out):
            out.append([])
        if line.startswith("v "):
            out[-1].append([float(t) for t in line.split()[1:4]])
    return [np.array(p, dtype=np.float64) for p in out if p]


def urdf_facts(urdf_text: str) -> tuple[np.ndarray, list[float]]:
    """The collision mesh's scale and the visual colour of a random_urdfs URDF."""
    collision = urdf_text[urdf_text.index("<collision"):]
    scale = re.search(r'scale="([^"]+)"', collision).group(1).split()
    rgba = re.search(r'rgba="([^"]+)"', urdf_text).group(1).split()
    return np.array([float(s) for s in scale]), [float(c) for c in rgba[:3]]


def farthest_points(points: np.ndarray, k: int) -> np.ndarray:
    """k of the points, each the farthest from those already taken, starting from the point
    farthest from their mean: a deterministic decimation that keeps the hull's extremes."""
    chosen = [int(np.argmax(np.linalg.norm(points - points.mean(axis=0), axis=1)))]
    dist = np.linalg.norm(points - points[chosen[0]], axis=1)
    while len(chosen) < k:
        chosen.append(int(np.argmax(dist)))
        dist = np.minimum(dist, np.linalg.norm(points - points[chosen[-1]], axis=1))
    return points[sorted(chosen)]


def hull_vertices(points: np.ndarray) -> np.ndarray | None:
    """The hull vertices of points, or None if the hull has no volume."""
    try:
        hull = ConvexHull(points)
    except QhullError:
        return None
    return points[hull.vertices] if hull.volume > 0 else None


def convert(parts: list[np.ndarray]) -> list[np.ndarray] | None:
    """Pieces (already URDF-scaled) → rescaled, recentred, decimated, rounded hull vertices;
    None if the object is unusable."""
    if not parts or len(parts) > MAX_PIECES or not all(np.isfinite(p).all() for p in parts):
        return None
    hulls = [hull_vertices(p) for p in parts]
    if any(h is None for h in hulls):
        return None
    allpts = np.concatenate(hulls)
    centre = (allpts.max(axis=0) + allpts.min(axis=0)) / 2
    scale = min(TARGET_WIDTH / narrowest_width(allpts), MAX_DIMENSION / extent(allpts).max())
    out = []
    for h in hulls:
        v = (h - centre) * scale
        if len(v) > MAX_HULL_VERTICES:
            v = farthest_points(v, MAX_HULL_VERTICES)
        v = np.round(v, DECIMALS)
        kept = hull_vertices(v)
        if kept is not None and ConvexHull(kept).volume >= MIN_PIECE_VOLUME:
            out.append(kept)
    return out or None


def main(argv: list[str]) -> None:
    src = Source(Path(argv[0]) if argv else DEFAULT_SOURCE)
    splits: dict[str, dict] = {"novel_train": {}, "novel_heldout": {}}
    dropped = []
    for num in object_numbers(src):
        scale, rgb = urdf_facts(src.read(f"{PREFIX}{num}/{num}.urdf"))
        parts = pieces(src.read(f"{PREFIX}{num}/{num}.obj"))
        converted = convert([p * scale for p in parts])
        if converted is None:
            dropped.append(num if len(parts) <= MAX_PIECES else f"{num}({len(parts)})")
            continue
        obj = {"rgb": [round(c, 3) for c in rgb],
               "parts": [{"type": "mesh", "vertices": v.tolist()} for v in converted]}
        splits["novel_heldout" if num.endswith("0") else "novel_train"][num] = obj
    OUT.mkdir(parents=True, exist_ok=True)
    for name, objects in splits.items():
        doc = {"source": "pybullet_data/random_urdfs, pybullet 3.2.7 (zlib licence)",
               "split": "number ends in 0" if name == "novel_heldout" else "number ends in 1-9",
               "kept": f"finite, at most {MAX_PIECES} convex pieces, rescaled (see the script)",
               "objects": objects}
        path = OUT / f"{name}.json"
        path.write_text(json.dumps(doc, separators=(",", ":")) + "\n")
        print(f"{path.name}: {len(objects)} objects, {path.stat().st_size / 1e6:.2f} MB")
    print(f"left out {len(dropped)} (number of pieces if over {MAX_PIECES}): {' '.join(dropped)}")


if __name__ == "__main__":
    main(sys.argv[1:])
