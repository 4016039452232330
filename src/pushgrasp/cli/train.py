"""Commands of the training stages:

    pushgrasp collect  [--episodes 150] [--workers 2] [--out data/oracle.npz]
    pushgrasp pretrain [--data data/oracle.npz] [--epochs 8]
                       [--out runs/pretrain/pretrained.safetensors]
    pushgrasp train grasp [--init PRETRAINED] [--grasps 2500] [--out ...] [--resume]
    pushgrasp train push [--grasp-weights GRASP] [--pushes 400] [--out ...] [--resume]
    pushgrasp train push-teacher --label FAMILY:EPISODES[:SEED_START] ... [--out ...]
    pushgrasp pipeline [--pushes 400]  collect → pretrain → train grasp (→ push) from scratch, timed

Output paths, seeds and budgets are checked before any work (pushgrasp.cli.preflight); other
bad input raises ValueError / ConfigError with a one-line message (the CLI prints it).
"""

from __future__ import annotations

import argparse
import dataclasses
import json

from pushgrasp import overrides
from pushgrasp.cli.common import command_line, family_option, set_option

DEFAULT_DATA = "data/oracle.npz"


def cmd_collect(args) -> int:
    from pushgrasp.train.collect import CollectConfig, collect

    cfg = CollectConfig(episodes=args.episodes, workers=args.workers, seed_start=args.seed_start,
                        oracle=args.oracle, scene_family=args.family)
    cfg = overrides.apply(cfg, args.set)
    meta = collect(cfg, args.out, progress=not args.quiet, resume=args.resume)
    print(f"wrote {args.out}: {meta['examples']} successful oracle grasps from "
          f"{meta['episodes']} episodes (oracle grasp success {meta['oracle_grasp_success']:.3f}, "
          f"{meta['wall_s']:.0f} s)")
    return 0


def cmd_pretrain(args) -> int:
    from pushgrasp.train.pretrain import PretrainConfig, run_pretrain

    cfg = PretrainConfig(epochs=args.epochs, batch_size=args.batch_size, lr=args.lr,
                         seed=args.seed, threads=args.threads)
    cfg = overrides.apply(cfg, args.set)
    card = run_pretrain(args.data, args.out, cfg, run_dir=args.run_dir, command=command_line(),
                        progress=not args.quiet, resume=args.resume)
    print(f"wrote {args.out} ({card['wall_s']:.0f} s); held-out: "
          + json.dumps({k: round(v, 4) for k, v in (card["metrics"]["heldout"] or {}).items()}))
    return 0


def cmd_train(args) -> int:
    from pushgrasp.train.grasp_rl import GraspRLConfig, run_grasp_rl
    from pushgrasp.weights import shipped

    cfg = GraspRLConfig(grasps=args.grasps, seed=args.seed, threads=args.threads,
                        bc_weight=args.bc_weight, scene_family=args.family,
                        explore_clearance=args.explore_clearance)
    if args.checkpoint_every is not None:
        cfg = dataclasses.replace(cfg, checkpoint_every=args.checkpoint_every)
    if args.objects is not None:
        cfg = dataclasses.replace(cfg, num_objects=args.objects)
    cfg = overrides.apply(cfg, args.set)
    init = args.init or str(shipped("pretrained"))
    card = run_grasp_rl(init, args.out, cfg, args.run_dir, args.data, resume=args.resume,
                        command=command_line(), progress=not args.quiet)
    m = card["metrics"]["training"]
    print(f"wrote {args.out}: {m['grasps']} grasps in {m['wall_s']:.0f} s, training grasp "
          f"success {m['train_grasp_success']:.3f} (last 100: {m['train_grasp_success_last100']})")
    return 0


def cmd_train_push(args) -> int:
    from pushgrasp.train.push_rl import PushRLConfig, run_push_rl
    from pushgrasp.weights import shipped

    cfg = PushRLConfig(threshold=args.threshold, seed=args.seed, train_grasp=args.train_grasp,
                       scene_family=args.family)
    if args.pushes is not None:
        cfg = dataclasses.replace(cfg, pushes=args.pushes)
    if args.max_episodes is not None:
        cfg = dataclasses.replace(cfg, max_episodes=args.max_episodes)
    if args.checkpoint_every is not None:
        cfg = dataclasses.replace(cfg, checkpoint_every=args.checkpoint_every)
    if args.objects is not None:
        cfg = dataclasses.replace(cfg, objects=args.objects)
    cfg = overrides.apply(cfg, args.set)
    out, run_dir = args.out, args.run_dir
    grasp = args.grasp_weights or str(shipped("grasp"))
    card = run_push_rl(grasp, out, cfg, run_dir, resume=args.resume, command=command_line(),
                       progress=not args.quiet)
    m = card["metrics"]["training"]
    print(f"wrote {out}: {m['pushes']} pushes over {m['episodes']} episodes in "
          f"{m['wall_s']:.0f} s; training grasp success {m['train_grasp_success']}, "
          f"mean R_push {m['train_mean_push_reward']}")
    return 0


