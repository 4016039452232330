"""`pushgrasp` command line: demo, evaluate, benchmark, and the training stages.

Errors a user can cause (bad values, missing or corrupt files) print one line and exit 2, and
are found before any work starts: every --sim field (SimConfig.validate), every scene file,
--seed, --objects and every output path (`preflight`; pushgrasp.outputs). Results are strict
JSON written atomically; multi-file outputs (demo, sweep, table, render-depth) appear as a unit
or not at all.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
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


EVALUATE_DEFAULTS = {"policy": "oracle", "episodes": 100}
"""What `evaluate` runs when --policy / --episodes are not given (it prints that it does)."""

WEIGHTS_HELP = ("weights instead of the shipped ones, for the network the policy loads: "
                "grasp, pretrained, grasp-paper → the grasp agent (GraspNets); full → the push "
                "agent (PushNets; the grasp agent is --grasp-weights); vpg, vpg-grasp-only → "
                "the VPG nets; oracle, oracle-free and random take no weights")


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


_TRUE, _FALSE = ("true", "yes", "on", "1"), ("false", "no", "off", "0")


def _sim_value(key: str, kind: str, text: str):
    """The text of --sim KEY=VALUE as a value of the field's type (int, float, bool, str, or a
    tuple of numbers written comma-separated), else ConfigError naming the field."""
    text = text.strip()
    if kind == "int":
        try:
            return int(text)
        except ValueError:
            raise ConfigError(f"--sim {key} must be an integer, got {text!r}") from None
    if kind == "float":
        try:
            return float(text)
        except ValueError:
            raise ConfigError(f"--sim {key} must be a number, got {text!r}") from None
    if kind == "bool":
        if text.lower() in _TRUE + _FALSE:
            return text.lower() in _TRUE
        raise ConfigError(f"--sim {key} must be true or false, got {text!r}")
    if kind == "str":
        return text
    if kind.startswith("tuple[float"):
        try:
            return tuple(float(x) for x in text.split(","))
        except ValueError:
            raise ConfigError(f"--sim {key} must be comma-separated numbers, "
                              f"got {text!r}") from None
    raise ConfigError(f"--sim {key} cannot be set from the command line")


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
        if key == "gripper":
            raise ConfigError("--sim gripper cannot be set; use gripper.KEY=VALUE")
        kind = types.get(key)
        value = _sim_value(key, kind, text) if kind is not None else text
        if key.startswith("gripper."):
            grip[key.split(".", 1)[1]] = value
        else:
            sim[key] = value
    gripper = replace(GripperConfig(), **grip)
    return {"sim": replace(SimConfig(), gripper=gripper, **sim).validate()}


def _check_objects(objects, flag: str = "--objects") -> None:
    from pushgrasp.config import MAX_OBJECTS

    if objects is not None and objects <= 0:
        raise ConfigError(f"{flag} must be positive, got {objects}")
    if objects is not None and objects > MAX_OBJECTS:
        raise ConfigError(f"{flag} must be at most {MAX_OBJECTS}, got {objects}")


def _env_kwargs(args) -> dict:
    """ClutterEnv kwargs of --objects, --sim and --camera, validated here (before any episode
    runs, not in each worker)."""
    import dataclasses

    from pushgrasp.config import SimConfig

    objects = getattr(args, "objects", None)
    _check_objects(objects)
    kwargs = _parse_sim(getattr(args, "sim", None))
    camera = getattr(args, "camera", None)
    if camera is not None:
        kwargs["sim"] = dataclasses.replace(kwargs.get("sim", SimConfig()), camera=camera).validate()
    if objects is not None:
        kwargs["num_objects"] = objects
        dataclasses.replace(kwargs.get("sim", SimConfig()), num_objects=objects).validate()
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

    from pushgrasp.outputs import atomic_dir, check_dir, write_json

    name = args.policy or _default_demo_policy()
    seed = (args.seed if args.seed is not None
            else TEST_SEED_START + int.from_bytes(os.urandom(3), "big"))
    out = check_dir(args.out or f"pushgrasp-demo-{datetime.datetime.now():%Y%m%d-%H%M%S}")
    jobs = _jobs(args, 1, seed)
    env_kwargs, options = jobs.episode(seed)
    env = ClutterEnv(**env_kwargs)
    policy = make_policy(name, **_policy_kwargs(args))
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
        before[:] = [env.color_view(), obs["heightmap"]]

    print(f"pushgrasp demo: policy={name} objects={env.sim_cfg.num_objects} seed={seed} "
          f"scenes={jobs.suite}")
    policy.reset(seed)
    env.reset(seed=seed, options=options)
    first = env.color_view()
    before = [first, env.heightmap]
    record = run_episode(env, policy, seed, on_step=on_step, options=options)
    summary = jobs.summarize([record], policy=name)
    print(format_row(summary))
    text = (f"{name}, seed {seed}: {record.successes}/{record.grasps} grasps succeeded, "
            f"{record.pushes} pushes, {'cleared' if record.cleared else record.end_reason}")
    with atomic_dir(out) as tmp:  # the three files appear together, or none
        viz.save_animation(frames, os.path.join(tmp, "episode.gif"))
        viz.save_summary(first, env.color_view(), text, os.path.join(tmp, "summary.png"))
        write_json(os.path.join(tmp, "episode.json"), summary)
    gif, png = os.path.join(out, "episode.gif"), os.path.join(out, "summary.png")
    print(f"wrote {gif}, {png}, {os.path.join(out, 'episode.json')}")
    return 0


def cmd_evaluate(args) -> int:
    from pushgrasp.evaluate import format_row, write_json

    defaults = []
    if args.policy is None:
        args.policy = EVALUATE_DEFAULTS["policy"]
        defaults.append(f"--policy {args.policy}")
    if args.episodes is None:
        args.episodes = EVALUATE_DEFAULTS["episodes"]
        defaults.append(f"--episodes {args.episodes}")
    if args.episodes <= 0:
        raise ConfigError(f"--episodes must be positive, got {args.episodes}")
    if args.workers is not None and args.workers <= 0:
        raise ConfigError(f"--workers must be positive, got {args.workers}")
    if args.card and not (args.card.endswith(".json") and os.path.isfile(args.card)):
        raise ConfigError(f"--card must name an existing model card (.json), got {args.card!r}")
    jobs = _jobs(args, args.episodes, args.seed)
    if defaults:
        print(f"pushgrasp evaluate: not given, so using the defaults {' '.join(defaults)}")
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
    from pushgrasp.outputs import check_file

    return check_file(path, flag)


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
    from pushgrasp.outputs import strict, write_json

    data = strict({**decision.to_json(), "policy": args.policy, "workspace": list(workspace),
                   "seen_fraction": float(projection.seen.mean())})
    write_json(out, data)
    print(json.dumps(data, indent=1, allow_nan=False))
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

    from pushgrasp.outputs import atomic_dir, write_json

    if not math.isfinite(args.tilt) or not -80 <= args.tilt <= 80:
        raise ConfigError(f"--tilt must be a finite angle in [-80, 80] degrees, got {args.tilt}")
    env_kwargs, options = _jobs(args, 1, args.seed).episode(args.seed)
    env = ClutterEnv(**env_kwargs)
    env.reset(seed=args.seed, options=options)
    k = default_intrinsics()
    tilt = np.radians(args.tilt)
    pose = look_at((0.0, -CAMERA_HEIGHT * np.sin(tilt), CAMERA_HEIGHT * np.cos(tilt)))
    depth = depth_image(k, pose, *env.scene.active_boxes()[:3])
    with atomic_dir(args.out_dir, "--out-dir") as tmp:
        Image.fromarray(np.rint(depth * 1000).astype(np.uint16)).save(
            os.path.join(tmp, "depth.png"))
        write_json(os.path.join(tmp, "K.json"),
                   {f: getattr(k, f) for f in ("fx", "fy", "cx", "cy", "width", "height")})
        write_json(os.path.join(tmp, "T.json"), {"camera_to_world": pose.tolist()})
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

    counts = tuple(_parse_ints(args.objects, "--objects"))
    for c in counts:
        _check_objects(c)
    if args.repeats <= 0:
        raise ConfigError(f"--repeats must be positive, got {args.repeats}")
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


def _parse_ints(text: str, name: str) -> list[int]:
    try:
        values = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ConfigError(f"{name} must be comma-separated integers, got {text!r}") from None
    if not values:
        raise ConfigError(f"{name} is empty")
    return values


def cmd_sweep(args) -> int:
    """τ sweep of the full system: table + plot."""
    from pushgrasp import viz
    from pushgrasp.explain import sweep
    from pushgrasp.outputs import atomic_dir, check_dir, write_json, write_text

    thresholds = _parse_floats(args.thresholds, "--thresholds")
    for t in thresholds:
        if not 0.0 <= t <= 1.0:
            raise ConfigError(f"--thresholds must lie within [0, 1], got {t}")
    from pushgrasp.executors import make_executor

    kwargs = {"weights": args.weights} if args.weights else {}
    if args.workers is not None and args.workers <= 0:
        raise ConfigError(f"--workers must be positive, got {args.workers}")
    if args.episodes <= 0:
        raise ConfigError(f"--episodes must be positive, got {args.episodes}")
    check_dir(args.out)
    jobs = _jobs(args, args.episodes, args.seed)
    with make_executor(args.executor, args.workers, ray_address=args.ray_address,
                       episode_timeout=args.episode_timeout) as executor:
        rows = sweep(thresholds, args.episodes, workers=args.workers, policy_kwargs=kwargs,
                     executor=executor, jobs=jobs)
    lines = ["| τ | completion | grasp success | action efficiency | pushes / episode |",
             "|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['threshold']:.2f} | {100 * r['completion']:.1f}% | "
                     f"{100 * r['grasp_success']:.1f} ± {100 * r['grasp_success_ci95']:.1f}% | "
                     f"{100 * r['action_efficiency']:.1f} ± {100 * r['action_efficiency_ci95']:.1f}% | "
                     f"{r['mean_pushes']:.2f} |")
    table = "\n".join(lines)
    print(table)
    with atomic_dir(args.out) as tmp:  # sweep.md, .json and .png appear together, or none
        write_text(os.path.join(tmp, "sweep.md"), table + "\n")
        write_json(os.path.join(tmp, "sweep.json"),
                   {"command": args.command_line, "suite": jobs.suite,
                    "scene_files": list(jobs.files),
                    "rows": [{k: v for k, v in r.items() if k != "per_episode"} for r in rows]})
        viz.plot_sweep(rows, os.path.join(tmp, "sweep.png"))
    print(f"wrote {os.path.join(args.out, 'sweep.png')}")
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


class _HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Shows each option's default, except where the help already says it or there is none."""

    def _get_help_string(self, action):
        text = action.help or ""
        if action.default in (None, False) or "default" in text or not text:
            return action.help
        return super()._get_help_string(action)


