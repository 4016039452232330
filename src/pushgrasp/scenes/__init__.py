"""The challenging suite: hand-designed block arrangements stored as JSON data files.

Each ``<name>.json`` in this folder holds one arrangement::

    {
      "name": "walled_in",                       # same as the file name
      "description": "one line: what makes it hard",
      "blocks": [                                # one entry per block
        {"half_size": [hx, hy, hz],              # metres, half the block's sides
         "pose": [x, y, z, qw, qx, qy, qz],      # centre (m, table top z = 0) + unit quaternion
         "rgb": [r, g, b]},                      # optional, each in [0, 1]
        ...
      ]
    }

Format 2 (``"format": 2``) adds objects of any parts beside or instead of ``blocks``::

    "objects": [{"pose": [x, y, z, qw, qx, qy, qz], "rgb": [r, g, b], "density": 500,
                 "parts": [{"type": "box", "size": [hx, hy, hz]},
                           {"type": "cylinder", "size": [radius, half_length],
                            "pos": [dx, dy, dz], "quat": [w, x, y, z]},
                           {"type": "mesh", "file": "meshes/wedge.obj", "scale": [s, s, s]},
                           {"type": "mesh", "vertices": [[x, y, z], ...]}]}]

``type`` is box, cylinder, capsule, ellipsoid, sphere (MJCF's ``size``) or mesh: an OBJ file in
metres relative to the scene file, or inline vertices; a part is its convex hull
(``sim.objects``). rgb and density (kg/m³; default the blocks' 500) are optional. Loading
resolves mesh paths, so the returned scene runs from any working directory.

The workspace is the 0.5 × 0.5 m square centred on the world origin (config.SimConfig); poses
must keep every centre inside it. Blocks are placed exactly and then settle under gravity
(``ClutterEnv.reset(options={"scene": scene_options(load(name))})``); tests/test_scenes.py
checks that each arrangement settles without any block moving more than a few millimetres.
Pictures of every arrangement (the env's colour top view) are in docs/scenes/.

Your own arrangements in this format run with ``pushgrasp evaluate --scenes FILE|FOLDER``,
``pushgrasp table --suite FOLDER`` and ``pushgrasp demo|explain --scene FILE`` (a folder's
``*.json`` files are cycled in sorted order; ``load_path``). `load` and `load_path` refuse a
file with a missing field, wrong shapes, non-finite numbers, a centre outside the workspace
(|x|, |y| <= 0.25 m, z > 0), a block sunk into the table or reaching above 1 m, two blocks
interpenetrating by more than 2 mm, a block whose smallest side does not fit between the open
fingers, more than 100 blocks, or a name used twice in a folder, with one line naming the file
and the field; the commands load every file before any episode runs. The block checks
(`check_blocks`) are the same ones ``ClutterEnv.reset`` applies to ``options["scene"]``
(`validate_options`), against the run's SimConfig (its workspace and gripper).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

SCENES_DIR = Path(__file__).resolve().parent


VPG_CASES_DIR = SCENES_DIR / "vpg_cases"
"""VPG's 11 simulated test cases (format 2; scripts/build_vpg_cases.py): the vpg-cases suite."""


def names() -> list[str]:
    """Names of the arrangements shipped with the package (the challenging suite), sorted."""
    return sorted(p.stem for p in SCENES_DIR.glob("*.json"))


def case_names() -> list[str]:
    """Names of VPG's test cases (vpg_case_00 … vpg_case_10), sorted."""
    return sorted(p.stem for p in VPG_CASES_DIR.glob("*.json"))


def shipped_path(name: str) -> Path | None:
    """The file of a shipped arrangement or VPG case by name, or None."""
    for folder in (SCENES_DIR, VPG_CASES_DIR):
        if (folder / f"{name}.json").is_file():
            return folder / f"{name}.json"
    return None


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