def cmd_train_push_teacher(args) -> int:
    from pushgrasp.train.push_teacher import PushTeacherConfig, parse_source, run_push_teacher
    from pushgrasp.weights import shipped

    cfg = PushTeacherConfig(epochs=args.epochs, seed=args.seed, threads=args.threads,
                            mixture_weights=_mixture(args.mixture))
    cfg = overrides.apply(cfg, args.set)
    sources = [parse_source(t) for t in args.label]
    grasp = args.grasp_weights or str(shipped("grasp_for_push"))
    card = run_push_teacher(grasp, args.out, cfg, args.run_dir, command=command_line(),
                            progress=not args.quiet, sources=sources)
    d, fit = card["data"], card["metrics"]["fit"]
    print(f"wrote {args.out}: {d['pushes']} labelled pushes from "
          f"{len(sources)} source(s), best direction {d['mean_best_reward']}, "
          f"fit critic loss {fit['critic_loss']}, {card['wall_s']:.0f} s")
    return 0


def _mixture(text):
    """--mixture W,W,… as a tuple of floats (SimConfig.validate checks them), or None."""
    if not text:
        return None
    try:
        return tuple(float(v) for v in text.split(","))
    except ValueError:
        raise ValueError(f"--mixture must be comma-separated numbers, got {text!r}") from None


def cmd_pipeline(args) -> int:
    from pushgrasp.train.pipeline import run_pipeline

    s = run_pipeline(args.out_dir, args.data, args.episodes, args.workers, args.epochs,
                     args.grasps, args.eval_episodes, progress=not args.quiet,
                     pushes=args.pushes, family=args.family, oracle=args.oracle,
                     vpg_steps=args.vpg_steps, push_episodes=args.push_episodes,
                     explore_clearance=args.explore_clearance, camera=args.camera,
                     command=command_line(), mixture_weights=_mixture(args.mixture),
                     push_teacher=args.push_teacher)
    print(json.dumps(s, indent=1))
    return 0


def _common_train_options(s, seed, threads, out, run_dir, unit, every, objects) -> None:
    s.add_argument("--seed", type=int, default=seed,
                   help="seed of the networks and the exploration noise, ≥ 0")
    s.add_argument("--threads", type=int, default=threads,
                   help="torch threads (0: as many as torch picks)")
    s.add_argument("--out", default=out, metavar="FILE.safetensors",
                   help="weights file to write, with its model card beside it (.json); checked "
                        "before training starts")
    s.add_argument("--run-dir", default=run_dir, metavar="FOLDER",
                   help="folder for this run's TensorBoard logs and checkpoints, created if "
                        "needed; checked before training starts")
    s.add_argument("--resume", action="store_true",
                   help="continue from the newest complete checkpoint in the run dir")
    s.add_argument("--checkpoint-every", type=int, default=None,
                   help=f"{unit} between checkpoints, written at the next episode end; 0: only "
                        f"at the end (default {every})")
    s.add_argument("--objects", type=int, default=None,
                   help=f"blocks per training scene (default {objects})")
    s.add_argument("--quiet", action="store_true", help="no progress bar")


def add_commands(subparsers) -> None:
    from pushgrasp.train.collect import CollectConfig
    from pushgrasp.train.grasp_rl import GraspRLConfig
    from pushgrasp.train.pretrain import PretrainConfig
    from pushgrasp.train.push_rl import PushRLConfig

    c, p, g = CollectConfig(), PretrainConfig(), GraspRLConfig()
    _add_collect(subparsers, c)
    _add_pretrain(subparsers, p)
    t = subparsers.add_parser("train", help="a reinforcement learning stage: grasp or push")
    stages = t.add_subparsers(dest="stage", required=True, metavar="{grasp,push,push-teacher}")
    _add_train_grasp(stages, t.formatter_class, g)
    _add_train_push(stages, t.formatter_class, PushRLConfig())
    _add_train_push_teacher(stages, t.formatter_class)
    _add_pipeline(subparsers, c, p, g)


