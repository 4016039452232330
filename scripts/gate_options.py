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
    jobs = evaluation_jobs(args.episodes, args.seed, family=args.family)
    records = evaluate("full", jobs.seeds, workers=args.workers, policy_kwargs=options,
                       env_kwargs=jobs.env_kwargs)
    summary = {**summarize(records, "full"), "suite": args.family, "kwargs": options}
    write_json(summary, args.out)
    print(f"{args.family} {options}: grasp success {100 * summary['grasp_success']:.1f}%, "
          f"action efficiency {100 * summary['action_efficiency']:.1f}%, "
          f"pushes/ep {summary['mean_pushes']:.2f}")


if __name__ == "__main__":
    main()