OVERLAP_TOLERANCE = 0.002
"""Blocks may interpenetrate (each other, or the table) by at most this much (m) as placed:
arrangements laid edge to edge or stacked touch, two blocks at one spot do not."""
MAX_TOP = 1.0
"""Highest point a placed block may reach (m): the top of the observation's heightmap range."""


def _sim(sim=None, workspace_size: float | None = None):
    from pushgrasp.config import SimConfig

    sim = sim or SimConfig()
    if workspace_size is not None and workspace_size != sim.workspace_size:
        import dataclasses

        sim = dataclasses.replace(sim, workspace_size=workspace_size)
    return sim


def _rotations(quats: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotation matrices of unit quaternions (w, x, y, z), MuJoCo's order."""
    q = quats / np.linalg.norm(quats, axis=1, keepdims=True)
    w, x, y, z = q.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], 1)


def _penetration(ca, ra, ha, cb, rb, hb) -> float:
    """Depth (m) by which two boxes interpenetrate along their least-overlap separating axis
    (the separating-axis test over the 15 axes of two boxes); ≤ 0 when they are apart."""
    axes = [ra[:, k] for k in range(3)] + [rb[:, k] for k in range(3)]
    axes += [np.cross(ra[:, i], rb[:, j]) for i in range(3) for j in range(3)]
    depth = np.inf
    for axis in axes:
        n = np.linalg.norm(axis)
        if n < 1e-9:
            continue
        axis = axis / n
        reach = np.abs(axis @ ra) @ ha + np.abs(axis @ rb) @ hb
        depth = min(depth, reach - abs(axis @ (cb - ca)))
    return float(depth)


def check_blocks(half_sizes, poses, where: str, name, sim=None) -> None:
    """Raise ValueError unless the blocks can be simulated as placed: (n, 3) positive half
    sizes that fit between the open fingers along their smallest side and (n, 7) poses with a
    unit quaternion, a centre over the workspace, not sunk into the table, no part above
    MAX_TOP and no two blocks overlapping. name(i, key) spells field `key` of block i."""
    sim = _sim(sim)
    half_ws, opening = sim.workspace_size / 2, sim.gripper.max_opening
    h = np.asarray(half_sizes, dtype=np.float64)
    p = np.asarray(poses, dtype=np.float64)
    for i in range(len(h)):
        if not np.all(h[i] > 0):
            raise ValueError(f"{where}: {name(i, 'half_size')} must be 3 positive numbers")
        if 2 * h[i].min() >= opening:
            raise ValueError(f"{where}: {name(i, 'half_size')} {h[i].tolist()} is larger than "
                             f"the gripper can ever hold: its smallest side "
                             f"{2 * h[i].min():.3f} m does not fit the {opening:g} m opening")
        if np.any(h[i] > half_ws):
            raise ValueError(f"{where}: {name(i, 'half_size')} {h[i].tolist()} must be at most "
                             f"half the workspace ({half_ws:g} m) in every axis")
        if abs(np.linalg.norm(p[i, 3:]) - 1) > 1e-3:
            raise ValueError(f"{where}: {name(i, 'pose')} quaternion must have unit norm")
        if np.any(np.abs(p[i, :2]) > half_ws) or p[i, 2] <= 0:
            raise ValueError(f"{where}: {name(i, 'pose')} centre ({p[i, 0]:g}, {p[i, 1]:g}, "
                             f"{p[i, 2]:g}) must lie inside the workspace: |x|, |y| <= "
                             f"{half_ws:g} m, z > 0")
    rot = _rotations(p[:, 3:])
    reach_z = np.einsum("bj,bj->b", np.abs(rot[:, 2, :]), h)
    for i in range(len(h)):
        if p[i, 2] - reach_z[i] < -OVERLAP_TOLERANCE:
            raise ValueError(f"{where}: {name(i, 'pose')} puts the block "
                             f"{1000 * (reach_z[i] - p[i, 2]):.0f} mm into the table (z = 0)")
        if p[i, 2] + reach_z[i] > MAX_TOP:
            raise ValueError(f"{where}: {name(i, 'pose')} puts the block's top above "
                             f"{MAX_TOP:g} m, the heightmap's range")
    radius = np.linalg.norm(h, axis=1)
    for i in range(len(h)):
        near = np.flatnonzero(np.linalg.norm(p[i + 1:, :3] - p[i, :3], axis=1)
                              < radius[i + 1:] + radius[i]) + i + 1
        for j in near:
            depth = _penetration(p[i, :3], rot[i], h[i], p[j, :3], rot[j], h[j])
            if depth > OVERLAP_TOLERANCE:
                raise ValueError(f"{where}: {name(i, 'pose')} and {name(j, 'pose')} overlap by "
                                 f"{1000 * depth:.0f} mm; blocks must not interpenetrate")


