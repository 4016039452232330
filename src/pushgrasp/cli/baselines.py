"""Commands of the baselines and the results table:

    pushgrasp train-vpg --variant vpg|vpg-grasp-only [--steps 2500] [--out ...] [--resume] [--ship]
    pushgrasp table [--episodes 100] [--suite pile|dense|packed|tight|challenging|PATH]
                    [--workers 2] [--out results/table]
    pushgrasp latency [--decisions 30]    decision time per action, VPG vs the full system

Output paths, seeds and budgets are checked before any work (pushgrasp.cli.preflight); other
bad input raises ValueError / ConfigError with a one-line message (the CLI prints it).
"""

from __future__ import annotations

import argparse
import json
import shutil

from pushgrasp.cli.common import check_outputs, command_line, family_option, set_option


def cmd_train_vpg(args) -> int:
    from pushgrasp.baselines.vpg.train import VPGTrainConfig, run_vpg_training
    from pushgrasp.weights import card_path, shipped

    cfg = VPGTrainConfig(variant=args.variant, steps=args.steps, num_objects=args.objects,
                         scene_family=args.family,
                         seed_start=args.seed_start, optimizer=args.optimizer, lr=args.lr,
                         seed=args.seed,
                         threads=args.threads, checkpoint_every=args.checkpoint_every)
    from pushgrasp import overrides

    cfg = overrides.apply(cfg, args.set).validate()
    run_dir = args.run_dir or f"runs/{args.variant}"
    out = args.out or f"{run_dir}/{args.variant}.safetensors"
    check_outputs(argparse.Namespace(run_dir=run_dir, out=out),  # the defaults, if not given
                  (("run_dir", "dir"), ("out", "file")))
    card = run_vpg_training(cfg, out, run_dir, resume=args.resume, command=command_line(),
                            progress=not args.quiet)
    m = card["metrics"]["training"]
    print(f"wrote {out}: {m['steps']} actions in {m['wall_s']:.0f} s, {m['train_grasps']} grasps "
          f"(success {m['train_grasp_success']:.3f}, last 100: "
          f"{m['train_grasp_success_last100']}), {m['train_pushes']} pushes, "
          f"{m['train_episodes_cleared']}/{m['train_episodes_finished']} episodes cleared")
    if args.ship:
        dst = shipped(args.variant)
        shutil.copyfile(out, dst)
        shutil.copyfile(card_path(out), card_path(dst))
        print(f"shipped {dst}")
    return 0


def cmd_table(args) -> int:
    from pushgrasp.eval.table import make_table

    if args.episodes <= 0:
        raise ValueError(f"--episodes must be positive, got {args.episodes}")
    if args.workers is not None and args.workers <= 0:
        raise ValueError(f"--workers must be positive, got {args.workers}")
    if args.objects is not None and args.objects <= 0:
        raise ValueError(f"--objects must be positive, got {args.objects}")
    rows = args.rows.split(",") if args.rows else None
    result = make_table(args.episodes, suite=args.suite, workers=args.workers, out=args.out,
                        objects=args.objects, rows=rows, command=command_line(),
                        progress=not args.quiet, cards=args.cards, resume=args.resume)
    print(result["markdown"])
    print(f"wrote {', '.join(result['files'])}")
    return 0


def cmd_latency(args) -> int:
    from pushgrasp.eval.evaluate import write_json
    from pushgrasp.eval.table import latency_benchmark

    if args.decisions <= 0:
        raise ValueError(f"--decisions must be positive, got {args.decisions}")
    r = latency_benchmark(decisions=args.decisions, objects=args.objects or 25)
    print(json.dumps({k: v for k, v in r.items() if k != "samples_ms"}, indent=1))
    if args.out:
        write_json(r, args.out)
        print(f"wrote {args.out}")
    return 0


def add_commands(subparsers) -> None:
    _add_train_vpg(subparsers)
    _add_table(subparsers)
    _add_latency(subparsers)


