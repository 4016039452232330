import dataclasses

import numpy as np
import pytest
import torch

from pushgrasp.agents.grasp import GraspDecision
from pushgrasp.agents.memory import FailureMemory
from pushgrasp.agents.system import FullSystemPolicy
from pushgrasp.env import ClutterEnv
from pushgrasp.models.push import PushNets
from pushgrasp.rewards import push_reward
from pushgrasp.train.push_rl import PushCredit


def decision(pixel, theta, q) -> GraspDecision:
    return GraspDecision(pixel=np.asarray(pixel), theta=theta, code=np.zeros(2), q=q,
                         patch=np.zeros((24, 24), np.float32), clear=None, position_score=0.0,
                         position_prob=0.5)


class StubGrasp:
    """Stands in for the grasp agent: a fixed pixel, yaw and critic value."""

    def __init__(self, q, pixel=(50, 50), theta=0.3):
        self.q, self.pixel, self.theta = q, np.array(pixel), theta
        self.failed, self.last_decision, self.avoid_radius = FailureMemory(), None, 2

    def reset(self, seed):
        pass

    def view_for_memory(self, heightmap, explore):
        return None

    def observe(self, info, heightmap=None):
        pass

    def forget_failures(self, heightmap=None):
        self.failed.forget()

    def remember_failure(self, pixel, theta=None, heightmap=None):
        self.failed.remember(pixel)

    def acted_on(self, d, keys=("pixel", "theta", "q")):
        self.last_decision = d.summary(keys)

    def decide(self, hm, explore=False, also_avoid=(), radius=None, reuse=False):
        return decision(self.pixel, self.theta, self.q)


def fixed_direction_nets(phi: float) -> PushNets:
    """A push actor that always answers φ (zero weights, bias = [sinφ, cosφ])."""
    nets = PushNets()
    with torch.no_grad():
        nets.actor.out.weight.zero_()
        nets.actor.out.bias.copy_(torch.tensor([np.sin(phi), np.cos(phi)]))
    return nets


@pytest.mark.parametrize("q, tau, pushes", [(0.69, 0.7, True), (0.7, 0.7, False),
                                             (0.71, 0.7, False), (0.5, 0.8, True),
                                             (0.0, 0.0, False), (0.99, 1.0, True)])
def test_gate_pushes_exactly_when_q_below_tau(q, tau, pushes):
    system = FullSystemPolicy(StubGrasp(q), fixed_direction_nets(1.0), threshold=tau)
    system.reset(0)
    action = system.act({"heightmap": np.zeros((100, 100), np.float32)}, {})
    assert action["primitive"] == int(pushes)
    d = system.decisions[-1]
    assert d["q"] == q and d["tau"] == tau and d["choice"] == ("push" if pushes else "grasp")
    if pushes:
        assert np.isclose(action["angle"][0], 1.0, atol=1e-5)
    else:
        assert np.isclose(action["angle"][0], 0.3, atol=1e-6)


class RankedStubGrasp(StubGrasp):
    """A grasp agent with ranked proposals (pixel, q): decide answers the best one outside
    avoid_radius (or radius) of every pixel in `failed` and `also_avoid`, as the position
    branch's mask does."""

    def __init__(self, proposals):
        super().__init__(proposals[0][1], proposals[0][0])
        self.proposals = [(np.array(p), q) for p, q in proposals]

    def decide(self, hm, explore=False, also_avoid=(), radius=None, reuse=False):
        r = self.avoid_radius if radius is None else radius
        for pixel, q in self.proposals:
            if all(np.abs(pixel - np.array(f)).max() > r for f in [*self.failed, *also_avoid]):
                return decision(pixel, self.theta, q)
        pixel, q = self.proposals[0]
        return decision(pixel, self.theta, q)


def test_gate_grasps_the_next_proposal_that_passes_before_it_pushes():
    hm = {"heightmap": np.zeros((100, 100), np.float32)}
    ranked = [((50, 50), 0.2), ((51, 52), 0.9), ((70, 30), 0.5), ((20, 20), 0.8)]
    system = FullSystemPolicy(RankedStubGrasp(ranked), fixed_direction_nets(1.0), threshold=0.7)
    system.reset(0)
    action = system.act(hm, {})
    # (51, 52) lies within ALTERNATIVE_RADIUS of the first proposal: the next block is offered
    assert action["primitive"] == 0 and list(action["pixel"]) == [20, 20]
    assert system.decisions[-1]["alternative"] == 2 and system.decisions[-1]["q"] == 0.8
    assert list(system.grasp.failed) == []  # the search leaves the failed-grasp memory as it was
    paper = FullSystemPolicy(RankedStubGrasp(ranked), fixed_direction_nets(1.0), threshold=0.7,
                             alternatives=0)
    paper.reset(0)
    assert paper.act(hm, {})["primitive"] == 1  # the paper's gate judges the first only
    none_pass = FullSystemPolicy(RankedStubGrasp([((50, 50), 0.2), ((70, 30), 0.5)]),
                                 fixed_direction_nets(1.0), threshold=0.7)
    none_pass.reset(0)
    assert none_pass.act(hm, {})["primitive"] == 1
    assert list(none_pass.decisions[-1]["pixel"]) == [50, 50]  # pushed from the first proposal


