"""Face alignment: a grasp is turned onto the side faces of the block it closes on."""

import numpy as np

from pushgrasp.agents import make_action, make_policy
from pushgrasp.agents.antipodal import face_angles
from pushgrasp.agents.face_align import (
    aligned_yaws,
    face_directions,
    is_face_aligned,
    near_limit,
    near_limit_faces,
)
from pushgrasp.config import SimConfig, replace
from pushgrasp.env import ClutterEnv

CFG = SimConfig()
LOW = SimConfig(block_friction=0.5, gripper=replace(CFG.gripper, finger_friction=0.5))


def _box(half, x, y, yaw):
    return [half, [x, y, half[2], np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)]]


def _heightmap(boxes, sim=CFG):
    scene = {"half_sizes": [b[0] for b in boxes], "poses": [b[1] for b in boxes]}
    env = ClutterEnv(num_objects=len(boxes), sim=sim)
    obs, info = env.reset(seed=0, options={"scene": scene})
    return env, obs["heightmap"], info["blocks"]


def _off_faces_deg(rot, yaw) -> float:
    return float(np.degrees(face_angles(rot[None], np.array([yaw]))[0, 0]))


def test_the_faces_of_a_lone_block_are_found_at_any_yaw():
    for yaw in (0.0, 0.3, 0.5, 0.8, 1.2):
        _, hm, truth = _heightmap([_box([0.02, 0.015, 0.015], 0.0, 0.0, yaw)])
        (a, wa), (b, wb) = face_directions(hm, truth["pixel"][0], CFG)
        assert _off_faces_deg(truth["rot"][0], a) < 4, yaw
        widths = {round(wa, 3), round(wb, 3)}
        # 4 × 3 cm, to the pixel (5 mm)
        assert sorted(widths)[0] == np.clip(sorted(widths)[0], 0.025, 0.035)
        assert sorted(widths)[-1] == np.clip(sorted(widths)[-1], 0.035, 0.045)


def test_a_diagonal_proposal_is_turned_and_an_aligned_one_kept():
    _, hm, truth = _heightmap([_box([0.0225] * 3, 0.0, 0.0, 0.5)])
    p = truth["pixel"][0]
    dirs = face_directions(hm, p, CFG)
    turned = aligned_yaws(dirs, 0.5 + np.pi / 4, CFG)
    assert _off_faces_deg(truth["rot"][0], turned[0]) < 4
    assert aligned_yaws(dirs, 0.55, CFG)[0] == 0.55  # 3° off a face: left as proposed


def test_touching_blocks_that_make_no_rectangle_give_no_direction():
    el = [_box([0.025, 0.01, 0.015], 0.0, 0.0, 0.0), _box([0.01, 0.025, 0.015], 0.035, 0.015, 0.0)]
    _, hm, truth = _heightmap(el)
    assert face_directions(hm, truth["pixel"][0], CFG) is None
    assert aligned_yaws(None, 0.7, CFG) == [0.7]


def test_a_grasp_45_degrees_off_a_cube_slips_at_low_friction_and_the_turned_one_lifts():
    cube = [_box([0.0225] * 3, 0.0, 0.0, 0.5)]
    env, hm, truth = _heightmap(cube, LOW)
    diagonal = 0.5 + np.pi / 4
    *_, info = env.step(make_action(0, truth["pixel"][0], diagonal))
    assert not info["grasp_success"]
    env, hm, truth = _heightmap(cube, LOW)
    yaw = aligned_yaws(face_directions(hm, truth["pixel"][0], LOW), diagonal, LOW)[0]
    *_, info = env.step(make_action(0, truth["pixel"][0], yaw))
    assert info["grasp_success"]


def test_the_shipped_grasp_agent_closes_across_the_faces_of_lone_cubes():
    for yaw in (0.2, 0.5, 0.8):
        _, hm, truth = _heightmap([_box([0.022] * 3, 0.0, 0.0, yaw)], LOW)
        agent = make_policy("grasp", sim=LOW)
        d = agent.decide(hm)
        assert _off_faces_deg(truth["rot"][0], d.theta) <= 10, yaw


