"""The jaw check: a grasp with a neighbour across the jaw slips, and is not clear; a failed yaw
is not retried anywhere on the same block."""

import numpy as np

from pushgrasp.agents import make_action, make_policy
from pushgrasp.agents.clearance import is_clear
from pushgrasp.agents.jaw import anything_in_jaw, jaw_heights, neighbour_in_jaw
from pushgrasp.config import SimConfig, replace
from pushgrasp.env import ClutterEnv

HIGH = SimConfig(block_friction=1.5, gripper=replace(SimConfig().gripper, finger_friction=1.5))
LONG = [0.05, 0.015, 0.017]
"""A 10 × 3 × 3.4 cm block (the long blocks of packed rows), yaw 0: its narrow faces face ±y."""
ACROSS = np.pi / 2
"""Closing along world y, across LONG's narrow faces."""


def _scene(boxes, sim=HIGH):
    scene = {"half_sizes": [h for h, _ in boxes],
             "poses": [[x, y, h[2], 1, 0, 0, 0] for h, (x, y) in boxes]}
    env = ClutterEnv(num_objects=len(boxes), sim=sim)
    obs, info = env.reset(seed=0, options={"scene": scene})
    return env, obs["heightmap"], info["blocks"]


def _flush_pair():
    """LONG with a lower, longer, 1 cm wide block flush (0.5 mm gap) along its side: both fit
    the opening together, the far finger comes down on the table beyond them, and the neighbour
    spans the jaw wherever on LONG the grasp is."""
    return [(LONG, (0.0, 0.0)), ([0.07, 0.005, 0.013], (0.0, 0.0205))]


def test_a_flush_neighbour_in_the_jaw_is_seen_and_the_grasp_slips_even_at_high_friction():
    env, hm, truth = _scene(_flush_pair())
    p = truth["pixel"][0]
    assert is_clear(hm, p, ACROSS, HIGH)  # the fingers alone do not see the neighbour
    assert neighbour_in_jaw(hm, p, ACROSS, HIGH)
    *_, info = env.step(make_action(0, p, ACROSS))
    assert not info["grasp_success"]


def test_the_same_block_alone_is_clear_in_the_jaw_and_lifts():
    env, hm, truth = _scene([(LONG, (0.0, 0.0))])
    p = truth["pixel"][0]
    assert not neighbour_in_jaw(hm, p, ACROSS, HIGH)
    *_, info = env.step(make_action(0, p, ACROSS))
    assert info["grasp_success"]


def test_a_neighbour_beyond_a_gap_counts_across_the_jaw_and_a_corner_in_part_of_it_does_not():
    beyond = [(LONG, (0.0, 0.0)), ([0.02, 0.005, 0.012], (0.0, 0.025))]
    _, hm, truth = _scene(beyond)
    assert neighbour_in_jaw(hm, truth["pixel"][0], ACROSS, HIGH)
    corner = [(LONG, (0.0, 0.0)), ([0.02, 0.005, 0.012], (0.03, 0.025))]  # only its end pokes in
    _, hm, truth = _scene(corner)
    assert not neighbour_in_jaw(hm, truth["pixel"][0], ACROSS, HIGH)


def test_a_tilted_top_is_one_surface():
    cfg = SimConfig()
    hm = np.zeros((100, 100), np.float32)
    r, c = np.mgrid[40:60, 44:56]
    hm[40:60, 44:56] = 0.03 + np.tan(np.radians(30)) * (c - 50) * cfg.pixel_size
    assert not neighbour_in_jaw(hm, (50, 50), 0.0, cfg)  # closing along the slope (world x)
    h = jaw_heights(hm, (50, 50), 0.0, cfg)
    assert h[h.shape[0] // 2, h.shape[1] // 2] == hm[50, 50]


def test_the_crowded_grasp_is_not_clear_and_the_full_system_does_better_than_make_it():
    env, hm, truth = _scene(_flush_pair())
    off = make_policy("grasp", sim=HIGH, jaw_check=False).decide(hm)
    assert off.clear and off.aligned and neighbour_in_jaw(hm, off.pixel, off.theta, HIGH)
    d = make_policy("grasp", sim=HIGH).decide(hm)
    assert d.clear is False and not d.aligned  # no aligned grasp on LONG is free of the neighbour
    full = make_policy("full", sim=HIGH)
    full.reset(0)
    action = full.act({"heightmap": hm}, {})
    chosen = full.last_decision
    if chosen["choice"] == "grasp":  # the thin block's end, beyond LONG: nothing in the jaw
        assert not neighbour_in_jaw(hm, chosen["pixel"], chosen["theta"], HIGH)
        *_, info = env.step(action)
        assert info["grasp_success"]
    else:
        assert int(np.ravel(action["primitive"])[0]) == 1


def test_a_failed_yaw_is_not_retried_anywhere_on_the_same_long_block():
    _, hm, truth = _scene([(LONG, (0.0, 0.0))])
    agent = make_policy("grasp", sim=HIGH)
    far_end = truth["pixel"][0] + np.array([0, 8])  # 4 cm along the block: beyond RETRY_PX
    agent.remember_failure(far_end, ACROSS)
    d = agent.decide(hm)
    assert d.clear is False  # its only pair of faces that fits the opening failed
    radius_only = make_policy("grasp", sim=HIGH)
    radius_only.failed.remember(far_end, ACROSS)
    radius_only._on_surface = lambda *a: False
    assert radius_only.decide(hm).clear  # a memory by radius alone would close there again


def test_the_jaw_flag_reaches_the_grasp_agent_and_is_refused_by_vpg():
    import subprocess
    import sys

    from pushgrasp.cli.common import _policy_kwargs

    class Args:
        jaw_check = False

    assert _policy_kwargs(Args())["jaw_check"] is False
    result = subprocess.run([sys.executable, "-m", "pushgrasp.cli", "evaluate", "--policy", "vpg",
                             "--no-jaw-check", "--episodes", "1", "--workers", "1"],
                            capture_output=True, text=True)
    assert result.returncode == 2 and "jaw_check" in result.stderr, result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_a_corner_poking_into_the_jaw_moves_the_grasp_along_the_block_to_where_none_does():
    """A 6 cm block with a thin one 6 mm beside its left half: a grasp on that half has the
    thin block's corner in the jaw (which failed 6 of 11 times on validation packed scenes at
    μ = 1.5); with clean_jaw (off by default) the agent closes on the right half instead, and
    lifts the block."""
    scene = [([0.03, 0.015, 0.017], (0.0, 0.0)), ([0.02, 0.005, 0.012], (-0.03, 0.026))]
    env, hm, truth = _scene(scene)
    before = make_policy("grasp", sim=HIGH, clean_jaw=False).decide(hm)
    assert before.clear and anything_in_jaw(hm, before.pixel, before.theta, HIGH)
    assert not neighbour_in_jaw(hm, before.pixel, before.theta, HIGH)
    d = make_policy("grasp", sim=HIGH, clean_jaw=True).decide(hm)
    assert d.clear and d.aligned and not anything_in_jaw(hm, d.pixel, d.theta, HIGH)
    assert d.pixel[1] > truth["pixel"][0][1]  # the right half, away from the thin block
    *_, info = env.step(make_action(0, d.pixel, d.theta))
    assert info["grasp_success"]
