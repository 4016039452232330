"""What the commands share: the parser (one-line usage errors, defaults in the help), the option
groups (policy, scene source, executor, --family, --set), --sim / --objects / list parsing, the
policy and env kwargs built from them, and the checks `preflight` runs before any work.

Every check raises ConfigError naming the flag; `pushgrasp.cli.main` prints it as one line on
stderr and exits 2.
"""

from __future__ import annotations

import argparse
import math
import os
import shlex
import sys

from pushgrasp import overrides
from pushgrasp.config import (
    CAMERAS,
    DEFAULT_THRESHOLD,
    EPISODE_TIMEOUT_S,
    SCENE_FAMILIES,
    ConfigError,
)

WEIGHTS_HELP = ("weights instead of the shipped ones, for the network the policy loads: "
                "grasp, pretrained, grasp-paper → the grasp agent (GraspNets); full → the push "
                "agent (PushNets; the grasp agent is --grasp-weights); vpg, vpg-grasp-only → "
                "the VPG nets; oracle, oracle-free and random take no weights")


def command_line() -> str:
    """This process's command line as `pushgrasp ...` (recorded in model cards)."""
    return "pushgrasp " + " ".join(shlex.quote(a) for a in sys.argv[1:])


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
    if getattr(args, "align", None) is not None:
        kwargs["align"] = args.align
    if getattr(args, "jaw_check", None) is not None:
        kwargs["jaw_check"] = args.jaw_check
    if getattr(args, "trust_aligned", None) is not None:
        kwargs["trust_aligned"] = args.trust_aligned
    return kwargs


def _parse_sim(items) -> dict:
    """--sim KEY=VALUE (repeatable; gripper.KEY for the gripper) → {"sim": SimConfig}, validated:
    the same typed mapping as the trainers' --set (pushgrasp.overrides)."""
    from pushgrasp import overrides
    from pushgrasp.config import SimConfig

    if not items:
        return {}
    return {"sim": overrides.apply(SimConfig(), items, flag="--sim").validate()}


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
        sim = kwargs.get("sim", SimConfig())
        kwargs["sim"] = dataclasses.replace(sim, camera=camera).validate()
    if objects is not None:
        kwargs["num_objects"] = objects
        dataclasses.replace(kwargs.get("sim", SimConfig()), num_objects=objects).validate()
    return kwargs


def _jobs(args, episodes: int, seed_start: int):
    """The episodes that --family / --layout / --scenes (or demo's --scene) ask for, every
    scene file validated before anything runs (see evaluate.evaluation_jobs)."""
    from pathlib import Path

    from pushgrasp.eval.evaluate import evaluation_jobs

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


def _writable_file(path: str, flag: str) -> str:
    """path, after checking that a file can be written there (before any work is done)."""
    from pushgrasp.outputs import check_file

    return check_file(path, flag)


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


# --------------------------------------------------------------------------- checks before work
RULES = {">0": (lambda v: v > 0, "positive"), "≥0": (lambda v: v >= 0, "≥ 0"),
         "[0,1]": (lambda v: 0 <= v <= 1, "within [0, 1]")}
"""The range rules of preflight's RANGES table: a test, and how the error says it."""


def check_range(flag: str, value, rule: str) -> None:
    """ConfigError naming `flag` unless `value` is finite and obeys `rule` (a key of RULES)."""
    test, text = RULES[rule]
    if not (math.isfinite(value) and test(value)):
        raise ConfigError(f"{flag} must be {text}, got {value}")


def check_seed(value, flag: str = "--seed") -> None:
    if isinstance(value, int) and value < 0:
        raise ConfigError(f"{flag} must be ≥ 0 (seeds are non-negative integers), got {value}")


