"""The README's summary tables: six rows of each suite's Table 1, read from results/.

    python scripts/summary_tables.py            # after scripts/reproduce.sh (or the table commands)

Each table's full version, with intervals, paired differences and every row, is in
docs/results.md and results/table-SUITE/table.md.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

SUITES = ("pile", "dense", "packed", "tight", "challenging", "shapes", "vpg-cases",
          "novel-heldout")
ROWS = ("full-0.7", "full-objects-0.7", "full-0.7-first", "grasp", "vpg", "vpg-grasp-only")


def pct(value) -> str:
    return "–" if value is None else f"{100 * value:.1f}"


def suite_table(results: Path, suite: str) -> str:
    table = json.loads((results / f"table-{suite}" / "table.json").read_text())
    rows = {row["key"]: row for row in table["rows"]}
    lines = [f"**{suite}** ({table['episodes']} test episodes a row)", "",
             "| | completion % | grasp success % | action efficiency % | pushes / ep |",
             "|---|---|---|---|---|"]
    for key in ROWS:
        row = rows.get(key)
        if row is None or not row.get("available", True):
            continue
        lines.append(f"| {row['label']} | {pct(row['completion'])} | {pct(row['grasp_success'])}"
                     f" | {pct(row['action_efficiency'])} | {row['mean_pushes']:.1f} |")
    return "\n".join(lines)


def main(argv: list[str]) -> None:
    results = Path(argv[0]) if argv else Path(__file__).resolve().parents[1] / "results"
    print("\n\n".join(suite_table(results, s) for s in SUITES))


if __name__ == "__main__":
    main(sys.argv[1:])