def _object_overlaps(specs, poses, margin: float = 0.0) -> list[tuple[int, int, float]]:
    """(i, j, depth) of every pair of objects whose parts interpenetrate as placed (with margin
    > 0: come closer than margin, depth then −gap), by MuJoCo's own collision of their hulls
    and primitives (mj_forward on the objects alone)."""
    import mujoco

    from pushgrasp.sim.objects import ROLLING_CLASS, body_xml

    assets, bodies = [], []
    for i, (spec, pose) in enumerate(zip(specs, poses)):
        a, b = body_xml(spec, f"object{i}", pose[:3], "object")
        assets.append(a)
        bodies.append(b)
    model = mujoco.MjModel.from_xml_string(
        f'<mujoco><default><default class="object"><geom margin="{margin}"/>'
        f'<default class="{ROLLING_CLASS}"/></default></default>'
        f'<asset>{"".join(assets)}</asset><worldbody>{"".join(bodies)}</worldbody></mujoco>')
    data = mujoco.MjData(model)
    for i, pose in enumerate(poses):
        adr = model.jnt_qposadr[model.joint(f"object{i}").id]
        data.qpos[adr: adr + 7] = pose
    mujoco.mj_forward(model, data)
    body = model.geom_bodyid
    out = {}
    for c in data.contact[: data.ncon]:
        i, j = sorted((int(body[c.geom1]) - 1, int(body[c.geom2]) - 1))
        out[(i, j)] = max(out.get((i, j), 0.0), -float(c.dist))
    return [(i, j, d) for (i, j), d in sorted(out.items())]


def check_objects(specs, poses, where: str, name, sim=None) -> None:
    """Raise ValueError unless objects (ObjectSpecs; sim.objects has checked each one's parts
    and width) can be simulated at poses (n, 7): origin over the workspace, hull not sunk into
    the table nor above MAX_TOP, no two objects interpenetrating by more than
    OVERLAP_TOLERANCE. name(i, key) spells field `key` of object i."""
    from pushgrasp.sim.objects import quat_to_rot

    sim = _sim(sim)
    half_ws = sim.workspace_size / 2
    p = np.asarray(poses, dtype=np.float64)
    for i, spec in enumerate(specs):
        if np.any(np.abs(p[i, :2]) > half_ws):
            raise ValueError(f"{where}: {name(i, 'pose')} origin ({p[i, 0]:g}, {p[i, 1]:g}) must "
                             f"lie inside the workspace: |x|, |y| <= {half_ws:g} m")
        low, high = spec.extent_z(quat_to_rot(p[i, 3:]))
        if p[i, 2] + low < -OVERLAP_TOLERANCE:
            raise ValueError(f"{where}: {name(i, 'pose')} puts the object "
                             f"{-1000 * (p[i, 2] + low):.0f} mm into the table (z = 0)")
        if p[i, 2] + high > MAX_TOP:
            raise ValueError(f"{where}: {name(i, 'pose')} puts the object's top above "
                             f"{MAX_TOP:g} m, the heightmap's range")
    for i, j, depth in _object_overlaps(specs, p):
        if depth > OVERLAP_TOLERANCE:
            raise ValueError(f"{where}: {name(i, 'pose')} and {name(j, 'pose')} overlap by "
                             f"{1000 * depth:.0f} mm; objects must not interpenetrate")


