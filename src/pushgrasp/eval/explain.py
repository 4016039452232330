"""Record an episode of the full system with everything needed to explain each decision
(the pictures of Fig. 4 and the demo), and the τ sweep."""

from __future__ import annotations

import numpy as np
import torch

from pushgrasp.models.grasp import normalize_heights


def position_map(policy, heightmap: np.ndarray) -> np.ndarray:
    """sigmoid of the position branch's per-pixel scores for a grasp or full-system policy."""
    grasp = getattr(policy, "grasp", policy)
    nets = getattr(grasp, "nets", None)
    if nets is None:
        return np.zeros_like(heightmap)
    with torch.inference_mode():
        scores = nets.position(normalize_heights(heightmap)[None, None])[0]
    return torch.sigmoid(scores).numpy()


def record_episode(env, policy, seed: int, steps=None, options: dict | None = None
                   ) -> tuple[list[dict], dict]:
    """Play one episode; return rows (for viz.decision_figure) of the chosen steps (all if None,
    1-based) and the final info. options go to env.reset (e.g. {"scene": ...})."""
    from pushgrasp.episode import run_episode

    rows, seen, last = [], {}, {}

    def before(obs, info):
        seen.update(color=env.color_view(), heightmap=obs["heightmap"])

    def after(obs, action, info):
        seen["step"] = seen.get("step", 0) + 1
        last["info"] = info
        if steps is None or seen["step"] in steps:
            decision = getattr(policy, "last_decision", None) or {}
            hm = seen["heightmap"]
            grasp = int(action["primitive"]) == 0
            rows.append({"step": seen["step"], "color": seen["color"], "heightmap": hm,
                         "position_map": position_map(policy, hm), "action": action,
                         "q": decision.get("q"), "tau": decision.get("tau"),
                         "outcome": ("grasp ✓" if info["grasp_success"] else "grasp ✗")
                         if grasp else "push"})

    record = run_episode(env, policy, seed, on_step=after, options=options, before_step=before)
    return rows, last.get("info") or {"successes": record.successes, "grasps": record.grasps,
                                      "pushes": record.pushes}


def sweep(thresholds, episodes: int, workers=None, seed_start=None, policy_kwargs=None,
          progress: bool = True, executor=None, jobs=None) -> list[dict]:
    """Evaluate the full system at each τ on the same episodes: `jobs` (evaluate.Jobs), else
    `episodes` test seeds from seed_start on the default scenes; one summary per τ."""
    from pushgrasp.eval import evaluate as ev

    if jobs is None:
        start = ev.TEST_SEED_START if seed_start is None else seed_start
        jobs = ev.evaluation_jobs(episodes, start)
    rows = []
    for tau in thresholds:
        kw = {**(policy_kwargs or {}), "threshold": float(tau)}
        recs = jobs.run("full", workers=workers, policy_kwargs=kw, progress=progress,
                        executor=executor)
        s = jobs.summarize(recs, f"full τ={tau:g}")
        s["threshold"] = float(tau)
        rows.append(s)
    return rows
