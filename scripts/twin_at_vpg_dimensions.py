"""Is VPG's cases' difficulty their shapes' dimensions? The twin at VPG's own dimensions.

    python scripts/twin_at_vpg_dimensions.py POLICY EPISODES [OUT.json]

Plays `shape-clusters` validation scenes (seeds 900 000+) in this process with every shape at
VPG's own dimensions (sim.shapes.VPG_DIMENSIONS) instead of drawn around them; the draws are
still made, so the arrangements follow the family's rules. Prints grasp success, action
efficiency and pushes an episode, to compare with `pushgrasp evaluate --policy POLICY --family
shape-clusters --seed 900000 --episodes EPISODES`.
"""

from __future__ import annotations

import argparse

from pushgrasp.config import VALIDATION_SEED_START
from pushgrasp.eval.evaluate import evaluate, evaluation_jobs, write_json
from pushgrasp.eval.metrics import summarize
from pushgrasp.sim import shapes


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("policy")
    p.add_argument("episodes", type=int)
    p.add_argument("out", nargs="?")
    args = p.parse_args()
    drawn = shapes._dimensions

    def vpg_dimensions(kind, rng):
        drawn(kind, rng)  # the same draws, so the rest of the scene comes out as before
        return shapes.VPG_DIMENSIONS[kind]

    shapes._dimensions = vpg_dimensions  # in this process only: the episodes run in it
    jobs = evaluation_jobs(args.episodes, VALIDATION_SEED_START, family="shape-clusters")
    records = evaluate(args.policy, jobs.seeds, workers=1, executor="inprocess",
                       env_kwargs=jobs.env_kwargs)
    summary = summarize(records, args.policy)
    if args.out:
        write_json(summary, args.out)
    print(f"{args.policy}, shape-clusters at VPG's dimensions ({args.episodes}): grasp success "
          f"{100 * summary['grasp_success']:.1f}%, action efficiency "
          f"{100 * summary['action_efficiency']:.1f}%, pushes/ep {summary['mean_pushes']:.2f}")


if __name__ == "__main__":
    main()
