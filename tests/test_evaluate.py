import json

import numpy as np
import pytest

from pushgrasp.eval.evaluate import EpisodeRecord, evaluate, summarize


def rec(seed, objects, grasps, successes, pushes, cleared):
    return EpisodeRecord(seed=seed, objects=objects, grasps=grasps, successes=successes,
                         pushes=pushes, actions=grasps + pushes, picked=successes,
                         cleared=cleared, lost=0, end_reason="cleared" if cleared else "failures")


def test_metrics_match_hand_count_including_zero_grasp_episode():
    records = [
        rec(0, 2, 4, 2, 0, True),    # GS 0.5, AE 0.5, VPG AE 2/4
        rec(1, 2, 2, 2, 2, True),    # GS 1.0, AE 0.5, VPG AE 2/4
        rec(2, 3, 0, 0, 5, False),   # no grasp: out of the GS mean; AE 0
    ]
    s = summarize(records, "hand")
    assert s["completion"] == pytest.approx(2 / 3)
    assert s["grasp_success"] == pytest.approx(0.75)
    assert s["action_efficiency"] == pytest.approx((0.5 + 0.5 + 0.0) / 3)
    assert s["vpg_grasp_success"] == pytest.approx(0.75)
    assert s["vpg_action_efficiency"] == pytest.approx(0.5)
    assert s["mean_pushes"] == pytest.approx(7 / 3)
    ae = np.array([0.5, 0.5, 0.0])
    assert s["action_efficiency_ci95"] == pytest.approx(1.96 * ae.std(ddof=1) / np.sqrt(3))
    keys = {"seed", "grasps", "successes", "pushes", "actions", "cleared", "lost", "end_reason"}
    assert keys <= set(s["per_episode"][0]) and json.dumps(s)


def test_results_identical_for_one_and_two_workers():
    seeds = [1_000_000, 1_000_001]
    one = evaluate("oracle", seeds, workers=1, env_kwargs={"num_objects": 2}, progress=False)
    two = evaluate("oracle", seeds, workers=2, env_kwargs={"num_objects": 2}, progress=False)
    strip = lambda r: {k: v for k, v in r.__dict__.items() if k not in ("seconds", "decision_ms")}
    assert [strip(r) for r in one] == [strip(r) for r in two]


def test_paper_completion_counts_a_table_emptied_by_losing_a_block():
    lost_one = EpisodeRecord(seed=1, objects=3, grasps=2, successes=2, pushes=1, actions=3,
                             picked=2, cleared=False, lost=1, end_reason="emptied")
    gave_up = rec(2, 3, 10, 0, 0, False)
    s = summarize([rec(0, 2, 2, 2, 0, True), lost_one, gave_up])
    assert s["completion"] == pytest.approx(1 / 3)
    assert s["completion_paper"] == pytest.approx(2 / 3)


class _PushRight:
    """Pushes from 3 cm left of a lone block towards +x, then grasps where it was."""

    def reset(self, seed):
        self.steps = 0

    def act(self, obs, info):
        self.steps += 1
        primitive = 1 if self.steps == 1 else 0
        return {"primitive": primitive, "pixel": np.array([49.0, 86.0], np.float32),
                "angle": np.array([0.0], np.float32)}


def test_a_block_pushed_off_the_table_is_charged_to_the_push():
    from pushgrasp.env import ClutterEnv
    from pushgrasp.eval.evaluate import run_episode

    env = ClutterEnv(num_objects=1)
    scene = {"half_sizes": [[0.015, 0.015, 0.015]], "poses": [[0.21, 0.0, 0.015, 1, 0, 0, 0]]}
    r = run_episode(env, _PushRight(), seed=0, options={"scene": scene})
    assert (r.lost, r.lost_by_push, r.lost_by_grasp) == (1, 1, 0)
    assert r.end_reason == "emptied" and not r.cleared and r.table_emptied
    s = summarize([r])
    assert s["completion"] == 0.0 and s["completion_paper"] == 1.0 and s["lost_by_push"] == 1
