#!/usr/bin/env python3
"""Check that a change moved no outcome: rerun the first N test episodes of every Table 1 row of
a suite with the code as it is, and compare their per-episode records with the saved rows.

    scripts/compare_rows.py --suite pile --episodes 20 [--rows results/table-pile/rows]
        [--workers 2] [--table-rows grasp,full-0.7]

Compared per episode: grasps, successes, pushes, actions, picked, cleared, lost, end reason
(timings are left out). Prints one line per row and exits 1 if any episode differs.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

FIELDS = ("seed", "grasps", "successes", "pushes", "actions", "picked", "cleared", "lost",
          "end_reason")


def outcomes(row_file: Path, n: int) -> list[dict]:
    row = json.loads(row_file.read_text())["row"]
    return [{k: e[k] for k in FIELDS} for e in row["per_episode"][:n]]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--suite", default="pile")
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--rows", help="saved rows folder (default results/table-SUITE/rows)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--table-rows", help="Table 1 row keys to rerun (default: every saved row)")
    args = ap.parse_args()
    saved = Path(args.rows or f"results/table-{args.suite}/rows")
    keys = args.table_rows or ",".join(sorted(f.stem for f in saved.glob("*.json")))
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "table"
        subprocess.run([sys.executable, "-m", "pushgrasp.cli", "table", "--suite", args.suite,
                        "--episodes", str(args.episodes), "--workers", str(args.workers),
                        "--rows", keys, "--out", str(out), "--quiet"],
                       check=True, stdout=subprocess.DEVNULL)
        changed = 0
        for new in sorted((out / "rows").glob("*.json")):
            old = saved / new.name
            if not old.is_file():
                print(f"{new.stem}: no saved row")
                continue
            a, b = outcomes(old, args.episodes), outcomes(new, args.episodes)
            diff = [x["seed"] for x, y in zip(a, b) if x != y]
            changed += bool(diff)
            print(f"{new.stem}: {len(b)} episodes, "
                  + ("identical" if not diff else f"{len(diff)} differ (seeds {diff[:5]})"))
    return 1 if changed else 0


if __name__ == "__main__":
    raise SystemExit(main())