class _Parser(argparse.ArgumentParser):
    """Usage mistakes, like every other user error, are one line on stderr and exit 2; help
    shows the defaults (every subcommand's parser is one of these)."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", _HelpFormatter)
        super().__init__(*args, **kwargs)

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

    from pushgrasp.agents.registry import names as policy_names

    def policy_options(p, default_text):
        p.add_argument("--policy", choices=policy_names(), metavar="NAME",
                       help=f"policy to run: {', '.join(policy_names())} ({default_text})")
        p.add_argument("--weights", metavar="FILE.safetensors", help=WEIGHTS_HELP)
        p.add_argument("--threshold", type=float,
                       help="push threshold τ in [0, 1] of the full system (default 0.7)")
        p.add_argument("--grasp-weights", help="full: the grasp agent's weights (default: the "
                                                "shipped grasp_for_push.safetensors)")
        p.add_argument("--clearance", action=argparse.BooleanOptionalAction, default=None,
                       help="grasp agents: the finger-clearance check at evaluation (default: "
                            "on, off for grasp-paper)")
        p.add_argument("--objects", type=int, help="blocks per scene, 1 to 100 (default 25)")
        p.add_argument("--sim", action="append", metavar="KEY=VALUE",
                       help="override a SimConfig field (repeatable), e.g. workspace_size=0.6 "
                            "or gripper.max_opening=0.07; numbers, true/false, names, and "
                            "comma-separated tuples; every field is checked (finite, in range, "
                            "consistent) before any episode runs")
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

    p = sub.add_parser("demo", help="run the trained system on a fresh scene; write GIF + PNG",
                       description="Run a policy on one scene, print every decision, and write "
                                   "OUT/episode.gif, OUT/summary.png and OUT/episode.json "
                                   "(together, or none if the run fails).")
    policy_options(p, "default: full if its weights are shipped, else grasp, else oracle")
    p.add_argument("--seed", type=int, help="scene seed, ≥ 0 (default: a fresh test seed)")
    p.add_argument("--out", metavar="FOLDER",
                   help="output folder, created if needed (default: a new pushgrasp-demo-* "
                        "folder)")
    scene_source_options(p, one_scene=True)
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser("evaluate", help="run N test episodes and print the metrics",
                       description="Run a policy on test episodes (seeds SEED, SEED+1, ...) and "
                                   "print completion, grasp success and action efficiency. "
                                   "Without --policy or --episodes it says which defaults it "
                                   "uses.")
    policy_options(p, f"default: {EVALUATE_DEFAULTS['policy']}, announced when not given")
    p.add_argument("--episodes", type=int,
                   help=f"number of episodes (default: {EVALUATE_DEFAULTS['episodes']}, "
                        "announced when not given)")
    p.add_argument("--seed", type=int, default=TEST_SEED_START,
                   help="first scene seed, ≥ 0; episode i uses SEED + i (default: the first "
                        "test seed, %(default)s)")
    p.add_argument("--workers", type=int, help="worker processes (default: all cores)")
    executor_options(p)
    p.add_argument("--out", metavar="FILE.json",
                   help="strict JSON file for the summary and per-episode records (checked "
                        "before the first episode; written atomically)")
    p.add_argument("--card", metavar="CARD.json",
                   help="also record the metrics and this command in that model card")
    scene_source_options(p)
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser("sweep", help="evaluate the full system over several thresholds τ")
    p.add_argument("--thresholds", default="0.5,0.6,0.7,0.8,0.9",
                   help="comma-separated push thresholds τ in [0, 1]")
    p.add_argument("--episodes", type=int, default=100, help="episodes per threshold")
    p.add_argument("--seed", type=int, default=TEST_SEED_START,
                   help="first scene seed, ≥ 0; episode i uses SEED + i")
    p.add_argument("--workers", type=int, help="worker processes (default: all cores)")
    executor_options(p)
    p.add_argument("--weights", metavar="FILE.safetensors",
                   help="the full system's push agent (PushNets) instead of the shipped "
                        "push.safetensors; the grasp agent is the shipped one")
    p.add_argument("--out", default="results/sweep", metavar="FOLDER",
                   help="folder for sweep.md/.json/.png (written together, or none)")
    scene_source_options(p)
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("explain", help="picture of chosen decisions of one episode (Fig. 4)")
    policy_options(p, "default: full if its weights are shipped, else grasp, else oracle")
    p.add_argument("--seed", type=int, default=TEST_SEED_START, help="scene seed, ≥ 0")
    p.add_argument("--steps", help="comma-separated 1-based steps (default: a few of interest)")
    p.add_argument("--out", default="results/decisions.png", metavar="FILE.png",
                   help="picture file")
    scene_source_options(p, one_scene=True)
    p.set_defaults(func=cmd_explain)

    p = sub.add_parser("curves", help="learning curves (Fig. 3) from evaluations and runs")
    p.add_argument("--eval", action="append", help="NAME=FILE.json of an evaluation (repeatable)")
    p.add_argument("--run", default="runs/grasp", help="grasp RL run directory (TensorBoard)")
    p.add_argument("--push-run", help="push RL run directory (history.json) for Fig. 3c")
    p.add_argument("--push-out", default="docs/fig3c_push_training.png",
                   help="picture file of Fig. 3c (with --push-run)")
    p.add_argument("--out", default="docs/fig3ab_grasp_training.png",
                   help="picture file of Fig. 3a/3b")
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
    p.add_argument("--policy", default="full", choices=policy_names(), metavar="NAME",
                   help=f"policy: {', '.join(policy_names())} (default %(default)s)")
    p.add_argument("--threshold", type=float, help="push threshold τ (full; default 0.7)")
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

    p = sub.add_parser("scenes", help="pictures of a scene family: top views of a few seeds")
    p.add_argument("--family", required=True, choices=("pile", "dense", "packed", "mixture"))
    p.add_argument("--seeds", default="1000000,1000001,1000002,1000003",
                   help="comma-separated scene seeds (default: the first four test seeds)")
    p.add_argument("--out", required=True, help="PNG file")
    p.set_defaults(func=cmd_scenes)

    p = sub.add_parser("benchmark", help="simulator speed for several block counts")
    p.add_argument("--objects", default="10,25,50", help="comma-separated block counts")
    p.add_argument("--repeats", type=int, default=10, help="timed repeats per count")
    p.add_argument("--out", metavar="FILE.json", help="strict JSON file of the measurements")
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


OUTPUTS = {
    "demo": (("out", "dir"),), "evaluate": (("out", "file"),), "sweep": (("out", "dir"),),
    "explain": (("out", "file"),), "curves": (("out", "file"), ("push_out", "file")),
    "act": (("out", "file"), ("picture", "file")), "render-depth": (("out_dir", "dir"),),
    "scenes": (("out", "file"),), "benchmark": (("out", "file"),),
    "table": (("out", "dir"),), "latency": (("out", "file"),),
}
"""Each command's output options: a file or a folder, checked by `preflight` before any work."""


def preflight(args) -> None:
    """Checks shared by the commands of OUTPUTS, before any work: every output path can be
    written (a file where a file is expected, a folder where a folder is; not under a file; in
    a writable folder), --seed is ≥ 0 and --objects within range. ConfigError names the flag."""
    from pushgrasp.outputs import check_dir, check_file

    if args.command not in OUTPUTS:
        return
    seed = getattr(args, "seed", None)
    if isinstance(seed, int) and seed < 0:
        raise ConfigError(f"--seed must be ≥ 0 (seeds are non-negative integers), got {seed}")
    objects = getattr(args, "objects", None)
    if isinstance(objects, int):
        _check_objects(objects)
    for attr, kind in OUTPUTS[args.command]:
        path = getattr(args, attr, None)
        if path is None or (attr == "push_out" and not getattr(args, "push_run", None)):
            continue
        flag = "--" + attr.replace("_", "-")
        (check_dir if kind == "dir" else check_file)(path, flag)


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    args.command_line = "pushgrasp " + shlex.join(sys.argv[1:] if argv is None else argv)
    try:
        preflight(args)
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
