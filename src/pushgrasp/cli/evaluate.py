"""Commands that run policies on test episodes, and the figures drawn from them:

    pushgrasp demo      one scene, every decision printed; episode.gif, summary.png, episode.json
    pushgrasp evaluate  N test episodes → completion, grasp success, action efficiency
    pushgrasp sweep     the full system over several thresholds τ
    pushgrasp explain   chosen decisions of one episode drawn (Fig. 4)
    pushgrasp curves    learning curves (Fig. 3) from evaluations and runs
"""

from __future__ import annotations

import datetime
import json
import os
import sys

from pushgrasp.cli.common import (
    _default_demo_policy,
    _jobs,
    _parse_floats,
    _policy_kwargs,
    executor_options,
    policy_options,
    scene_source_options,
)
from pushgrasp.config import TEST_SEED_START, ConfigError

EVALUATE_DEFAULTS = {"policy": "oracle", "episodes": 100}
"""What `evaluate` runs when --policy / --episodes are not given (it prints that it does)."""


def cmd_demo(args) -> int:
    """Run a policy on one fresh scene, print every decision, write a GIF and a summary PNG."""
    from pushgrasp.agents import make_policy
    from pushgrasp.env import ClutterEnv
    from pushgrasp.eval import viz
    from pushgrasp.eval.evaluate import format_row, run_episode
    from pushgrasp.outputs import atomic_dir, check_dir, write_json

    name = args.policy or _default_demo_policy()
    seed = (args.seed if args.seed is not None
            else TEST_SEED_START + int.from_bytes(os.urandom(3), "big"))
    out = check_dir(args.out or f"pushgrasp-demo-{datetime.datetime.now():%Y%m%d-%H%M%S}")
    jobs = _jobs(args, 1, seed)
    env_kwargs, options = jobs.episode(seed)
    env = ClutterEnv(**env_kwargs)
    policy = make_policy(name, sim=env.sim_cfg, **_policy_kwargs(args))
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
        angle = float(action['angle'][0])
        print(f"step {step[0]:3d}  {kind} pixel=({r:2d},{c:2d}) angle={angle:+.2f}"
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
    from pushgrasp.eval.evaluate import format_row, write_json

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


def cmd_sweep(args) -> int:
    """τ sweep of the full system: table + plot."""
    from pushgrasp.eval import viz
    from pushgrasp.eval.explain import sweep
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
                     f"{100 * r['action_efficiency']:.1f} ± "
                     f"{100 * r['action_efficiency_ci95']:.1f}% | "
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
    from pushgrasp.agents import make_policy
    from pushgrasp.env import ClutterEnv
    from pushgrasp.eval import viz
    from pushgrasp.eval.explain import record_episode

    name = args.policy or _default_demo_policy()
    env_kwargs, options = _jobs(args, 1, args.seed).episode(args.seed)
    env = ClutterEnv(**env_kwargs)
    policy = make_policy(name, sim=env.sim_cfg, **_policy_kwargs(args))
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


def cmd_curves(args) -> int:
    """Learning curves (Fig. 3a/3b) from evaluation JSON files and a grasp-RL run."""
    from pushgrasp.eval import viz

    evaluations = {}
    for item in args.eval or []:
        name, _, file = item.partition("=")
        if not file:
            raise ConfigError(f"--eval takes NAME=FILE.json, got {item!r}")
        with open(file) as f:
            data = json.load(f)
        evaluations[name] = data.get("row", data)  # a table row file (OUT/rows/KEY.json) too
    if args.run and not (os.path.isdir(args.run) or os.path.isfile(args.run)):
        raise ConfigError(f"--run {args.run!r}: no such run directory or scalar export")
    path = viz.plot_learning_curves(evaluations, args.run, args.out)
    if args.push_run:
        history = (args.push_run if os.path.isfile(args.push_run)
                   else os.path.join(args.push_run, "history.json"))
        if not os.path.isfile(history):
            raise ConfigError(f"--push-run {args.push_run!r}: no history.json there")
        with open(history) as f:
            viz.plot_push_curve(json.load(f), args.push_out)
        print(f"wrote {args.push_out}")
    print(f"wrote {path}")
    return 0


def add_commands(sub) -> None:
    _add_demo(sub)
    _add_evaluate(sub)
    _add_sweep(sub)
    _add_explain(sub)
    _add_curves(sub)


def _add_demo(sub) -> None:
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


def _add_evaluate(sub) -> None:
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


def _add_sweep(sub) -> None:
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


def _add_explain(sub) -> None:
    p = sub.add_parser("explain", help="picture of chosen decisions of one episode (Fig. 4)")
    policy_options(p, "default: full if its weights are shipped, else grasp, else oracle")
    p.add_argument("--seed", type=int, default=TEST_SEED_START, help="scene seed, ≥ 0")
    p.add_argument("--steps", help="comma-separated 1-based steps (default: a few of interest)")
    p.add_argument("--out", default="results/decisions.png", metavar="FILE.png",
                   help="picture file")
    scene_source_options(p, one_scene=True)
    p.set_defaults(func=cmd_explain)


def _add_curves(sub) -> None:
    p = sub.add_parser("curves", help="learning curves (Fig. 3) from evaluations and runs")
    p.add_argument("--eval", action="append", help="NAME=FILE.json of an evaluation (repeatable)")
    p.add_argument("--run", default="results/training/grasp_rl_v3b.json",
                   help="grasp RL run directory (TensorBoard), or its scalar export (the shipped "
                        "agent's is the default)")
    p.add_argument("--push-run", help="push RL run directory, or its history.json, for Fig. 3c "
                                      "(the shipped agent's: "
                                      "results/training/push_rl_v4_history.json)")
    p.add_argument("--push-out", default="docs/fig3c_push_training.png",
                   help="picture file of Fig. 3c (with --push-run)")
    p.add_argument("--out", default="docs/fig3ab_grasp_training.png",
                   help="picture file of Fig. 3a/3b")
    p.set_defaults(func=cmd_curves)