def test_the_best_response_takes_the_highest_q_alternative_above_the_alternatives_bar():
    from pushgrasp.agents.system import ALTERNATIVE_THRESHOLD

    hm = {"heightmap": np.zeros((100, 100), np.float32)}
    below = ALTERNATIVE_THRESHOLD - 0.05  # passes τ = 0.7, not the alternatives' bar
    ranked = [((50, 50), 0.2), ((70, 30), below), ((20, 20), 0.85), ((20, 80), 0.95)]
    system = FullSystemPolicy(RankedStubGrasp(ranked), fixed_direction_nets(1.0), threshold=0.7)
    system.reset(0)
    action = system.act(hm, {})
    # the highest Q, not the first alternative that passes
    assert action["primitive"] == 0 and list(action["pixel"]) == [20, 80]
    assert system.decisions[-1]["alternative"] == 3
    only_below = FullSystemPolicy(RankedStubGrasp(ranked[:2]), fixed_direction_nets(1.0),
                                  threshold=0.7)
    only_below.reset(0)
    assert only_below.act(hm, {})["primitive"] == 1  # an alternative under the bar is pushed
    first = FullSystemPolicy(RankedStubGrasp([((50, 50), below)]), fixed_direction_nets(1.0),
                             threshold=0.7)
    first.reset(0)
    assert first.act(hm, {})["primitive"] == 0  # the first proposal needs τ only


def test_negative_alternatives_are_refused():
    with pytest.raises(ValueError, match="alternatives"):
        FullSystemPolicy(StubGrasp(0.5), PushNets(), alternatives=-1)


def test_threshold_outside_unit_interval_is_refused():
    with pytest.raises(ValueError, match="threshold"):
        FullSystemPolicy(StubGrasp(0.5), PushNets(), threshold=1.2)


def test_push_credit_window_counts_next_three_grasps_only():
    credit = PushCredit(horizon=3)
    credit.push("a")
    assert credit.grasp(True) == [] and credit.grasp(False) == []
    credit.push("b")  # a push in between: 'a' keeps waiting for grasps, 'b' opens its own
    assert credit.grasp(True) == [("a", pytest.approx(2 / 3))]
    assert credit.grasp(True) == []
    assert credit.end(cleared=False) == [("b", pytest.approx(2 / 3))]  # 1 missing = failure
    credit.push("c")
    credit.grasp(True)
    assert credit.end(cleared=True) == [("c", pytest.approx(1.0))]  # cleared: missing = success
    assert credit.end(cleared=True) == []


def test_push_reward_matches_eq3():
    assert push_reward([True, False, True]) == pytest.approx(2 / 3)
    assert push_reward([False, False, False, True]) == 0.0  # only the first T grasps count
    assert push_reward([], cleared=True) == 1.0 and push_reward([], cleared=False) == 0.0


@pytest.mark.parametrize("phi", [0.4, 2.5, -1.8])
def test_push_actor_direction_moves_lone_block_that_way(phi):
    env = ClutterEnv(num_objects=1)
    d = np.array([np.cos(phi), np.sin(phi)])
    start_xy = np.array([0.0, 0.0])
    block_xy = start_xy + 0.035 * d
    # the block faces the pusher square on: an oblique contact would deflect it by physics,
    # whatever the actor said
    quat = [np.cos(phi / 2), 0, 0, np.sin(phi / 2)]
    env.reset(seed=0, options={"scene": {"half_sizes": [[0.015, 0.015, 0.015]],
                                         "poses": [[*block_xy, 0.015, *quat]]}})
    from pushgrasp.geometry import world_to_pixel_index

    pixel = world_to_pixel_index(start_xy, env.sim_cfg)
    system = FullSystemPolicy(StubGrasp(0.1, pixel=pixel), fixed_direction_nets(phi), 0.7)
    system.reset(0)
    obs, info = env._obs(), {}
    before = env.scene.block_positions()[0, :2]
    _, _, _, _, info = env.step(system.act(obs, info))
    moved = env.scene.block_positions()[0, :2] - before
    assert info["pushes"] == 1
    assert np.linalg.norm(moved) > 0.06
    assert np.dot(moved, d) / np.linalg.norm(moved) > 0.95


