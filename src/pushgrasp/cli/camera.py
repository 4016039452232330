"""Commands between a depth camera and a robot:

    pushgrasp act           one decision from one depth image, as JSON a robot program reads
    pushgrasp render-depth  the simulated depth camera on a scene: example inputs for `act`
"""

from __future__ import annotations

import json
import math
import os

from pushgrasp.cli.common import (
    WEIGHTS_HELP,
    _jobs,
    _parse_floats,
    _policy_kwargs,
    _writable_file,
    scene_source_options,
)
from pushgrasp.config import DEFAULT_THRESHOLD, TEST_SEED_START, WORKSPACE_BOUNDS, ConfigError


def cmd_act(args) -> int:
    """One decision from one depth image, as JSON a robot program can read."""
    from pushgrasp.perception import heightmap_from_depth, load_depth, load_intrinsics, load_pose
    from pushgrasp.robot import load_policy

    out = _writable_file(args.out, "--out")
    picture = _writable_file(args.picture, "--picture") if args.picture else None
    workspace = tuple(_parse_floats(args.workspace, "--workspace"))
    if len(workspace) != 4:
        raise ConfigError(f"--workspace takes XMIN,XMAX,YMIN,YMAX, got {args.workspace!r}")
    intrinsics = load_intrinsics(args.intrinsics)
    pose = load_pose(args.camera_pose)
    depth = load_depth(args.depth)
    projection = heightmap_from_depth(depth, intrinsics, pose, workspace)
    kwargs = _policy_kwargs(args)
    from pushgrasp.agents.registry import spec

    if "threshold" in kwargs:
        spec(args.policy).check({"threshold": kwargs["threshold"]})  # refused by non-gated ones
    threshold = kwargs.pop("threshold", DEFAULT_THRESHOLD)
    policy = load_policy(args.policy, threshold=threshold, workspace=workspace, **kwargs)
    decision = policy.decide(projection.heightmap)
    from pushgrasp.outputs import strict, write_json

    data = strict({**decision.to_json(), "policy": args.policy, "workspace": list(workspace),
                   "seen_fraction": float(projection.seen.mean())})
    write_json(out, data)
    print(json.dumps(data, indent=1, allow_nan=False))
    if picture:
        from pushgrasp.eval import viz

        viz.decision_picture(projection.heightmap, decision, policy.cfg, picture)
        print(f"wrote {picture}")
    print(f"wrote {out}")
    return 0


def cmd_render_depth(args) -> int:
    """Render the simulator's pinhole depth camera on a seeded scene: depth.png (16-bit mm),
    K.json, T.json — example inputs for `pushgrasp act`."""
    import numpy as np
    from PIL import Image

    from pushgrasp.env import ClutterEnv
    from pushgrasp.outputs import atomic_dir, write_json
    from pushgrasp.sim import rgbd_camera as rc
    from pushgrasp.sim.rgbd_camera import CAMERA_HEIGHT, default_intrinsics, depth_image, look_at

    if not math.isfinite(args.tilt) or not -80 <= args.tilt <= 80:
        raise ConfigError(f"--tilt must be a finite angle in [-80, 80] degrees, got {args.tilt}")
    env_kwargs, options = _jobs(args, 1, args.seed).episode(args.seed)
    env = ClutterEnv(**env_kwargs)
    env.reset(seed=args.seed, options=options)
    k = default_intrinsics()
    tilt = np.radians(args.tilt)
    pose = look_at((0.0, -CAMERA_HEIGHT * np.sin(tilt), CAMERA_HEIGHT * np.cos(tilt)))
    if env.scene.boxes_only:
        depth = depth_image(k, pose, *env.scene.active_boxes()[:3])
    else:
        depth = rc.depth_image_parts(k, pose, env.scene.active_parts())
    with atomic_dir(args.out_dir, "--out-dir") as tmp:
        Image.fromarray(np.rint(depth * 1000).astype(np.uint16)).save(
            os.path.join(tmp, "depth.png"))
        write_json(os.path.join(tmp, "K.json"),
                   {f: getattr(k, f) for f in ("fx", "fy", "cx", "cy", "width", "height")})
        write_json(os.path.join(tmp, "T.json"), {"camera_to_world": pose.tolist()})
    print(f"wrote depth.png, K.json, T.json into {args.out_dir}")
    return 0


def add_commands(sub) -> None:
    from pushgrasp.agents.registry import names as policy_names

    p = sub.add_parser("act", help="one decision from one depth image, as JSON for a robot")
    p.add_argument("--depth", required=True,
                   help=".npy of float32 z-depth in metres, or 16-bit PNG in millimetres; 0 = no "
                        "reading; any resolution")
    p.add_argument("--intrinsics", required=True, metavar="K.json",
                   help='{"fx", "fy", "cx", "cy", "width", "height"} in pixels')
    p.add_argument("--camera-pose", required=True, metavar="T.json",
                   help='{"camera_to_world": 4×4}, OpenCV camera axes (x right, y down, z '
                        'forward) into the workspace frame (origin at the workspace centre on '
                        'the table, z up, metres)')
    p.add_argument("--workspace", default=",".join(f"{v:g}" for v in WORKSPACE_BOUNDS),
                   metavar="XMIN,XMAX,YMIN,YMAX",
                   help="workspace rectangle in the world frame, metres (default %(default)s)")
    from pushgrasp.robot import CAMERA_POLICY

    p.add_argument("--policy", default=CAMERA_POLICY, choices=policy_names(), metavar="NAME",
                   help=f"policy: {', '.join(policy_names())} (default %(default)s)")
    p.add_argument("--threshold", type=float,
                   help=f"push threshold τ of the full systems (default {DEFAULT_THRESHOLD:g})")
    p.add_argument("--weights", metavar="FILE.safetensors", help=WEIGHTS_HELP)
    p.add_argument("--out", required=True, help="decision JSON file")
    p.add_argument("--picture", help="also draw the decision on the heightmap (PNG)")
    p.set_defaults(func=cmd_act)

    p = sub.add_parser("render-depth", help="render the simulated depth camera on a scene: "
                                            "example inputs for `pushgrasp act`")
    p.add_argument("--seed", type=int, default=TEST_SEED_START, help="scene seed, ≥ 0")
    p.add_argument("--tilt", type=float, default=0.0,
                   help="degrees off vertical (the camera moves towards −y, 0.5 m from the "
                        "workspace centre, looking at it)")
    p.add_argument("--objects", type=int, help="blocks per scene (default 25)")
    p.add_argument("--sim", action="append", metavar="KEY=VALUE",
                   help="override a SimConfig field (repeatable), as for evaluate")
    scene_source_options(p, one_scene=True)
    p.add_argument("--out-dir", required=True, metavar="FOLDER",
                   help="folder for depth.png, K.json and T.json (written together)")
    p.set_defaults(func=cmd_render_depth)