def test_the_align_flag_reaches_the_policy_and_is_refused_where_it_means_nothing():
    import subprocess
    import sys

    for policy, flag in (("vpg", "--no-align"), ("grasp", "--no-trust-aligned")):
        result = subprocess.run([sys.executable, "-m", "pushgrasp.cli", "evaluate", "--policy",
                                 policy, flag, "--episodes", "1", "--workers", "1"],
                                capture_output=True, text=True)
        assert result.returncode == 2 and flag.removeprefix("--no-").replace("-", "_") in \
            result.stderr, result.stderr
        assert len(result.stderr.strip().splitlines()) == 1


def test_the_gate_trusts_a_clear_face_aligned_grasp_whatever_q_and_nothing_else():
    import dataclasses

    from pushgrasp.agents.system import passes_gate

    _, hm, truth = _heightmap([_box([0.022] * 3, 0.0, 0.0, 0.5)])
    d = make_policy("grasp").decide(hm)
    assert d.aligned is True and d.clear is True  # a lone cube: its faces are found and clear
    low = dataclasses.replace(d, q=0.1)
    assert passes_gate(low, 0.7, trust_aligned=True)
    assert not passes_gate(low, 0.7)  # the paper's gate: Q alone
    assert not passes_gate(dataclasses.replace(low, aligned=False), 0.7, trust_aligned=True)
    assert not passes_gate(dataclasses.replace(d, clear=False), 0.7, trust_aligned=True)
    assert make_policy("grasp", align=False).decide(hm).aligned is None


def test_after_a_failed_grasp_the_agent_closes_across_the_blocks_other_faces():
    _, hm, truth = _heightmap([_box([0.022] * 3, 0.0, 0.0, 0.5)], LOW)
    agent = make_policy("grasp", sim=LOW)
    first = agent.decide(hm)
    agent.remember_failure(first.pixel, first.theta)
    again = agent.decide(hm)
    turn = abs(float(np.mod(again.theta - first.theta + np.pi / 2, np.pi) - np.pi / 2))
    assert np.degrees(turn) > 60  # the other pair of faces, not the failed yaw nudged
    assert _off_faces_deg(truth["rot"][0], again.theta) <= 10
    agent.remember_failure(again.pixel, again.theta)
    assert agent.decide(hm).clear is False  # both pairs failed: nothing aligned left to try
    agent.forget_failures()
    assert agent.decide(hm).theta == first.theta


def test_the_failure_memory_keeps_yaws_only_near_their_failure():
    from pushgrasp.agents.memory import FailureMemory

    m = FailureMemory()
    m.remember((10, 10), 0.3)
    m.remember((30, 30))  # a push: no yaw
    assert m.yaws_near((14, 12), 6) == [0.3] and m.yaws_near((20, 10), 6) == []
    assert m.yaws_near((30, 30), 6) == [] and list(m) == [(10, 10), (30, 30)]
    turn = np.radians(30)
    assert m.failed_near((12, 12), 0.3 + np.pi - 0.2, 6, turn)  # the same axis, half a turn on
    assert not m.failed_near((12, 12), 0.3 + np.pi / 2, 6, turn)  # the other pair of faces


def test_a_failure_is_forgotten_only_where_the_scene_around_it_changed():
    from pushgrasp.agents.memory import FailureMemory

    hm = np.zeros((100, 100), np.float32)
    hm[20:28, 20:28] = hm[70:78, 70:78] = 0.03
    m = FailureMemory()
    m.remember((24, 24), 0.3, hm)
    m.remember((74, 74), 0.1, hm)
    m.remember((50, 50), 0.2)  # remembered without a view: any change forgets it
    after = hm.copy()
    after[70:78, 70:78] = 0.0  # the block at (74, 74) was picked
    m.forget_changed(after, 9, 10)
    assert list(m) == [(24, 24)] and m.yaws == [0.3]
    nudged = after.copy()
    nudged[20:28, 28:31] = 0.03  # 24 pixels of it moved, 4 pixels from the failure
    m.forget_changed(nudged, 9, 10)
    assert list(m) == []