def test_push_towards_the_edge_is_turned_to_stay_on_the_table():
    from pushgrasp.agents.system import EDGE_MARGIN, keep_on_table
    from pushgrasp.config import SimConfig
    from pushgrasp.geometry import pixel_to_world

    cfg = SimConfig()
    assert keep_on_table((50, 50), 0.3, cfg) == 0.3  # centre: any direction is safe
    near_right_edge = (50, 90)  # x ≈ +0.2 m
    phi = keep_on_table(near_right_edge, 0.0, cfg)  # straight off the +x edge
    end = pixel_to_world(near_right_edge, cfg) + 0.1 * np.array([np.cos(phi), np.sin(phi)])
    assert np.all(np.abs(end) <= 0.25 - EDGE_MARGIN + 1e-9)
    assert 0 < abs(phi) <= np.pi  # turned, by the least multiple of 15°
    assert np.isclose(abs(phi) % (np.pi / 12), 0, atol=1e-9) or np.isclose(
        abs(phi) % (np.pi / 12), np.pi / 12, atol=1e-9)


def test_a_push_that_would_carry_a_row_off_the_table_is_turned_and_keeps_every_block():
    """Four 3 cm cubes in a touching row from x = 0.06 to 0.18 m: pushing the first along +x
    carries the whole row (its far end 6 cm past the edge margin). The centre rule alone lets
    that push through and the end block leaves the workspace; with the heightmap the gate turns
    it, and no block is lost."""
    from pushgrasp.agents.base import make_action
    from pushgrasp.agents.system import carries_off, keep_on_table, push_start
    from pushgrasp.geometry import world_to_pixel_index

    half = 0.015
    xs = [0.075, 0.105, 0.135, 0.165 + 0.05]  # the last one 5 cm further: reached by the sweep
    env = ClutterEnv(num_objects=4)

    def reset():
        return env.reset(seed=0, options={"scene": {
            "half_sizes": [[half] * 3] * 4, "poses": [[x, 0.0, half, 1, 0, 0, 0] for x in xs]}})

    obs, _ = reset()
    hm = np.asarray(obs["heightmap"])
    pixel = world_to_pixel_index(np.array([xs[0], 0.0]), env.sim_cfg)
    assert keep_on_table(pixel, 0.0, env.sim_cfg) == 0.0  # the pushed cube alone stays on
    assert carries_off(hm, push_start(hm, pixel, 0.0), 0.0, env.sim_cfg)
    _, _, _, _, info = env.step(make_action(1, push_start(hm, pixel, 0.0), 0.0))
    assert info["lost"] >= 1  # what the rule is for: the row's end was carried off

    obs, _ = reset()
    phi = keep_on_table(pixel, 0.0, env.sim_cfg, hm)
    assert phi != 0.0 and not carries_off(hm, push_start(hm, pixel, phi), phi, env.sim_cfg)
    _, _, _, _, info = env.step(make_action(1, push_start(hm, pixel, phi), phi))
    assert info["lost"] == 0


class StubPushNets:
    """A push agent whose actor answers `actor_phi` and whose critic rates a direction by how
    close it is to `best_phi`, at most `peak`."""

    def __init__(self, actor_phi: float, best_phi: float, peak: float = 1.0):
        self.actor_phi, self.best_phi, self.peak = actor_phi, best_phi, peak

    def direction(self, patch):
        return self.actor_phi, np.array([np.sin(self.actor_phi), np.cos(self.actor_phi)])

    def value(self, patch, phi):
        return self.peak * (1 + np.cos(phi - self.best_phi)) / 2


def test_with_push_directions_the_critic_picks_the_push_direction():
    obs, info = {"heightmap": np.zeros((100, 100), np.float32)}, {}
    actor_only = FullSystemPolicy(StubGrasp(0.1), StubPushNets(0.0, np.pi / 2), 0.7)
    assert float(actor_only.act(obs, info)["angle"][0]) == pytest.approx(0.0, abs=1e-6)
    critic = FullSystemPolicy(StubGrasp(0.1), StubPushNets(0.0, np.pi / 2), 0.7,
                              push_directions=8)
    action = critic.act(obs, info)
    assert action["primitive"] == 1
    assert float(action["angle"][0]) == pytest.approx(np.pi / 2, abs=1e-6)
    assert critic.last_decision["phi_actor"] == 0.0
    assert critic.last_decision["push_value"] == pytest.approx(1.0)


