"""Finger clearance, the free-side oracle that uses it, and the contact-guarded push."""

import numpy as np
import pytest

from pushgrasp import scenes
from pushgrasp.agents import clearance
from pushgrasp.agents.grasp import DualBranchGraspPolicy, GraspDecision
from pushgrasp.agents.oracle import FreeSideOraclePolicy, OraclePolicy
from pushgrasp.config import SimConfig, replace
from pushgrasp.env import ClutterEnv
from pushgrasp.geometry import world_to_pixel_index
from pushgrasp.models import GraspNets
from pushgrasp.sim import primitives

CFG = SimConfig()


def box_map(boxes) -> np.ndarray:
    """Heightmap of axis-aligned boxes given as (x0, x1, y0, y1, height) in metres."""
    from pushgrasp.geometry import pixel_centres

    xy = pixel_centres(CFG)
    hm = np.zeros((100, 100), dtype=np.float32)
    for x0, x1, y0, y1, h in boxes:
        inside = (xy[..., 0] >= x0) & (xy[..., 0] <= x1) & (xy[..., 1] >= y0) & (xy[..., 1] <= y1)
        hm[inside] = np.maximum(hm[inside], h)
    return hm


def grid(n=3, side=0.04, gap=0.001):
    step = side + gap
    c = (np.arange(n) - (n - 1) / 2) * step
    return box_map([(x - side / 2, x + side / 2, y - side / 2, y + side / 2, side)
                    for x in c for y in c])


def test_finger_on_a_neighbour_is_not_clear_across_the_free_axis_is():
    # two 4 cm cubes side by side along x, 1 mm apart
    hm = box_map([(-0.0405, -0.0005, -0.02, 0.02, 0.04), (0.0005, 0.0405, -0.02, 0.02, 0.04)])
    px = world_to_pixel_index([-0.0205, 0.0], CFG)
    assert not clearance.is_clear(hm, px, 0.0, CFG)  # closing along x: a finger on the neighbour
    assert clearance.is_clear(hm, px, np.pi / 2, CFG)  # closing along y: both sides free
    maps = clearance.clear_maps(hm, CFG)
    assert maps.shape == (clearance.NUM_ANGLES, 100, 100)
    assert maps[clearance.angle_index(np.pi / 2), px[0], px[1]]
    assert not maps[clearance.angle_index(0.0), px[0], px[1]]


def test_touching_grid_centre_has_no_clear_grasp_corners_do():
    hm = grid()
    maps = clearance.clear_maps(hm, CFG)
    centre = world_to_pixel_index([0.0, 0.0], CFG)
    r, c = centre
    assert not maps[:, r - 3: r + 4, c - 3: c + 4].any()
    corner = world_to_pixel_index([0.055, 0.055], CFG)  # near the outer corner of a corner cube
    rr, cc = corner
    assert maps[:, rr - 2: rr + 3, cc - 2: cc + 3].any()


def test_maps_at_a_few_pixels_equal_the_whole_maps_bit_for_bit():
    hm = grid()
    hm[10:20, 70:90] = 0.025  # and a loose block
    rng = np.random.default_rng(0)
    rows, cols = rng.integers(-2, 102, 400), rng.integers(-2, 102, 400)
    on = (rows >= 0) & (rows < 100) & (cols >= 0) & (cols < 100)
    maps = clearance.clear_maps(hm, CFG)
    robust = clearance.robustness(maps) * maps
    at = clearance.clear_at(hm, rows, cols, CFG)
    assert np.array_equal(at[:, on], maps[:, rows[on], cols[on]]) and not at[:, ~on].any()
    assert at[:, on].any() and not at[:, on].all()
    assert np.array_equal(clearance.robustness_at(hm, rows[on], cols[on], CFG),
                          robust[:, rows[on], cols[on]])


def test_the_short_search_finds_the_grasp_the_whole_maps_find():
    from pushgrasp.agents import grasp as grasp_module

    policy = DualBranchGraspPolicy(nets=GraspNets(), clearance=True)
    rng = np.random.default_rng(1)
    for hm in (grid(), grid(4, 0.03, 0.0), box_map([(-0.06, 0.06, -0.06, 0.06, 0.03)])):
        scores = rng.normal(size=hm.shape).astype(np.float32)
        mask = policy.candidate_mask(hm)
        maps = clearance.clear_maps(hm, CFG)
        robust = clearance.robustness(maps) * maps
        has = mask & (robust.max(axis=0) >= grasp_module.MIN_ROBUSTNESS)
        best = np.unravel_index(int(np.argmax(np.where(has, scores, -np.inf))), hm.shape)
        pixel, robust_p = policy._best_clear(hm, scores, mask)
        assert tuple(pixel) == tuple(best)
        assert np.array_equal(robust_p, robust[:, best[0], best[1]])