def test_a_success_elsewhere_keeps_the_grasp_agents_failure_but_exploring_forgets_it():
    agent = make_policy("grasp")
    hm = np.zeros((100, 100), np.float32)
    hm[20:28, 20:28] = hm[70:78, 70:78] = 0.03
    picked = hm.copy()
    picked[70:78, 70:78] = 0.0
    for view, kept in ((picked, [(24, 24)]), (None, [])):
        agent.reset(0)
        agent.last_decision = {"pixel": (24, 24), "theta": 0.3}
        agent.observe({"primitive": 0, "grasp_success": False}, hm)
        agent.last_decision = {"pixel": (74, 74), "theta": 0.0}
        agent.observe({"primitive": 0, "grasp_success": True}, view)
        assert list(agent.failed) == kept


def _rectangle_map(yaw, half=(0.022, 0.016), height=0.03):
    """A synthetic heightmap of one level block top at the map centre, turned by yaw."""
    from pushgrasp.geometry import pixel_to_world

    rows, cols = np.mgrid[0:100, 0:100]
    xy = pixel_to_world(np.stack([rows.ravel(), cols.ravel()], axis=1), CFG)
    u = xy @ np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
    inside = (np.abs(u[:, 0]) <= half[0]) & (np.abs(u[:, 1]) <= half[1])
    return np.where(inside, height, 0.0).reshape(100, 100).astype(np.float32)


def test_a_partly_covered_top_still_turns_the_grasp_onto_its_faces_but_is_not_aligned():
    from pushgrasp.agents.face_align import partial_directions

    agent = make_policy("grasp")
    rows, cols = np.mgrid[0:100, 0:100]
    for yaw in (0.2, 0.5, 1.2):
        hm = _rectangle_map(yaw)
        hm[(rows < 50) & (cols < 50) & (rows >= 41) & (cols >= 41)] = 0.05  # across a corner
        lower = np.argwhere((hm > 0.02) & (hm < 0.04))
        p = lower[len(lower) // 2]
        assert face_directions(hm, p, CFG) is None  # not a whole rectangle any more
        (a, _), _ = partial_directions(hm, p, CFG)
        off = abs(float(np.mod(a - yaw + np.pi / 4, np.pi / 2) - np.pi / 4))
        assert np.degrees(off) < 6, (yaw, np.degrees(a))
        yaws = agent._yaws(hm, p, yaw + np.pi / 4)  # the actor's θ half-way between the faces
        assert all(np.degrees(abs(float(np.mod(y - yaw + np.pi / 4, np.pi / 2) - np.pi / 4))) < 6
                   for y in yaws), (yaw, np.degrees(yaws))
        assert not is_face_aligned(face_directions(hm, p, CFG), yaws[0], CFG)


NEAR = 0.03
"""Half side (m) of a 6 cm square slab (the largest of the shapes family): 2.5 mm a side in the
6.5 cm opening, half a pixel."""


def _slab(yaw, x=0.0013, y=0.0013):
    return [[NEAR, NEAR, 0.011], [x, y, 0.011, np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)]]


def test_only_a_width_that_fits_the_opening_but_not_its_margin_is_near_the_limit():
    cfg = CFG
    assert near_limit(((0.0, 0.062), (np.pi / 2, 0.062)), cfg)
    assert near_limit(((0.0, 0.064), (np.pi / 2, 0.08)), cfg)
    assert not near_limit(((0.0, 0.059), (np.pi / 2, 0.059)), cfg)  # fits with the margin
    assert not near_limit(((0.0, 0.045), (np.pi / 2, 0.059)), cfg)  # its narrow side is easy
    assert not near_limit(((0.0, 0.07), (np.pi / 2, 0.07)), cfg)  # wider than the opening
    assert not near_limit(None, cfg)
    # touching 4 cm cubes of one height read as one surface: a window onto it is no block
    step = 0.041
    grid = [_box([0.02] * 3, x, y, 0.0) for x in (-step, 0, step) for y in (-step, 0, step)]
    _, hm, _ = _heightmap(grid)
    assert all(near_limit_faces(hm, p, cfg) is None for p in np.argwhere(hm > 0.01)[::7])


