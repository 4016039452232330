"""`pushgrasp` command line: demo, evaluate, benchmark, and the training stages.

Errors a user can cause (bad values, missing or corrupt files) print one line and exit 2, and
are found before any work starts: every --sim field (SimConfig.validate), every scene file,
--seed, --objects, the training budgets and every output path (`preflight`; pushgrasp.outputs).
Results are strict JSON written atomically; multi-file outputs (demo, sweep, table,
render-depth) appear as a unit or not at all.

The commands live in this package by job: evaluate.py (demo, evaluate, sweep, explain, curves),
camera.py (act, render-depth), serve.py (serve), simulator.py (scenes, benchmark), train.py
(collect, pretrain, train grasp|push, pipeline), baselines.py (train-vpg, table, latency);
common.py holds what they share. ``pushgrasp`` and ``python -m pushgrasp.cli`` both run `main`.
"""

from __future__ import annotations

import shlex
import sys

from pushgrasp.cli import baselines, camera, evaluate, serve, simulator, train
from pushgrasp.cli.common import (  # noqa: F401  (re-exported: pushgrasp.cli._parse_sim, ...)
    _check_objects,
    _env_kwargs,
    _parse_sim,
    _Parser,
    _policy_kwargs,
    check_outputs,
    check_range,
    check_seed,
)
from pushgrasp.config import ConfigError
from pushgrasp.executors import ExecutorError

COMMAND_MODULES = (evaluate, camera, serve, simulator, train, baselines)
"""Modules with an add_commands(subparsers) function, in the order `--help` lists them."""

ALIASES = {"vpg-train": "train-vpg"}
"""Other names of a command (argparse stores the name typed): the tables below use the first."""

OUTPUTS = {
    "demo": (("out", "dir"),), "evaluate": (("out", "file"),), "sweep": (("out", "dir"),),
    "explain": (("out", "file"),), "curves": (("out", "file"), ("push_out", "file")),
    "act": (("out", "file"), ("picture", "file")), "render-depth": (("out_dir", "dir"),),
    "scenes": (("out", "file"),), "benchmark": (("out", "file"),), "import-mesh": (("out", "dir"),),
    "table": (("out", "dir"),), "latency": (("out", "file"),),
    "collect": (("out", "file"),), "pretrain": (("out", "file"), ("run_dir", "dir")),
    "train": (("out", "file"), ("run_dir", "dir")),
    "train-vpg": (("out", "file"), ("run_dir", "dir")),
    "pipeline": (("out_dir", "dir"), ("data", "file")),
}
"""Each command's output options: a file or a folder, checked by `preflight` before any work
(pretrain's and train grasp's --data are read, not written: their loaders check them)."""

RANGES = {
    "collect": (("episodes", ">0"), ("workers", ">0")),
    "pretrain": (("epochs", ">0"), ("batch_size", ">0"), ("lr", ">0"), ("threads", "≥0")),
    "train": (("grasps", ">0"), ("pushes", ">0"), ("max_episodes", ">0"), ("bc_weight", "≥0"),
              ("threshold", "[0,1]"), ("threads", "≥0"), ("checkpoint_every", "≥0"),
              ("epochs", ">0")),
    "train-vpg": (("steps", ">0"), ("lr", ">0"), ("threads", "≥0"), ("checkpoint_every", "≥0")),
    "pipeline": (("episodes", ">0"), ("workers", ">0"), ("epochs", ">0"), ("grasps", ">0"),
                 ("pushes", "≥0"), ("push_episodes", ">0"), ("eval_episodes", "≥0"),
                 ("vpg_steps", "≥0"), ("push_teacher", "≥0")),
}
"""Numeric options checked by `preflight` when given (common.RULES: >0 positive, ≥0, [0,1])."""


def build_parser() -> _Parser:
    parser = _Parser(prog="pushgrasp", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for module in COMMAND_MODULES:
        module.add_commands(sub)
    return parser


def preflight(args) -> None:
    """Checks shared by the commands of OUTPUTS, before any work: every output path can be
    written (a file where a file is expected, a folder where a folder is; not under a file; in
    a writable folder), --seed and --seed-start are ≥ 0, --objects is within range and the
    options of RANGES obey their rule. ConfigError names the flag; nothing is created."""
    command = ALIASES.get(args.command, args.command)
    if command not in OUTPUTS:
        return
    check_seed(getattr(args, "seed", None))
    check_seed(getattr(args, "seed_start", None), "--seed-start")
    objects = getattr(args, "objects", None)
    if isinstance(objects, int):
        _check_objects(objects)
    for attr, rule in RANGES.get(command, ()):
        value = getattr(args, attr, None)
        if value is not None:
            check_range("--" + attr.replace("_", "-"), value, rule)
    check_outputs(args, OUTPUTS[command])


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