def _add_collect(subparsers, c) -> None:
    s = subparsers.add_parser("collect", help="run the oracle in training scenes; keep its "
                                              "successful grasps as a dataset")
    s.add_argument("--episodes", type=int, default=c.episodes,
                   help="oracle episodes to run, positive")
    s.add_argument("--workers", type=int, default=c.workers, help="worker processes")
    s.add_argument("--seed-start", type=int, default=c.seed_start,
                   help="scene seed of the first episode (episode i uses SEED_START + i; all "
                        "must be training seeds, below the validation seeds)")
    family_option(s, c.scene_family)
    s.add_argument("--oracle", choices=["oracle-free", "oracle"], default=c.oracle,
                   help="labelling oracle: free sides (ours) or the paper's (default %(default)s)")
    s.add_argument("--out", default=DEFAULT_DATA, metavar="FILE.npz",
                   help="dataset file to write (finished episodes are kept in OUT.parts/ until "
                        "it is); checked before any episode runs")
    s.add_argument("--resume", action="store_true",
                   help="keep the episodes an interrupted run already saved")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    set_option(s, c)
    s.set_defaults(func=cmd_collect)


def _add_pretrain(subparsers, p) -> None:
    s = subparsers.add_parser("pretrain", help="supervised pretraining of the grasp networks "
                                               "on the oracle dataset")
    s.add_argument("--data", default=DEFAULT_DATA, metavar="FILE.npz",
                   help="oracle dataset to learn from (written by `pushgrasp collect`)")
    s.add_argument("--epochs", type=int, default=p.epochs, help="passes over the dataset")
    s.add_argument("--batch-size", type=int, default=p.batch_size, help="examples per step")
    s.add_argument("--lr", type=float, default=p.lr, help="Adam learning rate")
    s.add_argument("--seed", type=int, default=p.seed,
                   help="seed of the networks and the batch order, ≥ 0")
    s.add_argument("--threads", type=int, default=p.threads,
                   help="torch threads (0: as many as torch picks)")
    s.add_argument("--out", default="runs/pretrain/pretrained.safetensors",
                   metavar="FILE.safetensors",
                   help="weights file to write, with its model card beside it (.json); checked "
                        "before training starts")
    s.add_argument("--run-dir", default="runs/pretrain", metavar="FOLDER",
                   help="folder for the TensorBoard logs and the checkpoint, created if needed; "
                        "checked before training starts")
    s.add_argument("--resume", action="store_true", help="continue from the run-dir checkpoint "
                                                         "(written after every epoch)")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    set_option(s, p)
    s.set_defaults(func=cmd_pretrain)


def _add_train_grasp(stages, formatter_class, g) -> None:
    s = stages.add_parser("grasp", help="TD3 refinement of the grasp agent (GraspRLConfig)",
                          formatter_class=formatter_class)
    s.add_argument("--init", default=None, help="GraspNets weights to start from "
                                                "(default: the shipped pretrained weights)")
    s.add_argument("--data", default=DEFAULT_DATA, help="oracle dataset for the BC term")
    s.add_argument("--grasps", type=int, default=g.grasps,
                   help="grasp attempts to train on (the budget), positive")
    s.add_argument("--bc-weight", type=float, default=g.bc_weight,
                   help="weight of the oracle-data term of the position branch")
    s.add_argument("--explore-clearance", action=argparse.BooleanOptionalAction,
                   default=g.explore_clearance,
                   help="greedy exploration grasps pass the finger-clearance check")
    family_option(s, g.scene_family)
    _common_train_options(s, g.seed, g.threads, "runs/grasp/grasp.safetensors", "runs/grasp",
                          "grasps", g.checkpoint_every, g.num_objects)
    set_option(s, g)
    s.set_defaults(func=cmd_train)


def _add_train_push(stages, formatter_class, u) -> None:
    s = stages.add_parser("push", help="TD3 training of the push agent against the frozen "
                                       "grasp agent (PushRLConfig)",
                          formatter_class=formatter_class)
    s.add_argument("--grasp-weights", default=None, help="the frozen grasp agent "
                                                         "(default: the shipped grasp weights)")
    s.add_argument("--pushes", type=int, default=None,
                   help=f"push transitions to learn from (the budget), positive (default "
                        f"{u.pushes})")
    s.add_argument("--threshold", type=float, default=u.threshold,
                   help="the gate's τ, in [0, 1]")
    s.add_argument("--train-grasp", action="store_true",
                   help="unfreeze the grasp agent's angle branch (co-training)")
    s.add_argument("--max-episodes", type=int, default=None,
                   help=f"stop after this many episodes (default {u.max_episodes})")
    family_option(s, u.scene_family)
    _common_train_options(s, u.seed, u.threads, "runs/push/push.safetensors", "runs/push",
                          "pushes", u.checkpoint_every, u.objects)
    set_option(s, u)
    s.set_defaults(func=cmd_train_push)


