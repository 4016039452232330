"""Write the measured tables into the docs, from results/ (after scripts/reproduce.sh).

    python scripts/doc_tables.py          # rewrites them in docs/results.md and docs/objects.md

- docs/results.md: each "Table 1, SUITE" section's table, its caption and paired differences,
  are results/table-SUITE/table.md as `pushgrasp table` wrote it.
- docs/objects.md: the box-trained weights' summary on the object suites, the same beside the
  agents trained with objects (once their VPG rows are in the tables), and the pushes each VPG
  case needed (episode i of the vpg-cases suite plays case i mod 11).
- docs/results.md: the physics robustness table (results/physics/table.md) and the τ sweeps
  on piles and packed clusters (results/sweep-SUITE/sweep.md), in that order.
- docs/robots.md: the camera robustness table, from results/robustness/ (the exact rows of
  `full` are Table 1's).

- README.md: the summary tables (scripts/summary_tables.py), from the pile table up to "Where
  the targets stand".

The prose around the tables is written by hand; `python scripts/targets.py` gives the targets.
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BOX_SUITES = ("tight", "packed", "pile", "dense", "challenging")
OBJECT_SUITES = ("shapes", "vpg-cases", "novel-heldout")
OBJECT_ROWS = (("full-0.7", None), ("full-0.7-first", "Full System τ=0.7, paper's gate"),
               ("grasp", None), ("vpg", None), ("vpg-grasp-only", None))
RETRAINED_ROWS = tuple((k, None) for k in (
    "full-0.7", "full-objects-0.7", "grasp", "grasp-objects", "vpg", "vpg-objects",
    "vpg-grasp-only", "vpg-grasp-only-objects"))
"""The rows of docs/objects.md's second summary: each box-trained agent beside its run-v7obj
twin, trained with objects."""
CASES = 11
OBJECTS_HEADER = "| suite (episodes) | row | completion % | GS % | AE % | pushes / episode |"
CASES_HEADER = "| case | full τ=0.7 | paper's gate | VPG | cleared (full / VPG, of 3) |"
CAMERA_HEADER = ("| suite | agent | camera | completion | grasp success | action efficiency | "
                 "pushes / ep | lost / ep |")
PHYSICS_HEADER = "| suite | policy | μ 0.5 |"
SWEEP_HEADER = "| τ | completion | grasp success | action efficiency | pushes / episode |"
CAMERA_AGENTS = (("full", "full (exact map)"), ("full-camera", "full-camera (noisy camera)"))
CAMERAS = ("exact", "projected", "projected-noisy")


def _rows(results: Path, suite: str) -> tuple[int, dict]:
    table = json.loads((results / f"table-{suite}" / "table.json").read_text())
    return table["episodes"], {row["key"]: row for row in table["rows"]}


def results_sections(text: str, results: Path) -> str:
    """docs/results.md with every box suite's Table 1 block replaced by its table.md."""
    for suite in BOX_SUITES:
        block = (results / f"table-{suite}" / "table.md").read_text().strip()
        pattern = re.compile(rf"^Table 1 — suite `{re.escape(suite)}`,.*?(?=\n!\[Table 1)",
                             re.S | re.M)
        match = pattern.search(text)
        if match is None:
            raise SystemExit(f"docs/results.md: no Table 1 block for suite {suite}")
        text = text[:match.start()] + block + "\n" + text[match.end():]
    return text


def _pm(row, key) -> str:
    return f"{100 * row[key]:.1f} ± {100 * row[key + '_ci95']:.1f}"


def objects_summary(results: Path, which=OBJECT_ROWS) -> str:
    lines = [OBJECTS_HEADER, "|---|---|---|---|---|---|"]
    for suite in OBJECT_SUITES:
        episodes, rows = _rows(results, suite)
        for i, (key, label) in enumerate(which):
            row = rows[key]
            name = f"{suite} ({episodes})" if i == 0 else ""
            lines.append(f"| {name} | {label or row['label']} | {100 * row['completion']:.1f} | "
                         f"{_pm(row, 'grasp_success')} | {_pm(row, 'action_efficiency')} | "
                         f"{row['mean_pushes']:.1f} |")
    return "\n".join(lines)


