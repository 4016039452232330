"""The challenging suite: hand-designed block arrangements stored as JSON data files.

Each ``<name>.json`` in this folder holds one arrangement::

    {
      "name": "walled_in",                       # same as the file name
      "description": "one line: what makes it hard",
      "blocks": [                                # one entry per block
        {"half_size": [hx, hy, hz],              # metres, half the block's sides
         "pose": [x, y, z, qw, qx, qy, qz],      # centre (metres, table top z = 0) + unit quaternion
         "rgb": [r, g, b]},                      # optional, each in [0, 1]
        ...
      ]
    }

The workspace is the 0.5 × 0.5 m square centred on the world origin (config.SimConfig); poses
must keep every centre inside it. Blocks are placed exactly and then settle under gravity
(``ClutterEnv.reset(options={"scene": scene_options(load(name))})``); tests/test_scenes.py
checks that each arrangement settles without any block moving more than a few millimetres.
Pictures of every arrangement (the env's colour top view) are in docs/scenes/.

Your own arrangements in this format run with ``pushgrasp evaluate --scenes FILE|FOLDER``,
``pushgrasp table --suite FOLDER`` and ``pushgrasp demo|explain --scene FILE`` (a folder's
``*.json`` files are cycled in sorted order; ``load_path``). `load` and `load_path` refuse a
file with a missing field, wrong shapes, non-finite numbers, a centre outside the workspace
(|x|, |y| <= 0.25 m, z > 0) or a name used twice in a folder, with one line naming the file
and the field; the commands load every file before any episode runs.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

SCENES_DIR = Path(__file__).resolve().parent


def names() -> list[str]:
    """Names of the arrangements shipped with the package, sorted."""
    return sorted(p.stem for p in SCENES_DIR.glob("*.json"))


def _numbers(block: dict, key: str, n: int, where: str, what: str, hint: str = "") -> np.ndarray:
    """block[key] as n finite floats, else ValueError naming the field."""
    try:
        v = np.asarray(block[key], dtype=np.float64)
    except KeyError:
        raise ValueError(f"{where}: missing field {what}") from None
    except (TypeError, ValueError):
        v = None
    if v is None or v.shape != (n,) or not np.all(np.isfinite(v)):
        got = repr(block[key])
        got = got if len(got) <= 80 else got[:77] + "..."
        raise ValueError(f"{where}: {what} must be {n} finite numbers{hint}, got {got}")
    return v


def validate(scene, where: str = "scene", workspace_size: float | None = None) -> dict:
    """Raise ValueError naming `where` and the first malformed field; return the scene.

    Block centres must lie inside the workspace (side `workspace_size`, default SimConfig's),
    so that no block is counted as lost before the first action."""
    from pushgrasp.config import SimConfig

    half_ws = (SimConfig().workspace_size if workspace_size is None else workspace_size) / 2
    if not isinstance(scene, dict):
        raise ValueError(f"{where}: must be a JSON object with name, description and blocks")
    for key in ("name", "description", "blocks"):
        if key not in scene:
            raise ValueError(f"{where}: missing field {key!r}")
    for key in ("name", "description"):
        if not isinstance(scene[key], str) or not scene[key].strip():
            raise ValueError(f"{where}: {key!r} must be a non-empty string")
    blocks = scene["blocks"]
    if not isinstance(blocks, list) or not blocks:
        raise ValueError(f"{where}: 'blocks' must be a non-empty list")
    for i, b in enumerate(blocks):
        field = f"blocks[{i}]"
        if not isinstance(b, dict):
            raise ValueError(f"{where}: {field} must be an object with half_size and pose")
        h = _numbers(b, "half_size", 3, where, f"{field}.half_size")
        if not np.all(h > 0):
            raise ValueError(f"{where}: {field}.half_size must be 3 positive numbers")
        p = _numbers(b, "pose", 7, where, f"{field}.pose", " [x,y,z,qw,qx,qy,qz]")
        if abs(np.linalg.norm(p[3:]) - 1) > 1e-3:
            raise ValueError(f"{where}: {field}.pose quaternion must have unit norm")
        if np.any(np.abs(p[:2]) > half_ws) or p[2] <= 0:
            raise ValueError(f"{where}: {field}.pose centre ({p[0]:g}, {p[1]:g}, {p[2]:g}) must "
                             f"lie inside the workspace: |x|, |y| <= {half_ws:g} m, z > 0")
        if "rgb" in b:
            c = _numbers(b, "rgb", 3, where, f"{field}.rgb")
            if np.any(c < 0) or np.any(c > 1):
                raise ValueError(f"{where}: {field}.rgb must be 3 numbers in [0, 1]")
    return scene


def load(name_or_path, workspace_size: float | None = None) -> dict:
    """An arrangement by name (shipped) or by path to a JSON file of the same format."""
    p = Path(name_or_path)
    if p.is_dir():
        raise ValueError(f"scene {str(p)!r} is a folder; give one scene file")
    if not p.suffix:
        p = SCENES_DIR / f"{name_or_path}.json"
    if not p.is_file():
        raise ValueError(f"scene {str(name_or_path)!r} not found; shipped: {', '.join(names())}")
    try:
        with open(p) as f:
            scene = json.load(f)
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise ValueError(f"scene file {str(p)!r} is not valid JSON: {err}") from None
    where = p.name if p.parent == SCENES_DIR else str(p)
    return validate(scene, where=where, workspace_size=workspace_size)


def load_all() -> list[dict]:
    return [load(n) for n in names()]


def load_path(path, workspace_size: float | None = None) -> list[tuple[str, dict]]:
    """[(file, arrangement)] of one scene file, or of every ``*.json`` in a folder (sorted by
    file name: the order episodes cycle through). Every file is read and validated here, so a
    bad one is refused before any episode runs; names must be unique (per-scene stats)."""
    p = Path(path)
    if not p.exists():
        raise ValueError(f"scene path {str(path)!r} does not exist")
    files = sorted(p.glob("*.json")) if p.is_dir() else [p]
    if not files:
        raise ValueError(f"scene folder {str(path)!r} holds no *.json scene file")
    out, seen = [], {}
    for f in files:
        scene = load(f, workspace_size)
        if scene["name"] in seen:
            raise ValueError(f"{f}: 'name' {scene['name']!r} is also the name in "
                             f"{seen[scene['name']]}")
        seen[scene["name"]] = f
        out.append((str(f), scene))
    return out


def episode_setup(scene: dict, env_kwargs: dict) -> tuple[dict, dict]:
    """(ClutterEnv kwargs, reset options) for an episode on `scene`: the env holds as many
    blocks as the arrangement, which reset places exactly."""
    return ({**env_kwargs, "num_objects": len(scene["blocks"])},
            {"scene": scene_options(scene)})


def scene_options(scene: dict) -> dict:
    """The ``options["scene"]`` dict ClutterEnv.reset takes (half_sizes, poses, rgb if given)."""
    blocks = scene["blocks"]
    opts = {"half_sizes": [b["half_size"] for b in blocks], "poses": [b["pose"] for b in blocks]}
    if all("rgb" in b for b in blocks):
        opts["rgb"] = [b["rgb"] for b in blocks]
    return opts