def test_a_slab_nearly_as_wide_as_the_opening_is_closed_across_its_faces_at_its_middle():
    from pushgrasp.geometry import pixel_to_world

    for yaw in (0.3, 0.8, 1.2):
        env, hm, truth = _heightmap([_slab(yaw)], LOW)
        agent = make_policy("grasp", sim=LOW)
        d = agent.decide(hm)
        assert near_limit_faces(hm, d.pixel, LOW) is not None
        assert d.clear and _off_faces_deg(truth["rot"][0], d.theta) <= 4, yaw
        closing = np.array([np.cos(d.theta), np.sin(d.theta)])
        off_centre = (pixel_to_world(d.pixel, LOW) - [0.0013, 0.0013]) @ closing
        assert abs(off_centre) < 0.0025, yaw  # within the 3 mm the fingers have
        *_, info = env.step(make_action(0, d.pixel, d.theta))
        assert info["grasp_success"], yaw


def test_a_near_limit_yaw_that_failed_on_the_block_is_not_clear_again():
    _, hm, truth = _heightmap([_slab(0.8)], LOW)
    agent = make_policy("grasp", sim=LOW)
    first = agent.decide(hm)
    for turn in (0.0, np.pi / 2):
        agent.remember_failure(first.pixel, first.theta + turn)
    d = agent.decide(hm)
    assert d.clear is False  # the full system pushes: a push moves it to a new offset
    # a grasp made anyway (the grasp agent alone, a forced one) does not repeat a failed yaw
    turns = [abs(float(np.mod(d.theta - first.theta - t + np.pi / 2, np.pi) - np.pi / 2))
             for t in (0.0, np.pi / 2)]
    assert min(turns) > np.radians(30), np.degrees(turns)


def test_a_near_limit_grasp_does_not_count_as_clear_with_a_finger_on_a_neighbour():
    from pushgrasp.agents import clearance
    from pushgrasp.agents.face_align import WHOLE_WINDOW_PX, centred_on_surface, top_surface

    # a 4 cm tall block 1 mm beyond the slab's +x face (a neighbour of the slab's own height
    # would merge with its top into one surface, which is not near the limit)
    neighbour = [[0.02, 0.03, 0.02], [0.0013 + NEAR + 0.001 + 0.02, 0.0013, 0.02, 1, 0, 0, 0]]
    _, hm, truth = _heightmap([_slab(0.0), neighbour], LOW)
    p = truth["pixel"][0]
    top = np.zeros(hm.shape, dtype=bool)
    pts = top_surface(hm, p, WHOLE_WINDOW_PX)
    top[pts[:, 0], pts[:, 1]] = True
    assert near_limit_faces(hm, p, LOW) is not None and not top[tuple(truth["pixel"][1])]
    for yaw in (0.0, np.pi / 2):
        assert not clearance.is_clear(hm, centred_on_surface(pts, p, yaw), yaw, LOW)  # the margin
    towards = centred_on_surface(pts, p, 0.0)
    assert not clearance.is_clear(hm, towards, 0.0, LOW, ignore=top)  # a finger on the neighbour
    free = centred_on_surface(pts, p, np.pi / 2)
    assert clearance.is_clear(hm, free, np.pi / 2, LOW, ignore=top)


def test_the_gate_trusts_a_clear_grasp_across_a_square_near_limit_top_but_not_a_long_one():
    from pushgrasp.agents.system import passes_gate

    _, hm, _ = _heightmap([_slab(0.8)], LOW)  # a lone 6 cm slab: 2.5 mm a side
    d = make_policy("grasp", sim=LOW).decide(hm)
    assert d.clear and d.aligned is True and passes_gate(d, 1.0, trust_aligned=True)
    assert make_policy("grasp", sim=LOW, near_aligned=False).decide(hm).aligned is False
    # two 6 × 4 cm blocks of one height side by side read as one 6 × 8 cm top: a grasp
    # across its 6 cm would close on both, so Q decides
    pair = [[[NEAR, 0.02, 0.011], [0.0013, y, 0.011, 1, 0, 0, 0]] for y in (-0.0205, 0.0205)]
    _, hm, truth = _heightmap(pair, LOW)
    d = make_policy("grasp", sim=LOW).decide(hm)
    assert near_limit_faces(hm, d.pixel, LOW) is not None
    assert d.aligned is False
