"""Users' own meshes as format-2 objects: split into convex parts, scaled, centred and checked.

Collision in MuJoCo, and every camera here, treats a mesh part as its convex hull, so a
non-convex mesh (a cup, a bowl, an L bracket) must be split first. CoACD (approximate convex
decomposition, MIT licence, `pip install coacd`) splits a mesh into convex pieces whose union
follows its concavities. A cup becomes a floor and a ring of wall pieces, and it stays hollow
for the physics and for the heightmap alike. Each piece is written as an OBJ of its hull, and
the object as a format-2 scene file holding that object on the table, so it can be run at once
(`pushgrasp evaluate --scenes DIR`, `pushgrasp demo --scene FILE`). The file is checked by the
scene loader before it is written, so a mesh that cannot be simulated fails at import with the
loader's one-line reason.

Needs the ``mesh`` extra (`pip install "pushgrasp[mesh]"`: coacd and trimesh, which reads OBJ,
STL, PLY and more).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

CONCAVITY_THRESHOLD = 0.05
"""CoACD's concavity threshold (its default): lower gives more, tighter pieces."""
MAX_PARTS = 16
"""At most this many convex pieces (CoACD merges beyond it); more make a slow simulation."""
PART_VERTICES = 64
"""Each piece's hull is decimated by CoACD to at most this many vertices."""


@dataclass(frozen=True)
class ImportedMesh:
    scene_file: Path
    """The format-2 scene file written (one object on the table at the workspace centre)."""
    part_files: tuple[Path, ...]
    """The OBJ of each convex piece, beside it under meshes/."""
    scale: float
    """The factor applied to the file's coordinates to get metres."""
    extent: tuple[float, float, float]
    """The object's bounding box in metres after scaling (x, y, z)."""


def _need(module: str):
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise ImportError(f"import-mesh needs {module}: pip install \"pushgrasp[mesh]\"") from None


def read_mesh(path) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (V, 3), triangles (F, 3)) of a mesh file, every part of a scene merged; a
    one-line ValueError for a file that cannot be read or holds no triangles."""
    trimesh = _need("trimesh")
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: no such mesh file")
    try:
        mesh = trimesh.load(str(path), force="mesh")
    except Exception as err:  # trimesh raises many types for a bad file
        raise ValueError(f"{path}: cannot read the mesh ({type(err).__name__}: {err})") from None
    v, f = np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)
    if len(f) == 0 or len(v) < 4:
        raise ValueError(f"{path}: the mesh holds no triangles")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{path}: the mesh has non-finite vertices")
    return v, f


def decompose(vertices, faces, threshold: float = CONCAVITY_THRESHOLD,
              max_parts: int = MAX_PARTS, seed: int = 0) -> list[np.ndarray]:
    """Convex pieces (each an (N, 3) vertex array) of a mesh, by CoACD (deterministic per
    seed)."""
    coacd = _need("coacd")
    coacd.set_log_level("error")
    mesh = coacd.Mesh(np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int32))
    parts = coacd.run_coacd(mesh, threshold=threshold, max_convex_hull=max_parts, seed=seed,
                            decimate=True, max_ch_vertex=PART_VERTICES)
    return [np.asarray(v, dtype=np.float64) for v, _ in parts]


def _write_obj(path: Path, vertices: np.ndarray) -> None:
    """An OBJ of a convex piece's hull (vertices and outward triangles, millimetre precision)."""
    from pushgrasp.sim.objects import convex_hull

    v, f = convex_hull(vertices, where=str(path))
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in v]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in f]
    path.write_text("\n".join(lines) + "\n")


def import_mesh(path, out_dir, scale: float = 1.0, fit_width: float | None = None,
                name: str | None = None, rgb=None, density: float | None = None,
                threshold: float = CONCAVITY_THRESHOLD, max_parts: int = MAX_PARTS,
                seed: int = 0) -> ImportedMesh:
    """Split the mesh at path into convex parts and write a format-2 scene file of it in
    out_dir (the parts under out_dir/meshes/). Coordinates are multiplied by `scale` (0.001 for
    a file in millimetres), or, with fit_width (m), scaled so that the object's narrowest
    horizontal width is fit_width. The object is centred on its bounding box in x and y, rests
    on the table (z up, as in the file), and is checked by the scene loader; ValueError in one
    line if it cannot be simulated (too wide for the gripper, say)."""
    from pushgrasp import scenes
    from pushgrasp.sim.part_points import narrowest_width

    path, out_dir = Path(path), Path(out_dir)
    name = name or path.stem
    vertices, faces = read_mesh(path)
    if not scale > 0:
        raise ValueError(f"scale must be positive, got {scale}")
    if fit_width is not None:
        if not fit_width > 0:
            raise ValueError(f"fit_width must be positive, got {fit_width}")
        scale = float(fit_width / narrowest_width(vertices))
    vertices = vertices * scale
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    centre = (lo + hi) / 2
    vertices = vertices - centre  # the object frame: the bounding box's centre
    pieces = decompose(vertices, faces, threshold, max_parts, seed)
    (out_dir / "meshes").mkdir(parents=True, exist_ok=True)
    part_files, parts = [], []
    for k, piece in enumerate(pieces):
        rel = Path("meshes") / f"{name}_{k:02d}.obj"
        _write_obj(out_dir / rel, piece)
        part_files.append(out_dir / rel)
        parts.append({"type": "mesh", "file": rel.as_posix()})
    extent = hi - lo
    obj = {"name": name, "pose": [0.0, 0.0, float(extent[2] / 2 + 0.002), 1.0, 0.0, 0.0, 0.0],
           "parts": parts}
    if rgb is not None:
        obj["rgb"] = [float(c) for c in rgb]
    if density is not None:
        obj["density"] = float(density)
    scene = {"format": 2, "name": name,
             "description": f"{path.name} split into {len(parts)} convex parts by CoACD, "
                            f"scaled by {scale:g}",
             "objects": [obj]}
    scene_file = out_dir / f"{name}.json"
    tmp = scene_file.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(scene, indent=1))
    try:
        scenes.load(tmp)  # the loader's checks, with the mesh paths relative to out_dir
    except ValueError:
        tmp.unlink()
        raise
    tmp.replace(scene_file)
    return ImportedMesh(scene_file, tuple(part_files), scale, tuple(float(e) for e in extent))

