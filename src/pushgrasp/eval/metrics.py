"""The paper's metrics, in one place: per episode (an :class:`EpisodeRecord`) and over episodes
(:func:`summarize`). Evaluation, the table and the trainers all use these.

Per episode: grasps G, successful grasps S, pushes P, actions A = G + P, objects N (blocks on
the table after the drop), blocks picked (normally S) and blocks lost off the workspace.

* grasp success = S / G (undefined, None, when G = 0: such episodes are left out of its mean);
* action efficiency = S / A (paper §3.2; undefined when A = 0);
* cleared = every one of the N blocks was taken away by a grasp.

The aggregates are described in :mod:`pushgrasp.eval.evaluate`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np


def grasp_success(successes: int, grasps: int) -> float | None:
    """S / G of one episode; None when it had no grasp."""
    return successes / grasps if grasps else None


def action_efficiency(successes: int, actions: int) -> float | None:
    """S / A of one episode; None when it had no action."""
    return successes / actions if actions else None


FAILED = "failed"
"""end_reason of an episode that produced no result (see the module docstring)."""
CLEARED, EMPTIED = "cleared", "emptied"
"""end_reasons of an episode that left the table empty: all blocks grasped, or some lost."""


@dataclass
class EpisodeRecord:
    seed: int
    objects: int
    grasps: int
    successes: int
    pushes: int
    actions: int
    picked: int
    cleared: bool
    lost: int
    end_reason: str
    sim_error: str | None = None
    seconds: float = 0.0
    decision_ms: float = 0.0
    """Mean time the policy took to choose one action."""
    error: str | None = None
    """Why a failed episode (end_reason "failed") has no result: its worker died or it raised."""
    lost_by_grasp: int = 0
    """Blocks that left the workspace during a grasp (a neighbour squeezed out or knocked off)."""
    lost_by_push: int = 0
    """Blocks that left the workspace during a push."""
    family: str | None = None
    """The scene family the env drew this episode from (info["family"])."""
    physics: dict | None = None
    """The episode's contact physics (info["physics"]: frictions, density, finger force)."""

    @property
    def table_emptied(self) -> bool:
        """Every block left the table, grasped or lost: the paper's notion of a complete episode."""
        return self.end_reason in (CLEARED, EMPTIED)

    @classmethod
    def failed(cls, seed: int, error: str) -> EpisodeRecord:
        return cls(seed=seed, objects=0, grasps=0, successes=0, pushes=0, actions=0, picked=0,
                   cleared=False, lost=0, end_reason=FAILED, error=error)

    @property
    def grasp_success(self) -> float | None:
        return grasp_success(self.successes, self.grasps)

    @property
    def action_efficiency(self) -> float | None:
        return action_efficiency(self.successes, self.actions)



def mean_ci(values) -> tuple[float, float]:
    """Mean and half-width of its 95% confidence interval (0 for fewer than two values)."""
    v = np.asarray([x for x in values if x is not None], dtype=np.float64)
    if len(v) == 0:
        return float("nan"), float("nan")
    half = 1.96 * v.std(ddof=1) / math.sqrt(len(v)) if len(v) > 1 else 0.0
    return float(v.mean()), float(half)


def summarize(records: list[EpisodeRecord], policy: str = "") -> dict:
    """Aggregate metrics (see module docstring) plus the per-episode records."""
    everything = list(records)
    failed = [r for r in everything if r.end_reason == FAILED]
    records = [r for r in everything if r.end_reason != FAILED]
    gs, gs_ci = mean_ci([r.grasp_success for r in records])
    ae, ae_ci = mean_ci([r.action_efficiency for r in records])
    done = [r for r in records if r.cleared]
    vpg_gs, _ = mean_ci([r.grasp_success for r in done])
    vpg_ae, _ = mean_ci([r.objects / r.actions for r in done if r.actions])
    n = len(records)
    return {
        "policy": policy,
        "episodes": n,
        "completion": sum(r.cleared for r in records) / n if n else float("nan"),
        "completion_paper": sum(r.table_emptied for r in records) / n if n else float("nan"),
        "grasp_success": gs, "grasp_success_ci95": gs_ci,
        "action_efficiency": ae, "action_efficiency_ci95": ae_ci,
        "vpg_grasp_success": vpg_gs, "vpg_action_efficiency": vpg_ae,
        "mean_actions": float(np.mean([r.actions for r in records])) if n else float("nan"),
        "mean_pushes": float(np.mean([r.pushes for r in records])) if n else float("nan"),
        "mean_lost": float(np.mean([r.lost for r in records])) if n else float("nan"),
        "lost_by_grasp": sum(r.lost_by_grasp for r in records),
        "lost_by_push": sum(r.lost_by_push for r in records),
        "sim_errors": sum(r.sim_error is not None for r in records),
        "decision_ms": float(np.mean([r.decision_ms for r in records])) if n else float("nan"),
        "failed_episodes": len(failed),
        "failed": [{"seed": r.seed, "error": r.error} for r in failed],
        "per_episode": [asdict(r) for r in everything],
    }
