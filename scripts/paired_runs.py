"""Two runs of the same seeds, side by side: grasp success / action
efficiency (pushes an episode) of each, and the paired difference B − A in both metrics.

    python scripts/paired_runs.py A.json B.json [C.json D.json ...]   # pairs: (A, B), (C, D)

Each file is a `pushgrasp evaluate --out` file or a Table 1 row (results/table-S/rows/R.json).

The differences are the per-episode ones of Table 1 (eval/table.py's paired_difference: mean
and 95% paired-bootstrap interval, percentage points). One markdown row per pair.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from pushgrasp.eval.table import paired_difference


def load_run(path: Path) -> dict:
    """An evaluate summary, from its file or from a Table 1 row file (which wraps one)."""
    data = json.loads(path.read_text())
    if "row" in data:
        return {**data["row"], "suite": data.get("suite"), "episodes": data["episodes"]}
    return data


def summary(run: dict) -> str:
    return (f"{100 * run['grasp_success']:.1f} / {100 * run['action_efficiency']:.1f} "
            f"({run['mean_pushes']:.2f})")


def difference(b: dict, a: dict, metric: str) -> str:
    d = paired_difference(b, a, metric)
    return "n/a" if d is None else f"{100 * d[0]:+.1f} [{100 * d[1]:+.1f}, {100 * d[2]:+.1f}]"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("files", nargs="+", type=Path, help="pairs of evaluate files: A B [C D ...]")
    args = p.parse_args()
    if len(args.files) % 2:
        p.error("give the files in pairs: A B [C D ...]")
    print("| family (episodes) | A | B | paired ΔAE | paired ΔGS |\n|---|---|---|---|---|")
    for fa, fb in zip(args.files[::2], args.files[1::2]):
        a, b = (load_run(f) for f in (fa, fb))
        print(f"| {b.get('suite', fb.stem)} ({b['episodes']}) | {summary(a)} | {summary(b)} | "
              f"{difference(b, a, 'action_efficiency')} | {difference(b, a, 'grasp_success')} |")


if __name__ == "__main__":
    main()