def _add_train_push_teacher(stages, formatter_class) -> None:
    from pushgrasp.train.push_teacher import PushTeacherConfig

    u = PushTeacherConfig()
    s = stages.add_parser("push-teacher", help="fit the push agent to a lookahead teacher's "
                                               "labels (PushTeacherConfig)",
                          formatter_class=formatter_class,
                          epilog="The shipped push agent: --label shape-clusters:300 --label "
                                 "shape-clusters:400:800300 --label mixture:100 --label "
                                 "packed:60 --mixture 0.1,0.15,0.25,0.25,0.25,0 --set "
                                 "label=grasp (docs/training.md).")
    s.add_argument("--label", action="append", required=True, metavar="FAMILY:EPISODES[:SEED]",
                   help="training scenes to label: a family, a number of episodes and the first "
                        f"seed (default {u.seed_start}); repeat to fit several families at once")
    s.add_argument("--grasp-weights", default=None,
                   help="the frozen grasp agent (default: the shipped grasp_for_push weights)")
    s.add_argument("--epochs", type=int, default=u.epochs,
                   help="passes over the rotated labels, positive")
    s.add_argument("--mixture", metavar="W,…",
                   help="for a mixture source: the weights of pile, dense, packed, tight, shapes "
                        "and novel (default SimConfig.mixture_weights)")
    s.add_argument("--seed", type=int, default=u.seed, help="seed of the fit, ≥ 0")
    s.add_argument("--threads", type=int, default=u.threads,
                   help="torch threads (0: as many as torch picks)")
    s.add_argument("--out", default="runs/push-teacher/push.safetensors",
                   metavar="FILE.safetensors", help="weights file to write, with its model card")
    s.add_argument("--run-dir", default="runs/push-teacher", metavar="FOLDER",
                   help="folder for each source's labels (reused when rerun with the same "
                        "config)")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    set_option(s, u)
    s.set_defaults(func=cmd_train_push_teacher)


def _add_pipeline(subparsers, c, p, g) -> None:
    s = subparsers.add_parser("pipeline", help="collect → pretrain → train grasp from scratch, "
                                               "timed; writes weights and model cards")
    s.add_argument("--out-dir", default="runs/pipeline", metavar="FOLDER",
                   help="folder for the weights, model cards, pipeline.json and each stage's "
                        "logs/; checked before the collection starts")
    s.add_argument("--data", default=DEFAULT_DATA, metavar="FILE.npz",
                   help="oracle dataset the collection writes and pretraining reads")
    s.add_argument("--episodes", type=int, default=c.episodes,
                   help="oracle episodes of the collection, positive")
    s.add_argument("--workers", type=int, default=2,
                   help="worker processes of the collection (and of --eval-episodes)")
    s.add_argument("--epochs", type=int, default=p.epochs,
                   help="pretraining passes over the dataset, positive")
    s.add_argument("--grasps", type=int, default=g.grasps,
                   help="grasp attempts of grasp RL, positive")
    s.add_argument("--eval-episodes", type=int, default=0,
                   help="also evaluate both policies on this many test seeds")
    s.add_argument("--quiet", action="store_true", help="no progress bars")
    s.add_argument("--pushes", type=int, default=0,
                   help="also train the push agent on this many pushes (e.g. 400)")
    s.add_argument("--push-episodes", type=int, default=None,
                   help="at most this many push-training episodes (default: PushRLConfig's)")
    s.add_argument("--push-teacher", type=int, default=0, metavar="EPISODES",
                   help="with --pushes: first start the push agent from a lookahead teacher's "
                        "labels on this many training scenes (0: push RL from scratch)")
    family_option(s, c.scene_family)
    s.add_argument("--oracle", choices=["oracle-free", "oracle"], default=c.oracle,
                   help="labelling oracle (default %(default)s)")
    s.add_argument("--explore-clearance", action=argparse.BooleanOptionalAction,
                   default=g.explore_clearance,
                   help="grasp RL explores through the finger-clearance check")
    s.add_argument("--vpg-steps", type=int, default=0,
                   help="also train both VPG baselines for this many actions each, beside ours")
    s.add_argument("--mixture", metavar="W,…",
                   help="with --family mixture: the weights of pile, dense, packed, tight, shapes "
                        "and novel (default SimConfig.mixture_weights)")
    from pushgrasp.config import CAMERAS

    s.add_argument("--camera", choices=CAMERAS, default="exact",
                   help="what every stage's agent sees: the exact top-down map, the simulated "
                        "depth camera projected into it, or that with noise")
    s.set_defaults(func=cmd_pipeline)