def test_table_noise_below_the_occupied_height_does_not_block_a_small_block():
    # a 2 cm cube: its fingertips stop 4 mm above the table, so a table read 2-4 mm high
    # (depth noise, a tilted calibration) must still count as table
    hm = box_map([(-0.01, 0.01, -0.01, 0.01, 0.02)])
    px = world_to_pixel_index([0.0, 0.0], CFG)
    assert clearance.is_clear(hm, px, 0.0, CFG)
    noisy = hm + np.where(hm > 0, 0, np.random.default_rng(2).uniform(0.002, 0.0045, hm.shape))
    assert clearance.is_clear(noisy, px, 0.0, CFG)
    assert clearance.clear_maps(noisy, CFG)[clearance.angle_index(0.0), px[0], px[1]]
    raised = hm + np.where(hm > 0, 0, 0.008).astype(np.float32)  # a real 8 mm obstacle is one
    assert not clearance.is_clear(raised, px, 0.0, CFG)


def test_grasp_agent_replaces_a_blocked_proposal_and_reports_a_blocked_scene():
    policy = DualBranchGraspPolicy(nets=GraspNets(), clearance=True)
    d = policy.decide(grid())
    assert d.clear is True and clearance.is_clear(grid(), d.pixel, d.theta, CFG)
    # a 12 cm square slab is wider than the opening every way: only its corners can be taken
    slab = box_map([(-0.06, 0.06, -0.06, 0.06, 0.03)])
    d = policy.decide(slab)
    xy = CFG.pixel_size * (np.asarray(d.pixel)[::-1] - 49.5) * [1, -1]
    assert d.clear is True and np.all(np.abs(np.abs(xy) - 0.06) < 0.02)


def _decision(clear: bool) -> GraspDecision:
    return GraspDecision(pixel=np.array([50, 50]), theta=0.0, code=np.zeros(2), q=0.99,
                         patch=np.zeros((24, 24), np.float32), clear=clear, position_score=0.0,
                         position_prob=0.5)


class _BlockedGrasp:
    """A grasp agent stub whose every proposal is confident but has no clear grasp."""

    cfg, last_decision = CFG, None
    clear = False

    def reset(self, seed):
        pass

    def view_for_memory(self, heightmap, explore):
        return None

    def observe(self, info, heightmap=None):
        pass

    def forget_failures(self, heightmap=None):
        pass

    def remember_failure(self, pixel, theta=None, heightmap=None):
        pass

    def acted_on(self, d, keys=("pixel", "theta", "q")):
        self.last_decision = d.summary(keys)

    def decide(self, hm, explore=False, also_avoid=(), radius=None, reuse=False):
        return _decision(self.clear)


def test_gate_pushes_when_no_grasp_is_clear_whatever_q():
    from pushgrasp.agents.system import FullSystemPolicy
    from pushgrasp.models.push import PushNets

    grasp = _BlockedGrasp()
    system = FullSystemPolicy(grasp, PushNets().eval(), threshold=0.7)
    system.reset(0)
    hm = box_map([(-0.1, 0.1, -0.1, 0.1, 0.03)])
    assert system.act({"heightmap": hm}, {})["primitive"] == 1
    grasp.clear = True
    system.reset(1)
    assert system.act({"heightmap": hm}, {})["primitive"] == 0


def _first_grasp(policy, scene_name, mu=None):
    sc = scenes.load(scene_name)
    sim = SimConfig(num_objects=len(sc["blocks"]))
    if mu is not None:
        sim = replace(sim, block_friction=mu, gripper=replace(sim.gripper, finger_friction=mu))
    env = ClutterEnv(sim=sim)
    obs, info = env.reset(seed=0, options={"scene": scenes.scene_options(sc)})
    _, _, _, _, info = env.step(policy.act(obs, info))
    return info["grasp_success"]


