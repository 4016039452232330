"""Issue 17's targets, measured: read from the saved Table 1 rows and the physics robustness cells.

    python scripts/targets.py          # after scripts/reproduce.sh (or the commands it runs)

Default physics: Table 1 (results/table-SUITE/rows). μ = 0.5, μ = 1.5: the robustness cells
(results/physics). Paired differences are `eval.table.paired_difference` of the per-episode
values over the seeds both rows ran.
"""

from __future__ import annotations

import json
from pathlib import Path

from pushgrasp.eval.table import paired_difference

RESULTS = Path(__file__).resolve().parents[1] / "results"


def row(suite: str, key: str) -> dict:
    return json.loads((RESULTS / f"table-{suite}" / "rows" / f"{key}.json").read_text())["row"]


def cell(policy: str, suite: str, setting: str) -> dict | None:
    path = RESULTS / "physics" / f"{policy}-{suite}-{setting}.json"
    return json.loads(path.read_text()) if path.exists() else None


def pct(x) -> str:
    return f"{100 * x:.1f}%"


def diff(suite: str, metric: str = "action_efficiency", ref: str = "grasp") -> str:
    return _interval(paired_difference(row(suite, "full-0.7"), row(suite, ref), metric))


def cell_diff(suite: str, setting: str, ref: str) -> str:
    """The full system's paired AE difference from ref in one physics cell."""
    f, r = cell("full", suite, setting), cell(ref, suite, setting)
    return "–" if f is None or r is None else _interval(
        paired_difference(f, r, "action_efficiency"))


def _interval(d) -> str:
    return "–" if d is None else f"{100 * d[0]:+.1f} [{100 * d[1]:+.1f}, {100 * d[2]:+.1f}]"


def summary(r: dict) -> str:
    return (f"completion {pct(r['completion'])}, GS {pct(r['grasp_success'])}, "
            f"AE {pct(r['action_efficiency'])}, lost {r['mean_lost']:.2f}/ep")


def main() -> None:
    print("| target | measured |\n|---|---|")
    for suite in ("pile", "dense"):
        g, f = cell("grasp", suite, "mu0.5"), cell("full", suite, "mu0.5")
        if g and f:
            print(f"| μ 0.5, {suite}: grasp agent GS ≥ 95%; full GS ≥ 95%, AE ≥ 90% | grasp "
                  f"{pct(g['grasp_success'])}; full {pct(f['grasp_success'])} / "
                  f"{pct(f['action_efficiency'])} |")
    for suite in ("packed", "tight"):
        print(f"| {suite}, default: completion ≥ 95%, GS ≥ 90%, AE ≥ 60% | "
              f"{summary(row(suite, 'full-0.7'))} |")
        f = cell("full", suite, "mu0.5")
        if f:
            print(f"| {suite}, μ 0.5: the same | {summary(f)} |")
            print(f"| {suite}, μ 0.5: full AE − grasp agent AE ≥ +15; full AE ≥ VPG and VPG "
                  f"grasp-only | {cell_diff(suite, 'mu0.5', 'grasp')}; vs VPG "
                  f"{cell_diff(suite, 'mu0.5', 'vpg')}, vs VPG grasp-only "
                  f"{cell_diff(suite, 'mu0.5', 'vpg-grasp-only')} |")
        print(f"| {suite}: full AE − grasp agent AE ≥ +15, interval excluding 0 | "
              f"{diff(suite)} |")
        print(f"| {suite}: full AE ≥ VPG and VPG grasp-only | full "
              f"{pct(row(suite, 'full-0.7')['action_efficiency'])}; "
              f"vs VPG {diff(suite, ref='vpg')}, vs VPG grasp-only "
              f"{diff(suite, ref='vpg-grasp-only')} |")
    for suite in ("pile", "dense"):
        print(f"| {suite}, default: full AE ≥ grasp agent AE − 1 | {diff(suite)} |")
    for suite in ("pile", "dense", "packed", "tight"):
        f = cell("full", suite, "mu1.5")
        if f:
            print(f"| {suite}, μ 1.5: full GS ≥ the μ 1.5 Table 1's − 1 | "
                  f"{pct(f['grasp_success'])} |")
    lost = {s: row(s, "full-0.7")["mean_lost"] for s in
            ("pile", "dense", "packed", "tight", "challenging")}
    print("| lost ≤ 0.05 / episode, default | "
          + ", ".join(f"{s} {v:.2f}" for s, v in lost.items()) + " |")


if __name__ == "__main__":
    main()