def _add_train_vpg(subparsers) -> None:
    from pushgrasp.baselines.vpg.train import VARIANTS, VPGTrainConfig

    d = VPGTrainConfig()
    s = subparsers.add_parser("train-vpg", aliases=["vpg-train"],
                              help="train the VPG baseline (Zeng et al. 2018) in this simulator")
    s.add_argument("--variant", choices=VARIANTS, default="vpg",
                   help="vpg (grasps and pushes) or vpg-grasp-only")
    s.add_argument("--steps", type=int, default=d.steps,
                   help="environment actions (the budget), positive")
    s.add_argument("--objects", type=int, default=d.num_objects, help="blocks per training scene")
    s.add_argument("--seed-start", type=int, default=d.seed_start,
                   help="scene seed of the first training episode (a training seed, below the "
                        "validation seeds)")
    family_option(s, d.scene_family)
    s.add_argument("--optimizer", choices=["adam", "sgd"], default=d.optimizer,
                   help="adam (default) or sgd (VPG's, momentum 0.9; use with --lr 1e-4)")
    s.add_argument("--lr", type=float, default=d.lr, help="learning rate, positive")
    s.add_argument("--seed", type=int, default=d.seed,
                   help="seed of the networks and the exploration, ≥ 0")
    s.add_argument("--threads", type=int, default=d.threads,
                   help="torch threads (0: as many as torch picks)")
    s.add_argument("--checkpoint-every", type=int, default=d.checkpoint_every,
                   help="actions between checkpoints; 0: only at the end")
    s.add_argument("--run-dir", metavar="FOLDER",
                   help="folder for the TensorBoard logs and checkpoints, created if needed "
                        "(default runs/VARIANT); checked before training starts")
    s.add_argument("--out", metavar="FILE.safetensors",
                   help="weights file to write, with its model card beside it (default "
                        "RUN_DIR/VARIANT.safetensors); checked before training starts")
    s.add_argument("--resume", action="store_true", help="continue from the run-dir checkpoint")
    s.add_argument("--ship", action="store_true",
                   help="also copy weights + card into the package's shipped weights")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    set_option(s, d)
    s.set_defaults(func=cmd_train_vpg)


def _add_table(subparsers) -> None:
    s = subparsers.add_parser("table", help="Table 1: every policy on the same test scenes, "
                                            "beside the published figures")
    s.add_argument("--episodes", type=int, default=100, help="episodes per row")
    s.add_argument("--suite", default="pile", metavar="SUITE|PATH",
                   help="scene family (pile, dense, packed, tight; random = pile), challenging, "
                        "shapes, vpg-cases (VPG's 11 test cases), novel-heldout, or a "
                        "folder of scene JSON files cycled in sorted order (default %(default)s)")
    s.add_argument("--workers", type=int, help="worker processes (default: all cores)")
    s.add_argument("--objects", type=int, help="blocks per random scene (default 25; 12 "
                                               "for shapes and novel-heldout)")
    s.add_argument("--rows", help="comma-separated policy keys to run (default: all rows)")
    s.add_argument("--out", default="results/table", help="folder for table.md/.csv/.json/.png")
    s.add_argument("--cards", action="store_true",
                   help="also record each learned row's metrics in its weights' model card")
    s.add_argument("--resume", action="store_true",
                   help="keep the rows OUT/table.json already holds for this suite and episode "
                        "count; run only the others (table.json is saved after every row)")
    s.add_argument("--quiet", action="store_true")
    s.set_defaults(func=cmd_table)


def _add_latency(subparsers) -> None:
    s = subparsers.add_parser("latency", help="decision time per action on one CPU thread: "
                                              "VPG vs the full system, in one run")
    s.add_argument("--decisions", type=int, default=30)
    s.add_argument("--objects", type=int, default=25)
    s.add_argument("--out", help="JSON file")
    s.set_defaults(func=cmd_latency)