def _parse_objects(entries, base_dir, where: str, sim, field: str = "objects",
                   need_pose: bool = True):
    """([ObjectSpec], [(7,) pose or None]) of a list of format-2 object dicts."""
    from pushgrasp.sim.objects import parse_object, parse_pose

    if not isinstance(entries, list) or not entries:
        raise ValueError(f"{where}: {field!r} must be a non-empty list of objects")
    specs, poses = [], []
    for i, d in enumerate(entries):
        here = f"{where}: {field}[{i}]"
        specs.append(parse_object(d, base_dir, here, sim))
        poses.append(parse_pose(d, here) if need_pose or "pose" in d else None)
    return specs, poses


def _resolved(entries, base_dir) -> list:
    """The object dicts with every mesh file made an absolute path (base_dir: the file's)."""
    out = json.loads(json.dumps(entries))
    for d in out:
        for part in d.get("parts", []):
            if isinstance(part, dict) and isinstance(part.get("file"), str):
                part["file"] = str((Path(base_dir or ".") / part["file"]).resolve())
    return out


def _blocks_as_objects(blocks: list) -> list[dict]:
    """Format-1 block entries as format-2 object dicts (one box part each)."""
    out = []
    for b in blocks:
        d = {"pose": list(b["pose"]), "parts": [{"type": "box", "size": list(b["half_size"])}]}
        if "rgb" in b:
            d["rgb"] = list(b["rgb"])
        out.append(d)
    return out


def _validate_objects(scene: dict, where: str, sim, base_dir) -> None:
    """The objects of a format-2 scene, checked with its blocks as box objects (their mutual
    overlaps included); mesh paths made absolute in scene["objects"]."""
    from pushgrasp.sim.objects import ObjectSpec

    specs, poses = _parse_objects(scene["objects"], base_dir, where, sim)
    blocks = scene.get("blocks", [])
    boxes = [ObjectSpec.from_box(b["half_size"]) for b in blocks]
    box_poses = [np.asarray(b["pose"], dtype=np.float64) for b in blocks]
    names = [f"blocks[{i}]" for i in range(len(blocks))]
    names += [f"objects[{i}]" for i in range(len(specs))]
    check_objects(boxes + specs, box_poses + poses, where, lambda i, key: f"{names[i]}.{key}", sim)
    scene["objects"] = _resolved(scene["objects"], base_dir)


def validate(scene, where: str = "scene", workspace_size: float | None = None,
             sim=None, base_dir=None) -> dict:
    """Raise ValueError naming `where` and the first malformed field; return the scene.

    Beyond the format: every block must be one the env can simulate as placed
    (`check_blocks`, against `sim` — default SimConfig — with workspace side
    `workspace_size` if given), so that no block is counted as lost before the first action."""
    sim = _sim(sim, workspace_size)
    if not isinstance(scene, dict):
        raise ValueError(f"{where}: must be a JSON object with name, description and blocks")
    for key in ("name", "description"):
        if key not in scene:
            raise ValueError(f"{where}: missing field {key!r}")
    if "blocks" not in scene and "objects" not in scene:
        raise ValueError(f"{where}: missing field 'blocks' (or, format 2, 'objects')")
    if scene.get("format", 1) not in (1, 2):
        raise ValueError(f"{where}: 'format' must be 1 or 2, got {scene['format']!r}")
    for key in ("name", "description"):
        if not isinstance(scene[key], str) or not scene[key].strip():
            raise ValueError(f"{where}: {key!r} must be a non-empty string")
    blocks = scene.get("blocks", [])
    if not isinstance(blocks, list) or (not blocks and "objects" not in scene):
        raise ValueError(f"{where}: 'blocks' must be a non-empty list")
    objects = scene.get("objects", [])
    _check_count(len(blocks) + (len(objects) if isinstance(objects, list) else 0), where,
                 "'blocks'" if "objects" not in scene else "'blocks' and 'objects'")
    half, poses = [], []
    for i, b in enumerate(blocks):
        field = f"blocks[{i}]"
        if not isinstance(b, dict):
            raise ValueError(f"{where}: {field} must be an object with half_size and pose")
        half.append(_numbers(b, "half_size", 3, where, f"{field}.half_size"))
        if not np.all(half[-1] > 0):
            raise ValueError(f"{where}: {field}.half_size must be 3 positive numbers")
        poses.append(_numbers(b, "pose", 7, where, f"{field}.pose", " [x,y,z,qw,qx,qy,qz]"))
        if "rgb" in b:
            c = _numbers(b, "rgb", 3, where, f"{field}.rgb")
            if np.any(c < 0) or np.any(c > 1):
                raise ValueError(f"{where}: {field}.rgb must be 3 numbers in [0, 1]")
    if blocks:
        check_blocks(half, poses, where, lambda i, key: f"blocks[{i}].{key}", sim)
    if "objects" in scene:
        _validate_objects(scene, where, sim, base_dir)
    return scene


