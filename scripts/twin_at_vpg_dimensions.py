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

from gate_options import one_line, validation_summary  # scripts/, beside this one

from pushgrasp.eval.evaluate import write_json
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
    summary = validation_summary(args.policy, "shape-clusters", args.episodes, workers=1,
                                 executor="inprocess")
    if args.out:
        write_json(summary, args.out)
    print(f"{args.policy}, shape-clusters at VPG's dimensions ({args.episodes}): "
          f"{one_line(summary)}")


if __name__ == "__main__":
    main()