def test_a_push_below_the_push_floor_is_declined_unless_the_fingers_are_blocked():
    obs, info = {"heightmap": np.zeros((100, 100), np.float32)}, {}
    weak = StubPushNets(0.0, 0.0, peak=0.4)
    declined = FullSystemPolicy(StubGrasp(0.1), weak, 0.7, push_floor=0.5)
    assert declined.act(obs, info)["primitive"] == 0 and declined.last_decision["declined"]
    assert FullSystemPolicy(StubGrasp(0.1), weak, 0.7, push_floor=0.3).act(
        obs, info)["primitive"] == 1  # the push's 0.4 reaches the floor

    class Blocked(StubGrasp):
        def decide(self, hm, explore=False, also_avoid=(), radius=None, reuse=False):
            return dataclasses.replace(super().decide(hm, explore, also_avoid, radius, reuse),
                                       clear=False)

    blocked = FullSystemPolicy(Blocked(0.1), weak, 0.7, push_floor=0.5, alternatives=0)
    assert blocked.act(obs, info)["primitive"] == 1  # a grasp that cannot close is no option


@pytest.mark.parametrize("field, value", [("push_directions", -1), ("push_floor", 1.5),
                                          ("push_pixels", 0)])
def test_bad_push_choice_options_are_refused_by_name(field, value):
    with pytest.raises(ValueError, match=field):
        FullSystemPolicy(StubGrasp(0.5), PushNets(), **{field: value})


class PatchStubGrasp(RankedStubGrasp):
    """Ranked proposals whose patches hold their own rank, so a critic can tell them apart."""

    def decide(self, hm, explore=False, also_avoid=(), radius=None, reuse=False):
        d = super().decide(hm, explore, also_avoid, radius, reuse)
        rank = next(i for i, (p, _) in enumerate(self.proposals) if np.array_equal(p, d.pixel))
        return dataclasses.replace(d, patch=np.full((24, 24), rank, np.float32))


class RankCritic(StubPushNets):
    """Rates a push by the rank its patch holds: `values[rank]`, whatever the direction."""

    def __init__(self, values):
        super().__init__(0.0, 0.0)
        self.values = values

    def value(self, patch, phi):
        return self.values[int(patch[0, 0])]


def test_with_push_pixels_the_push_starts_at_the_proposal_the_critic_rates_highest():
    obs = {"heightmap": np.zeros((100, 100), np.float32)}
    ranked = [((50, 50), 0.2), ((70, 30), 0.3), ((20, 20), 0.1)]
    one = FullSystemPolicy(PatchStubGrasp(ranked), RankCritic([0.2, 0.9, 0.5]), 0.7)
    assert tuple(one.act(obs, {})["pixel"]) == (50, 50)  # the paper's push: the first pixel
    three = FullSystemPolicy(PatchStubGrasp(ranked), RankCritic([0.2, 0.9, 0.5]), 0.7,
                             push_pixels=3)
    action = three.act(obs, {})
    assert action["primitive"] == 1 and tuple(action["pixel"]) == (70, 30)
    assert tuple(three.last_decision["pixel"]) == (50, 50)  # the grasp the gate judged
    assert tuple(three.last_decision["push_pixel"]) == (70, 30)
    tie = FullSystemPolicy(PatchStubGrasp(ranked), RankCritic([0.5, 0.5, 0.5]), 0.7,
                           push_pixels=3)
    assert tuple(tie.act(obs, {})["pixel"]) == (50, 50)


def test_the_full_system_pushes_from_as_many_pixels_as_its_teacher_labelled(tmp_path):
    import json
    import shutil

    from pushgrasp.agents.system import build
    from pushgrasp.weights import card_path, shipped

    grasp = str(shipped("grasp_for_push"))
    assert build(shipped("push"), grasp).push_pixels == 1  # the shipped agent's teacher: 1
    weights = tmp_path / "push.safetensors"
    shutil.copy(shipped("push"), weights)
    card = json.loads(card_path(shipped("push")).read_text())
    card["push_teacher_config"]["pixels"] = 3
    card_path(weights).write_text(json.dumps(card))
    assert build(weights, grasp).push_pixels == 3
    assert build(weights, grasp, push_pixels=1).push_pixels == 1