def _check_count(n: int, where: str, what: str) -> None:
    from pushgrasp.config import MAX_OBJECTS

    if n > MAX_OBJECTS:
        raise ValueError(f"{where}: {what} holds {n} blocks; at most {MAX_OBJECTS}")


def validate_options(spec, sim=None, where: str = "options['scene']"):
    """The ``options["scene"]`` of ClutterEnv.reset — ``{"half_sizes": (n, 3), "poses":
    (n, 7), "rgb": (n, 3) optional}`` — checked as `validate` checks a scene file (same
    `check_blocks`); return (half_sizes, poses, rgb or None) as float arrays, or raise
    ValueError naming the field."""
    if not isinstance(spec, dict):
        raise ValueError(f"{where}: must be a dict with half_sizes, poses and optionally rgb, "
                         f"got {type(spec).__name__}")
    if "objects" in spec:
        return validate_object_options(spec, sim, where)
    unknown = sorted(set(spec) - {"half_sizes", "poses", "rgb"})
    if unknown:
        raise ValueError(f"{where}: unknown field(s) {', '.join(map(repr, unknown))}; "
                         f"expected half_sizes, poses, rgb (scene_options turns a scene file "
                         f"into these)")
    for key in ("half_sizes", "poses"):
        if key not in spec:
            raise ValueError(f"{where}: missing field {key!r}")
    lists = {}
    for key, width in (("half_sizes", 3), ("poses", 7), ("rgb", 3)):
        if key not in spec:
            continue
        v = spec[key]
        if isinstance(v, (str, bytes, dict)) or not hasattr(v, "__len__") or len(v) == 0:
            raise ValueError(f"{where}: {key} must be a non-empty list of {width}-number "
                             f"entries, got {_short(v)}")
        hint = " [x,y,z,qw,qx,qy,qz]" if key == "poses" else ""
        lists[key] = [_numbers({key: e}, key, width, where, f"{key}[{i}]", hint)
                      for i, e in enumerate(v)]
    n = len(lists["half_sizes"])
    for key in ("poses", "rgb"):
        if key in lists and len(lists[key]) != n:
            raise ValueError(f"{where}: {key} has {len(lists[key])} entries but "
                             f"half_sizes has {n}: one per block")
    _check_count(n, where, "half_sizes")
    rgb = lists.get("rgb")
    if rgb is not None and (np.any(np.asarray(rgb) < 0) or np.any(np.asarray(rgb) > 1)):
        raise ValueError(f"{where}: rgb values must lie in [0, 1]")
    check_blocks(lists["half_sizes"], lists["poses"], where,
                 lambda i, key: f"{'poses' if key == 'pose' else 'half_sizes'}[{i}]", sim)
    return (np.asarray(lists["half_sizes"]), np.asarray(lists["poses"]),
            None if rgb is None else np.asarray(rgb))