def case_pushes(results: Path) -> str:
    _, rows = _rows(results, "vpg-cases")
    lines = [CASES_HEADER, "|---|---|---|---|---|"]
    per = {key: rows[key]["per_episode"] for key in ("full-0.7", "full-0.7-first", "vpg")}
    for case in range(CASES):
        eps = {k: v[case::CASES] for k, v in per.items()}
        mean = {k: sum(e["pushes"] for e in v) / len(v) for k, v in eps.items()}
        cleared = {k: sum(bool(e["cleared"]) for e in v) for k, v in eps.items()}
        lines.append(f"| vpg_case_{case:02d} | {mean['full-0.7']:g} | {mean['full-0.7-first']:g}"
                     f" | {mean['vpg']:g} | {cleared['full-0.7']} / {cleared['vpg']} |")
    return "\n".join(lines)


def camera_rows(results: Path) -> str:
    lines = [CAMERA_HEADER, "|---|---|---|---|---|---|---|---|"]
    for suite in ("packed", "pile"):
        for agent, label in CAMERA_AGENTS:
            for camera in CAMERAS:
                if agent == "full" and camera == "exact":
                    row, camera = _rows(results, suite)[1]["full-0.7"], "exact (Table 1)"
                else:
                    path = results / "robustness" / f"{agent}-{suite}-{camera}.json"
                    row = json.loads(path.read_text())
                lines.append(f"| {suite} | {label} | {camera} | {100 * row['completion']:.0f}% | "
                             f"{_pm(row, 'grasp_success')}% | {_pm(row, 'action_efficiency')}% | "
                             f"{row['mean_pushes']:.2f} | {row['mean_lost']:.2f} |")
    return "\n".join(lines)


def markdown_table(path: Path) -> str:
    """The first markdown table of a file (its consecutive lines that start with '|')."""
    lines = path.read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("|"))
    end = next((i for i in range(start, len(lines)) if not lines[i].startswith("|")), len(lines))
    return "\n".join(lines[start:end])


def replace_table(text: str, header: str, table: str, occurrence: int = 0) -> str:
    """text with the markdown table that starts with `header` (the first, or the given
    occurrence) replaced by `table`."""
    start = -1
    for _ in range(occurrence + 1):
        start = text.index(header, start + 1)
    end = text.find("\n\n", start)
    return text[:start] + table + text[end if end >= 0 else len(text):]


def readme_summary(text: str, results: Path) -> str:
    sys.path.insert(0, str(ROOT / "scripts"))
    from summary_tables import SUITES, suite_table

    start = text.index("**pile** (")
    end = text.index("Where the targets stand")
    tables = "\n\n".join(suite_table(results, s) for s in SUITES)
    return text[:start] + tables + "\n\n" + text[end:]


def main(argv: list[str]) -> None:
    results = Path(argv[0]) if argv else ROOT / "results"
    readme = ROOT / "README.md"
    readme.write_text(readme_summary(readme.read_text(), results))
    doc = ROOT / "docs" / "results.md"
    text = results_sections(doc.read_text(), results)
    text = replace_table(text, PHYSICS_HEADER, markdown_table(results / "physics" / "table.md"))
    for i, suite in enumerate(("pile", "packed")):
        text = replace_table(text, SWEEP_HEADER,
                             markdown_table(results / f"sweep-{suite}" / "sweep.md"), i)
    doc.write_text(text)
    doc = ROOT / "docs" / "objects.md"
    text = replace_table(doc.read_text(), OBJECTS_HEADER, objects_summary(results))
    if "vpg-objects" in _rows(results, "shapes")[1]:
        text = replace_table(text, OBJECTS_HEADER, objects_summary(results, RETRAINED_ROWS), 1)
    doc.write_text(replace_table(text, CASES_HEADER, case_pushes(results)))
    doc = ROOT / "docs" / "robots.md"
    doc.write_text(replace_table(doc.read_text(), CAMERA_HEADER, camera_rows(results)))


if __name__ == "__main__":
    main(sys.argv[1:])
