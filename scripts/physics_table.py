"""Render results/physics/*.json (scripts/physics_robustness.sh) as the README's markdown table.

One row per policy and suite; per physical setting "GS / AE" in percent, and the blocks lost per
episode where any were lost. Usage: python scripts/physics_table.py results/physics
"""

import json
import sys
from pathlib import Path

from pushgrasp.config import GripperConfig

SETTINGS = [("mu0.5", "μ 0.5"), ("mu0.8", "μ 0.8"), ("mu1.0", "μ 1.0"), ("mu1.5", "μ 1.5"),
            ("mass0.5", "mass ×0.5"), ("mass2", "mass ×2"), ("close0.8", "fingers close 0.8 m/s")]
POLICIES = [("full", "Full system τ=0.7"), ("grasp", "Grasp agent"), ("vpg", "VPG"),
            ("vpg-grasp-only", "VPG grasp-only")]


def cell(path: Path) -> str:
    if not path.is_file():
        return "–"
    s = json.loads(path.read_text())
    text = f"{100 * s['grasp_success']:.1f} / {100 * s['action_efficiency']:.1f}"
    if s["mean_lost"]:
        text += f" ({s['mean_lost']:.2f} lost)"
    return text


def _default_closing_speed() -> float:
    """Top speed of one finger at the default force and damping (m/s)."""
    g = GripperConfig()
    return g.finger_force / g.finger_damping


def main(folder: str) -> None:
    root = Path(folder)
    order = ["pile", "dense", "packed", "tight"]
    suites = sorted({p.stem.rsplit("-", 2)[1] for p in root.glob("*.json")}, key=order.index)
    episodes = {json.loads(p.read_text())["episodes"] for p in root.glob("*.json")}
    print(f"Grasp success / action efficiency (%) on test seeds from 1 000 000, "
          f"{', '.join(map(str, sorted(episodes)))} episodes a cell; the physics is set for every "
          f"contact (μ), every block (mass) or both fingers (closing speed, from the default "
          f"{_default_closing_speed():.1f} m/s; damping 25 N·s/m), the rest at the defaults.\n")
    print("| suite | policy | " + " | ".join(label for _, label in SETTINGS) + " |")
    print("|---|---|" + "---|" * len(SETTINGS))
    for suite in suites:
        for key, label in POLICIES:
            cells = [cell(root / f"{key}-{suite}-{name}.json") for name, _ in SETTINGS]
            print(f"| {suite} | {label} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "results/physics")