def validate_object_options(spec: dict, sim=None, where: str = "options['scene']"):
    """``{"objects": [format-2 object dicts], "base_dir": folder of their mesh files}``, checked
    as a scene file's objects; return ([ObjectSpec], (n, 7) poses, or None when no object has a
    pose: the env drops them into a pile)."""
    unknown = sorted(set(spec) - {"objects", "base_dir"})
    if unknown:
        raise ValueError(f"{where}: unknown field(s) {', '.join(map(repr, unknown))}; with "
                         f"objects the fields are objects and base_dir")
    base_dir = spec.get("base_dir")
    if base_dir is not None and not isinstance(base_dir, (str, Path)):
        raise ValueError(f"{where}: base_dir must be a folder path")
    entries = spec["objects"]
    if not isinstance(entries, list):
        raise ValueError(f"{where}: 'objects' must be a non-empty list of objects")
    placed = [isinstance(d, dict) and "pose" in d for d in entries]
    if any(placed) and not all(placed):
        raise ValueError(f"{where}: objects[{placed.index(False)}] has no pose; give every "
                         f"object a pose, or none (to drop them into a pile)")
    _check_count(len(entries), where, "objects")
    specs, poses = _parse_objects(entries, base_dir, where, sim, need_pose=False)
    if not all(placed):
        return specs, None
    check_objects(specs, poses, where, lambda i, key: f"objects[{i}].{key}", sim)
    return specs, np.asarray(poses)


def _short(v) -> str:
    text = repr(v)
    return text if len(text) <= 80 else text[:77] + "..."


def load(name_or_path, workspace_size: float | None = None, sim=None) -> dict:
    """An arrangement by name (shipped) or by path to a JSON file of the same format."""
    p = Path(name_or_path)
    if p.is_dir():
        raise ValueError(f"scene {str(p)!r} is a folder; give one scene file")
    if not p.suffix:
        p = shipped_path(str(name_or_path)) or SCENES_DIR / f"{name_or_path}.json"
    if not p.is_file():
        raise ValueError(f"scene {str(name_or_path)!r} not found; shipped: {', '.join(names())}"
                         f" and VPG's cases {case_names()[0]} … {case_names()[-1]}")
    try:
        with open(p) as f:
            scene = json.load(f)
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise ValueError(f"scene file {str(p)!r} is not valid JSON: {err}") from None
    where = p.name if p.parent in (SCENES_DIR, VPG_CASES_DIR) else str(p)
    return validate(scene, where=where, workspace_size=workspace_size, sim=sim,
                    base_dir=p.resolve().parent)


def load_all() -> list[dict]:
    return [load(n) for n in names()]


def load_path(path, workspace_size: float | None = None, sim=None) -> list[tuple[str, dict]]:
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
        scene = load(f, workspace_size, sim)
        if scene["name"] in seen:
            raise ValueError(f"{f}: 'name' {scene['name']!r} is also the name in "
                             f"{seen[scene['name']]}")
        seen[scene["name"]] = f
        out.append((str(f), scene))
    return out


def episode_setup(scene: dict, env_kwargs: dict) -> tuple[dict, dict]:
    """(ClutterEnv kwargs, reset options) for an episode on `scene`: the env holds as many
    blocks as the arrangement, which reset places exactly."""
    count = len(scene.get("blocks", [])) + len(scene.get("objects", []))
    return ({**env_kwargs, "num_objects": count}, {"scene": scene_options(scene)})


def scene_options(scene: dict) -> dict:
    """The ``options["scene"]`` dict ClutterEnv.reset takes: (half_sizes, poses, rgb if given)
    for blocks, {"objects": [...]} (the blocks as box objects first) for a format-2 scene."""
    if "objects" in scene:
        return {"objects": _blocks_as_objects(scene.get("blocks", [])) + list(scene["objects"])}
    blocks = scene["blocks"]
    opts = {"half_sizes": [b["half_size"] for b in blocks], "poses": [b["pose"] for b in blocks]}
    if all("rgb" in b for b in blocks):
        opts["rgb"] = [b["rgb"] for b in blocks]
    return opts