def check_outputs(args, outputs) -> None:
    """Each (attribute, "file" | "dir") of `outputs` that args holds can be written there (a file
    where a file is expected, a folder where a folder is; not under a file; in a writable
    folder). Nothing is created."""
    from pushgrasp.outputs import check_dir, check_file

    for attr, kind in outputs:
        path = getattr(args, attr, None)
        if path is None or (attr == "push_out" and not getattr(args, "push_run", None)):
            continue
        flag = "--" + attr.replace("_", "-")
        (check_dir if kind == "dir" else check_file)(path, flag)


# --------------------------------------------------------------------------- the parser
class _HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Shows each option's default, except where the help already says it or there is none
    (a default of 0 is shown: only None and False count as none)."""

    def _get_help_string(self, action):
        text = action.help or ""
        if action.default is None or action.default is False or "default" in text or not text:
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


def policy_options(p, default_text: str) -> None:
    from pushgrasp.agents.registry import names as policy_names

    p.add_argument("--policy", choices=policy_names(), metavar="NAME",
                   help=f"policy to run: {', '.join(policy_names())} ({default_text})")
    p.add_argument("--weights", metavar="FILE.safetensors", help=WEIGHTS_HELP)
    p.add_argument("--threshold", type=float,
                   help=f"push threshold τ in [0, 1] of the full system "
                        f"(default {DEFAULT_THRESHOLD:g})")
    p.add_argument("--grasp-weights", help="full: the grasp agent's weights (default: the "
                                            "shipped grasp_for_push.safetensors)")
    p.add_argument("--clearance", action=argparse.BooleanOptionalAction, default=None,
                   help="grasp agents: the finger-clearance check at evaluation (default: "
                        "on, off for grasp-paper)")
    p.add_argument("--align", action=argparse.BooleanOptionalAction, default=None,
                   help="grasp agents: turn each grasp onto its block's faces "
                        "(agents/face_align.py; default: on, off for grasp-paper)")
    p.add_argument("--jaw-check", action=argparse.BooleanOptionalAction, default=None,
                   help="grasp agents, with --align: a face-aligned grasp with a neighbour "
                        "standing across the jaw is not clear (agents/jaw.py; default: on)")
    p.add_argument("--trust-aligned", action=argparse.BooleanOptionalAction, default=None,
                   help="full systems: grasp a clear face-aligned proposal whatever Q "
                        "(default: on)")
    p.add_argument("--objects", type=int, help="blocks per scene, 1 to 100 (default 25; 12 "
                                               "for shapes, novel and novel-heldout)")
    p.add_argument("--sim", action="append", metavar="KEY=VALUE",
                   help="override a SimConfig field (repeatable), e.g. workspace_size=0.6 "
                        "or gripper.max_opening=0.07; numbers, true/false, names, and "
                        "comma-separated tuples; every field is checked (finite, in range, "
                        "consistent) before any episode runs")
    p.add_argument("--camera", choices=CAMERAS, default=None,
                   help="what the agents see: the exact top-down map (default), the "
                        "simulated depth camera projected into it, or that with noise")


def scene_source_options(p, one_scene: bool = False) -> None:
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


def executor_options(p) -> None:
    p.add_argument("--executor", choices=["inprocess", "processes", "ray"],
                   help="where episodes run (default: processes; inprocess for --workers 1)")
    p.add_argument("--ray-address", help="Ray cluster to join (default: $RAY_ADDRESS, else "
                                         "start a local instance); needs --executor ray")
    p.add_argument("--episode-timeout", type=float, default=EPISODE_TIMEOUT_S, metavar="S",
                   help="kill a local worker whose episode runs longer and report that "
                        f"episode as failed (default {EPISODE_TIMEOUT_S:g} s; processes only)")


def family_option(parser, default: str) -> None:
    parser.add_argument("--family", choices=SCENE_FAMILIES, default=default,
                        help="scene family of the training scenes (default %(default)s)")


def set_option(parser, config) -> None:
    """--set KEY=VALUE for every field of the stage's config (overrides.py)."""
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help=overrides.help_text(config))
