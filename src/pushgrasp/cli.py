"""`pushgrasp` command line: demo, evaluate, benchmark, and the training stages.

Errors a user can cause (bad values, missing or corrupt files) print one line and exit 2.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import shlex
import sys

from pushgrasp.config import CAMERAS, EPISODE_TIMEOUT_S, SCENE_FAMILIES, TEST_SEED_START, ConfigError
from pushgrasp.executors import ExecutorError


def _default_demo_policy() -> str:
    """The best policy whose weights ship with this install."""
    from pushgrasp.weights import shipped

    for name, files in (("full", ("push", "grasp")), ("grasp", ("grasp",))):
        if all(shipped(f).is_file() for f in files):
            return name
    return "oracle"


def _policy_kwargs(args) -> dict:
    kwargs = {}
    if getattr(args, "weights", None):
        kwargs["weights"] = args.weights
    if getattr(args, "threshold", None) is not None:
        if not 0.0 <= args.threshold <= 1.0:
            raise ConfigError(f"--threshold must be within [0, 1], got {args.threshold}")
        kwargs["threshold"] = args.threshold
    if getattr(args, "grasp_weights", None):
        kwargs["grasp_weights"] = args.grasp_weights
    if getattr(args, "clearance", None) is not None:
        kwargs["clearance"] = args.clearance
    return kwargs


def _parse_sim(items) -> dict:
    """--sim KEY=VALUE (repeatable; gripper.KEY for the gripper) → {"sim": SimConfig}, validated."""
    import dataclasses

    from pushgrasp.config import GripperConfig, SimConfig, replace

    if not items:
        return {}
    sim, grip = {}, {}
    types = {f.name: f.type for f in dataclasses.fields(SimConfig)}
    types.update({f"gripper.{f.name}": f.type for f in dataclasses.fields(GripperConfig)})
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep:
            raise ConfigError(f"--sim expects KEY=VALUE, got {item!r}")
        kind = types.get(key)
        if kind not in ("int", "float", None):
            raise ConfigError(f"--sim {key} cannot be set from the command line")
        try:
            value = int(text) if kind == "int" else float(text)
        except ValueError:
            raise ConfigError(f"--sim {key} must be a{'n int' if kind == 'int' else ' number'}, "
                              f"got {text!r}") from None
        if key.startswith("gripper."):
            grip[key.split(".", 1)[1]] = value
        else:
            sim[key] = value
    gripper = replace(GripperConfig(), **grip)
    if "gripper" in sim:
        raise ConfigError("--sim gripper cannot be set; use gripper.KEY=VALUE")
    return {"sim": replace(SimConfig(), gripper=gripper, **sim).validate()}


def _env_kwargs(args) -> dict:
    objects = getattr(args, "objects", None)
    if objects is not None and objects <= 0:
        raise ConfigError(f"--objects must be positive, got {objects}")
    kwargs = _parse_sim(getattr(args, "sim", None))
    camera = getattr(args, "camera", None)
    if camera is not None:
        import dataclasses

        from pushgrasp.config import SimConfig

        kwargs["sim"] = dataclasses.replace(kwargs.get("sim", SimConfig()), camera=camera).validate()
    if objects is not None:
        kwargs["num_objects"] = objects
    return kwargs


def _jobs(args, episodes: int, seed_start: int):
    """The episodes that --family / --layout / --scenes (or demo's --scene) ask for, every
    scene file validated before anything runs (see evaluate.evaluation_jobs)."""
    from pathlib import Path

    from pushgrasp.evaluate import evaluation_jobs

    layout, paths = getattr(args, "layout", None), getattr(args, "scenes", None)
    scene = getattr(args, "scene", None)
    if scene is not None:  # one file, or a shipped name (no suffix), like scenes.load
        if os.path.isdir(scene):
            raise ConfigError(f"--scene {scene!r} is a folder; give one scene file")
        if os.path.exists(scene) or Path(scene).suffix:
            paths = scene
        else:
            layout = scene
    return evaluation_jobs(episodes, seed_start, family=getattr(args, "family", None),
                           layout=layout, scenes=paths, env_kwargs=_env_kwargs(args))


def cmd_demo(args) -> int:
    """Run a policy on one fresh scene, print every decision, write a GIF and a summary PNG."""
    from pushgrasp import viz
    from pushgrasp.agents import make_policy
    from pushgrasp.env import ClutterEnv
    from pushgrasp.evaluate import format_row, run_episode

    name = args.policy or _default_demo_policy()
    seed = (args.seed if args.seed is not None
            else TEST_SEED_START + int.from_bytes(os.urandom(3), "big"))
    jobs = _jobs(args, 1, seed)
    env_kwargs, options = jobs.episode(seed)
    env = ClutterEnv(**env_kwargs)
    policy = make_policy(name, **_policy_kwargs(args))
    out = args.out or f"pushgrasp-demo-{datetime.datetime.now():%Y%m%d-%H%M%S}"
    os.makedirs(out, exist_ok=True)
    frames = []
    step = [0]

    def on_step(obs, action, info):
        step[0] += 1
        kind = "grasp" if int(action["primitive"]) == 0 else "push "
        r, c = (int(v) for v in action["pixel"])
        result = ("success" if info["grasp_success"] else "fail") if kind == "grasp" else "done"
        decision = getattr(policy, "last_decision", None) or {}
        q = f" Q={decision['q']:.2f}" if "q" in decision else ""
        if decision.get("tau") is not None:
            q += f" {'<' if decision['q'] < decision['tau'] else '≥'} τ={decision['tau']:.2f}"
        print(f"step {step[0]:3d}  {kind} pixel=({r:2d},{c:2d}) angle={float(action['angle'][0]):+.2f}"
              f"{q}  → {result}   blocks left {len(info['blocks']['ids'])}")
        frames.append(viz.frame(before[0], before[1], action, env.sim_cfg,
                                f"step {step[0]}: {kind.strip()} → {result}"))
        before[:] = [env.render(), obs["heightmap"]]

    print(f"pushgrasp demo: policy={name} objects={env.sim_cfg.num_objects} seed={seed} "
          f"scenes={jobs.suite}")
    policy.reset(seed)
    env.reset(seed=seed, options=options)
    first = env.render()
    before = [first, env.heightmap]
    record = run_episode(env, policy, seed, on_step=on_step, options=options)
    summary = jobs.summarize([record], policy=name)
    print(format_row(summary))
    gif = viz.save_animation(frames, os.path.join(out, "episode.gif"))
    text = (f"{name}, seed {seed}: {record.successes}/{record.grasps} grasps succeeded, "
            f"{record.pushes} pushes, {'cleared' if record.cleared else record.end_reason}")
    png = viz.save_summary(first, env.render(), text, os.path.join(out, "summary.png"))
    with open(os.path.join(out, "episode.json"), "w") as f:
        json.dump(summary, f, indent=1)
    print(f"wrote {gif}, {png}")
    return 0


def cmd_evaluate(args) -> int:
    from pushgrasp.evaluate import format_row, write_json

    if args.episodes <= 0:
        raise ConfigError(f"--episodes must be positive, got {args.episodes}")
    if args.workers is not None and args.workers <= 0:
        raise ConfigError(f"--workers must be positive, got {args.workers}")
    if args.card and not (args.card.endswith(".json") and os.path.isfile(args.card)):
        raise ConfigError(f"--card must name an existing model card (.json), got {args.card!r}")
    jobs = _jobs(args, args.episodes, args.seed)
    records = jobs.run(args.policy, workers=args.workers, policy_kwargs=_policy_kwargs(args),
                       executor=args.executor, ray_address=args.ray_address,
                       episode_timeout=args.episode_timeout)
    summary = jobs.summarize(records, policy=args.policy)
    summary.update(seed_start=args.seed, command=args.command_line,
                   executor=args.executor or ("inprocess" if args.workers == 1 else "processes"))
    print(f"scenes: {jobs.suite}")
    print(format_row(summary))
    if summary["sim_errors"]:
        print(f"{summary['sim_errors']} episode(s) ended by a physics blow-up (sim_error)")
    if args.out:
        write_json(summary, args.out)
        print(f"wrote {args.out}")
    if args.card:
        from pushgrasp.weights import record_test_metrics

        key = args.policy + (f"@{args.threshold:g}" if args.threshold is not None else "")
        record_test_metrics(args.card, key, summary, args.command_line)
        print(f"recorded the metrics in {args.card}")
    if summary["failed_episodes"]:
        seeds_failed = ", ".join(str(f["seed"]) for f in summary["failed"][:5])
        print(f"pushgrasp evaluate: {summary['failed_episodes']} of {len(records)} episode(s) "
              f"failed (seeds {seeds_failed}; see 'failed' in the JSON): "
              f"{summary['failed'][0]['error']}", file=sys.stderr)
        return 1
    return 0


def _writable_file(path: str, flag: str) -> str:
    """path, after checking that a file can be written there (before any work is done)."""
    folder = os.path.dirname(os.path.abspath(path))
    if os.path.isdir(path):
        raise ConfigError(f"{flag} {path!r} is a folder; give a file name")
    if not os.path.isdir(folder) or not os.access(folder, os.W_OK):
        raise ConfigError(f"{flag} {path!r}: folder {folder!r} does not exist or is not writable")
    return path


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
    threshold = kwargs.pop("threshold", 0.7 if args.policy == "full" else None)
    policy = load_policy(args.policy, threshold=threshold, workspace=workspace, **kwargs)
    decision = policy.decide(projection.heightmap)
    data = {**decision.to_json(), "policy": args.policy, "workspace": list(workspace),
            "seen_fraction": float(projection.seen.mean())}
    tmp = out + ".tmp"
    with open(tmp, "w") as f:
        json.dump(data, f, indent=1)
    os.replace(tmp, out)
    print(json.dumps(data, indent=1))
    if picture:
        from pushgrasp import viz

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
    from pushgrasp.sim.rgbd_camera import CAMERA_HEIGHT, default_intrinsics, depth_image, look_at

    os.makedirs(args.out_dir, exist_ok=True)
    env_kwargs, options = _jobs(args, 1, args.seed).episode(args.seed)
    env = ClutterEnv(**env_kwargs)
    env.reset(seed=args.seed, options=options)
    k = default_intrinsics()
    tilt = np.radians(args.tilt)
    pose = look_at((0.0, -CAMERA_HEIGHT * np.sin(tilt), CAMERA_HEIGHT * np.cos(tilt)))
    depth = depth_image(k, pose, *env.scene.active_boxes()[:3])
    Image.fromarray(np.rint(depth * 1000).astype(np.uint16)).save(
        os.path.join(args.out_dir, "depth.png"))
    with open(os.path.join(args.out_dir, "K.json"), "w") as f:
        json.dump({f: getattr(k, f) for f in ("fx", "fy", "cx", "cy", "width", "height")}, f,
                  indent=1)
    with open(os.path.join(args.out_dir, "T.json"), "w") as f:
        json.dump({"camera_to_world": pose.tolist()}, f, indent=1)
    print(f"wrote depth.png, K.json, T.json into {args.out_dir}")
    return 0


def cmd_scenes(args) -> int:
    """Top views of one scene family at a few seeds, for the README."""
    from pushgrasp import viz

    seeds = [int(s) for s in _parse_floats(args.seeds, "--seeds")]
    print(viz.family_strip(args.family, seeds, args.out))
    return 0


def cmd_benchmark(args) -> int:
    from pushgrasp import benchmark
    from pushgrasp.evaluate import write_json

    counts = tuple(int(c) for c in args.objects.split(","))
    result = benchmark.run(counts, repeats=args.repeats)
    for row in result["scaling"]:
        print(f"{row['num_objects']:3d} blocks: heightmap {row['ms_per_heightmap']:.2f} ms, "
              f"grasp {row['ms_per_grasp']:.1f} ms, push {row['ms_per_push']:.1f} ms, "
              f"reset {row['s_per_reset']:.3f} s")
    if args.out:
        write_json(result, args.out)
        print(f"wrote {args.out}")
    return 0


def _parse_floats(text: str, name: str) -> list[float]:
    try:
        values = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ConfigError(f"{name} must be comma-separated numbers, got {text!r}") from None
    if not values:
        raise ConfigError(f"{name} is empty")
    return values


def cmd_sweep(args) -> int:
    """τ sweep of the full system: table + plot."""
    from pushgrasp import viz
    from pushgrasp.evaluate import write_json
    from pushgrasp.explain import sweep

    thresholds = _parse_floats(args.thresholds, "--thresholds")
    for t in thresholds:
        if not 0.0 <= t <= 1.0:
            raise ConfigError(f"--thresholds must lie within [0, 1], got {t}")
    from pushgrasp.executors import make_executor

    kwargs = {"weights": args.weights} if args.weights else {}
    if args.workers is not None and args.workers <= 0:
        raise ConfigError(f"--workers must be positive, got {args.workers}")
    jobs = _jobs(args, args.episodes, args.seed)
    with make_executor(args.executor, args.workers, ray_address=args.ray_address,
                       episode_timeout=args.episode_timeout) as executor:
        rows = sweep(thresholds, args.episodes, workers=args.workers, policy_kwargs=kwargs,
                     executor=executor, jobs=jobs)
    os.makedirs(args.out, exist_ok=True)
    lines = ["| τ | completion | grasp success | action efficiency | pushes / episode |",
             "|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['threshold']:.2f} | {100 * r['completion']:.1f}% | "
                     f"{100 * r['grasp_success']:.1f} ± {100 * r['grasp_success_ci95']:.1f}% | "
                     f"{100 * r['action_efficiency']:.1f} ± {100 * r['action_efficiency_ci95']:.1f}% | "
                     f"{r['mean_pushes']:.2f} |")
    table = "\n".join(lines)
    print(table)
    with open(os.path.join(args.out, "sweep.md"), "w") as f:
        f.write(table + "\n")
    write_json({"command": args.command_line, "suite": jobs.suite,
                "scene_files": list(jobs.files),
                "rows": [{k: v for k, v in r.items() if k != "per_episode"} for r in rows]},
               os.path.join(args.out, "sweep.json"))
    png = viz.plot_sweep(rows, os.path.join(args.out, "sweep.png"))
    print(f"wrote {png}")
    return 0


def cmd_explain(args) -> int:
    """Fig. 4 analogue: chosen steps of one episode with the decision drawn."""
    from pushgrasp import viz
    from pushgrasp.agents import make_policy
    from pushgrasp.env import ClutterEnv
    from pushgrasp.explain import record_episode

    name = args.policy or _default_demo_policy()
    env_kwargs, options = _jobs(args, 1, args.seed).episode(args.seed)
    env = ClutterEnv(**env_kwargs)
    policy = make_policy(name, **_policy_kwargs(args))
    steps = [int(x) for x in _parse_floats(args.steps, "--steps")] if args.steps else None
    rows, info = record_episode(env, policy, args.seed, steps=None, options=options)
    if steps is None:  # default: the first push (if any), the first and a late grasp
        pushes = [r for r in rows if r["outcome"] == "push"][:2]
        chosen = {rows[0]["step"], rows[len(rows) // 2]["step"], *(r["step"] for r in pushes)}
        steps = sorted(chosen)[:4]
    picked = [r for r in rows if r["step"] in steps]
    if not picked:
        raise ConfigError(f"--steps {args.steps}: the episode has only {len(rows)} steps")
    path = viz.decision_figure(picked, env.sim_cfg, args.out,
                               title=f"{name}, seed {args.seed}: {info['successes']}/"
                                     f"{info['grasps']} grasps, {info['pushes']} pushes")
    print(f"wrote {path} (steps {', '.join(str(r['step']) for r in picked)})")
    return 0


class _Parser(argparse.ArgumentParser):
    """Usage mistakes, like every other user error, are one line on stderr and exit 2."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def cmd_curves(args) -> int:
    """Learning curves (Fig. 3a/3b) from evaluation JSON files and a grasp-RL run."""
    from pushgrasp import viz

    evaluations = {}
    for item in args.eval or []:
        name, _, file = item.partition("=")
        if not file:
            raise ConfigError(f"--eval takes NAME=FILE.json, got {item!r}")
        with open(file) as f:
            data = json.load(f)
        evaluations[name] = data.get("row", data)  # a table row file (OUT/rows/KEY.json) too
    if args.run and not os.path.isdir(args.run):
        raise FileNotFoundError(f"run directory {args.run!r} does not exist")
    path = viz.plot_learning_curves(evaluations, args.run, args.out)
    if args.push_run:
        with open(os.path.join(args.push_run, "history.json")) as f:
            viz.plot_push_curve(json.load(f), args.push_out)
        print(f"wrote {args.push_out}")
    print(f"wrote {path}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="pushgrasp", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    def policy_options(p, default):
        p.add_argument("--policy", default=default, help="policy name (oracle, random, ...)")
        p.add_argument("--weights", help="weights file instead of the shipped one")
        p.add_argument("--threshold", type=float, help="push threshold τ for gated policies")
        p.add_argument("--grasp-weights", help="full: the grasp agent's weights (default: the "
                                                "shipped grasp_for_push.safetensors)")
        p.add_argument("--clearance", action=argparse.BooleanOptionalAction, default=None,
                       help="grasp agents: the finger-clearance check at evaluation (default: "
                            "on, off for grasp-paper)")
        p.add_argument("--objects", type=int, help="blocks per scene (default 25)")
        p.add_argument("--sim", action="append", metavar="KEY=VALUE",
                       help="override a SimConfig field (repeatable), e.g. workspace_size=0.6 "
                            "or gripper.max_opening=0.07")
        p.add_argument("--camera", choices=CAMERAS, default=None,
                       help="what the agents see: the exact top-down map (default), the "
                            "simulated depth camera projected into it, or that with noise")

    def scene_source_options(p, one_scene: bool = False):
        g = p.add_mutually_exclusive_group()
        g.add_argument("--family", choices=SCENE_FAMILIES,
                       help="scene family of the generated scenes (default pile: random drops)")
        if one_scene:
            g.add_argument("--scene", metavar="FILE|NAME",
                           help="place this arrangement: a scene JSON file or a shipped name "
                                "(pushgrasp.scenes)")
            return
        g.add_argument("--layout", metavar="NAME",
                       help="every episode on this shipped arrangement (pushgrasp.scenes)")
        g.add_argument("--scenes", metavar="PATH",
                       help="a scene JSON file or a folder of them: episode i uses file i mod n "
                            "(sorted); all are validated before the first episode")

    def executor_options(p):
        p.add_argument("--executor", choices=["inprocess", "processes", "ray"],
                       help="where episodes run (default: processes; inprocess for --workers 1)")
        p.add_argument("--ray-address", help="Ray cluster to join (default: $RAY_ADDRESS, else "
                                             "start a local instance); needs --executor ray")
        p.add_argument("--episode-timeout", type=float, default=EPISODE_TIMEOUT_S, metavar="S",
                       help="kill a local worker whose episode runs longer and report that "
                            f"episode as failed (default {EPISODE_TIMEOUT_S:g} s; processes only)")

    p = sub.add_parser("demo", help="run the trained system on a fresh scene; write GIF + PNG")
    policy_options(p, None)
    p.add_argument("--seed", type=int, help="scene seed (default: a fresh test seed)")
    p.add_argument("--out", help="output folder (default: a new pushgrasp-demo-* folder)")
    scene_source_options(p, one_scene=True)
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser("evaluate", help="run N test episodes and print the metrics")
    policy_options(p, "oracle")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--seed", type=int, default=TEST_SEED_START, help="first seed (test seeds)")
    p.add_argument("--workers", type=int, help="worker processes (default: all cores)")
    executor_options(p)
    p.add_argument("--out", help="JSON file for the summary and per-episode records")
    p.add_argument("--card", metavar="CARD.json",
                   help="also record the metrics and this command in that model card")
    scene_source_options(p)
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser("sweep", help="evaluate the full system over several thresholds τ")
    p.add_argument("--thresholds", default="0.5,0.6,0.7,0.8,0.9")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--seed", type=int, default=TEST_SEED_START)
    p.add_argument("--workers", type=int)
    executor_options(p)
    p.add_argument("--weights", help="push weights instead of the shipped ones")
    p.add_argument("--out", default="results/sweep", help="folder for sweep.md/.json/.png")
    scene_source_options(p)
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("explain", help="picture of chosen decisions of one episode (Fig. 4)")
    policy_options(p, None)
    p.add_argument("--seed", type=int, default=TEST_SEED_START)
    p.add_argument("--steps", help="comma-separated 1-based steps (default: a few of interest)")
    p.add_argument("--out", default="results/decisions.png")
    scene_source_options(p, one_scene=True)
    p.set_defaults(func=cmd_explain)

    p = sub.add_parser("curves", help="learning curves (Fig. 3) from evaluations and runs")
    p.add_argument("--eval", action="append", help="NAME=FILE.json of an evaluation (repeatable)")
    p.add_argument("--run", default="runs/grasp", help="grasp RL run directory (TensorBoard)")
    p.add_argument("--push-run", help="push RL run directory (history.json) for Fig. 3c")
    p.add_argument("--push-out", default="docs/fig3c_push_training.png")
    p.add_argument("--out", default="docs/fig3ab_grasp_training.png")
    p.set_defaults(func=cmd_curves)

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
    p.add_argument("--workspace", default="-0.25,0.25,-0.25,0.25", metavar="XMIN,XMAX,YMIN,YMAX",
                   help="workspace rectangle in the world frame, metres (default %(default)s)")
    p.add_argument("--policy", default="full", help="policy name (default %(default)s)")
    p.add_argument("--threshold", type=float, help="push threshold τ (full; default 0.7)")
    p.add_argument("--weights", help="weights file instead of the shipped one")
    p.add_argument("--out", required=True, help="decision JSON file")
    p.add_argument("--picture", help="also draw the decision on the heightmap (PNG)")
    p.set_defaults(func=cmd_act)

    p = sub.add_parser("render-depth", help="render the simulated depth camera on a scene: "
                                            "example inputs for `pushgrasp act`")
    p.add_argument("--seed", type=int, default=TEST_SEED_START)
    p.add_argument("--tilt", type=float, default=0.0,
                   help="degrees off vertical (the camera moves towards −y, 0.5 m from the "
                        "workspace centre, looking at it)")
    p.add_argument("--objects", type=int, help="blocks per scene (default 25)")
    p.add_argument("--sim", action="append", metavar="KEY=VALUE")
    scene_source_options(p, one_scene=True)
    p.add_argument("--out-dir", required=True)
    p.set_defaults(func=cmd_render_depth)

    p = sub.add_parser("scenes", help="pictures of a scene family: top views of a few seeds")
    p.add_argument("--family", required=True, choices=("pile", "dense", "packed", "mixture"))
    p.add_argument("--seeds", default="1000000,1000001,1000002,1000003",
                   help="comma-separated scene seeds (default: the first four test seeds)")
    p.add_argument("--out", required=True, help="PNG file")
    p.set_defaults(func=cmd_scenes)

    p = sub.add_parser("benchmark", help="simulator speed for several block counts")
    p.add_argument("--objects", default="10,25,50", help="comma-separated block counts")
    p.add_argument("--repeats", type=int, default=10)
    p.add_argument("--out", help="JSON file")
    p.set_defaults(func=cmd_benchmark)

    import importlib

    for module in _COMMAND_MODULES:
        try:
            commands = importlib.import_module(module)
        except ImportError:
            continue
        commands.add_commands(sub)
    return parser


_COMMAND_MODULES = ("pushgrasp.train.commands", "pushgrasp.baselines.commands")
"""Modules with an add_commands(subparsers) function (training stages, baselines and table)."""


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    args.command_line = "pushgrasp " + shlex.join(sys.argv[1:] if argv is None else argv)
    try:
        return int(args.func(args) or 0)
    except (ConfigError, ValueError, FileNotFoundError, ExecutorError) as err:
        text = " ".join(str(err).split()) or type(err).__name__
        print(f"pushgrasp {args.command}: error: {text}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"pushgrasp {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