def test_touching_grid_has_no_antipodal_grasp_and_its_corner_grasp_needs_high_friction():
    oracle = FreeSideOraclePolicy()
    assert _first_grasp(oracle, "grid_3x3", mu=1.5)  # across a corner cube's corners
    assert not oracle.found  # ... which the oracle says is no antipodal grasp
    assert not _first_grasp(FreeSideOraclePolicy(), "grid_3x3", mu=0.5)
    assert not _first_grasp(OraclePolicy(), "grid_3x3", mu=1.5)  # a finger on the neighbour


@pytest.fixture
def tall_block():
    from pushgrasp.sim.camera import HeightmapCamera
    from pushgrasp.sim.scene import BlockSet, Scene

    cfg = SimConfig(num_objects=1)
    scene = Scene(cfg)
    scene.reset(np.random.default_rng(0), blocks=BlockSet(np.array([[0.02, 0.02, 0.025]]),
                                                          np.ones((1, 3))),
                poses=np.array([[0.0, 0.0, 0.025, 1, 0, 0, 0]]))
    pos, rot, half, _ = scene.active_boxes()
    return scene, HeightmapCamera(cfg).heightmap(pos, rot, half)


def test_guarded_push_stops_when_a_fingertip_touches_down_early(tall_block):
    scene, hm = tall_block
    # one pixel beside the block's −x face: the pixel is bare table (push height 1 cm), but the
    # closed fingers (1 cm each side of the pixel along φ = 0) overlap the 5 cm tall block
    px = world_to_pixel_index([-0.0225, 0.0], scene.cfg)
    assert hm[px[0], px[1]] == 0.0
    out = primitives.push(scene, hm, px, 0.0)
    assert out.aborted
    assert out.displacement[0] < 0.005 and scene.active[0]


def test_unguarded_case_pushes_normally(tall_block):
    scene, hm = tall_block
    px = world_to_pixel_index([-0.045, 0.0], scene.cfg)  # clear of the block: a real push
    out = primitives.push(scene, hm, px, 0.0)
    assert not out.aborted and out.displacement[0] > 0.04


def test_exploring_through_the_check_makes_greedy_grasps_clear_and_random_ones_free():
    hm = grid()
    greedy = DualBranchGraspPolicy(nets=GraspNets(), epsilon=0.0, angle_noise=0.0,
                                   explore_clearance=True)
    d = greedy.decide(hm, explore=True)
    assert d.clear is True and clearance.is_clear(hm, d.pixel, d.theta, CFG)
    paper = DualBranchGraspPolicy(nets=GraspNets(), epsilon=0.0, angle_noise=0.0)
    assert paper.decide(hm, explore=True).clear is None  # explores as the paper's agent
    wild = DualBranchGraspPolicy(nets=GraspNets(), epsilon=1.0, explore_clearance=True)
    assert wild.decide(hm, explore=True).clear is None  # ε-random picks stay unchecked


def test_reused_scores_give_the_same_proposals_as_a_fresh_agent():
    """The best-response search reuses one heightmap's position scores and clearance maps; every
    proposal must equal the one a fresh agent makes from scratch."""
    import torch

    env = ClutterEnv(sim=SimConfig(num_objects=12, scene_family="packed"))
    obs, _ = env.reset(seed=3)
    hm = obs["heightmap"]
    torch.manual_seed(0)
    nets = GraspNets()
    searching = DualBranchGraspPolicy(nets=nets)
    offered = [tuple(int(x) for x in searching.decide(hm).pixel)]
    for _ in range(4):
        a = searching.decide(hm, also_avoid=offered, radius=4, reuse=True)
        b = DualBranchGraspPolicy(nets=nets).decide(hm, also_avoid=offered, radius=4)
        assert np.array_equal(a.pixel, b.pixel) and a.theta == b.theta and a.q == b.q
        assert a.clear == b.clear
        offered.append(tuple(int(x) for x in a.pixel))
    assert len(set(offered)) == len(offered)  # each proposal is a new pixel
    other = np.array(hm, copy=True)
    other[40:50, 40:50] += 0.02  # another heightmap: the memo is not used for it
    c = searching.decide(other, reuse=True)
    assert np.array_equal(c.pixel, DualBranchGraspPolicy(nets=nets).decide(other).pixel)
