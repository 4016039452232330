"""The full system with gate options other than the shipped ones, on validation scenes.

    python scripts/gate_options.py FAMILY EPISODES OUT.json ['{"push_floor": 0.5}']
    python scripts/paired_runs.py SHIPPED.json OUT.json      # the paired difference

Runs `pushgrasp evaluate --policy full --family FAMILY --seed 900000 --episodes EPISODES
--workers 2` with the options given as JSON (any of agents/registry.py's FULL_OPTIONS, such as
push_directions, push_floor, push_pixels, max_consecutive_pushes or threshold) and writes the
evaluate summary, with the options under "kwargs". `{}` is the shipped system.
"""

from __future__ import annotations

import argparse
import json

from pushgrasp.config import VALIDATION_SEED_START
from pushgrasp.eval.evaluate import evaluate, evaluation_jobs, write_json
from pushgrasp.eval.metrics import summarize


def validation_summary(policy: str, family: str, episodes: int, seed: int = VALIDATION_SEED_START,
                       options: dict | None = None, workers: int = 2,
                       executor: str | None = None) -> dict:
    """`pushgrasp evaluate`'s summary of `policy` with `options` on `family` from `seed`."""
    jobs = evaluation_jobs(episodes, seed, family=family)
    records = evaluate(policy, jobs.seeds, workers=workers, policy_kwargs=options or {},
                       env_kwargs=jobs.env_kwargs, executor=executor)
    return {**summarize(records, policy), "suite": family, "kwargs": options or {}}


def one_line(summary: dict) -> str:
    return (f"grasp success {100 * summary['grasp_success']:.1f}%, action efficiency "
            f"{100 * summary['action_efficiency']:.1f}%, pushes/ep {summary['mean_pushes']:.2f}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("family")
    p.add_argument("episodes", type=int)
    p.add_argument("out")
    p.add_argument("options", nargs="?", default="{}", help="full-system options as JSON")
    p.add_argument("--seed", type=int, default=VALIDATION_SEED_START)
    p.add_argument("--workers", type=int, default=2)
    args = p.parse_args()
    options = json.loads(args.options)
    summary = validation_summary("full", args.family, args.episodes, args.seed, options,
                                 args.workers)
    write_json(summary, args.out)
    print(f"{args.family} {options}: {one_line(summary)}")


if __name__ == "__main__":
    main()
