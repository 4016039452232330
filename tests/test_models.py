"""Networks, angle encoding, weights I/O and the grasp policy's input checks."""

import pickle

import numpy as np
import pytest
import torch

from pushgrasp.agents.grasp import DualBranchGraspPolicy
from pushgrasp.config import PATCH_SIZE
from pushgrasp.geometry import decode_grasp_angle, encode_grasp_angle
from pushgrasp.models import AngleActor, GraspNets, PositionNet
from pushgrasp.weights import load_weights, save_weights


def test_shapes():
    nets = GraspNets()
    assert nets.position(torch.zeros(2, 1, 100, 100)).shape == (2, 100, 100)
    code = nets.actor(torch.zeros(3, 1, PATCH_SIZE, PATCH_SIZE))
    assert code.shape == (3, 2)
    assert torch.allclose(code.norm(dim=-1), torch.ones(3), atol=1e-5)
    q1, q2 = nets.critic(torch.zeros(3, 1, PATCH_SIZE, PATCH_SIZE), code)
    assert q1.shape == q2.shape == (3,)
    assert torch.all((q1 >= 0) & (q1 <= 1))


@pytest.mark.parametrize("theta", [-1.4, -0.3, 0.0, 0.7, 1.5])
def test_angle_code_round_trip_and_pi_symmetry(theta):
    code = encode_grasp_angle(theta)
    assert np.allclose(code, encode_grasp_angle(theta + np.pi))
    assert np.allclose(code, encode_grasp_angle(theta - np.pi))
    back = decode_grasp_angle(code)
    assert -np.pi / 2 <= back < np.pi / 2
    assert np.isclose(np.cos(2 * (back - theta)), 1.0)
    assert np.isclose(decode_grasp_angle(3.0 * code), back)  # scale-free


def test_save_load_identical_outputs(tmp_path):
    torch.manual_seed(0)
    a, b = GraspNets(), GraspNets()
    path = tmp_path / "w.safetensors"
    save_weights(a, path, card={"note": "test"})
    assert (tmp_path / "w.json").is_file()
    load_weights(b, path)
    x = torch.rand(1, 1, 100, 100)
    p = torch.rand(2, 1, PATCH_SIZE, PATCH_SIZE)
    with torch.no_grad():
        assert torch.equal(a.position(x), b.position(x))
        assert torch.equal(a.actor(p), b.actor(p))
        assert torch.equal(a.critic.q(p, a.actor(p)), b.critic.q(p, b.actor(p)))


def test_corrupt_truncated_and_wrong_architecture_are_refused(tmp_path):
    good = tmp_path / "good.safetensors"
    save_weights(GraspNets(), good)
    raw = good.read_bytes()
    trunc = tmp_path / "trunc.safetensors"
    trunc.write_bytes(raw[: len(raw) // 2])
    garbage = tmp_path / "garbage.safetensors"
    garbage.write_bytes(b"\x00\x01not a safetensors file" * 10)
    for bad in (trunc, garbage, tmp_path / "missing.safetensors"):
        with pytest.raises(ValueError, match="weights file"):
            load_weights(GraspNets(), bad)
    other = tmp_path / "other.safetensors"
    save_weights(PositionNet(), other)  # wrong architecture: keys do not match
    with pytest.raises(ValueError, match="does not match"):
        load_weights(GraspNets(), other)
    wide = tmp_path / "wide.safetensors"
    save_weights(AngleActor(width=8), wide)  # same keys, other shapes
    with pytest.raises(ValueError, match="expected"):
        load_weights(AngleActor(), wide)


class _Boom:
    def __reduce__(self):
        return (pytest.fail, ("a pickle was executed",))


def test_crafted_pickle_is_never_unpickled(tmp_path):
    evil = tmp_path / "evil.safetensors"
    evil.write_bytes(pickle.dumps({"position.stem.weight": _Boom()}))
    with pytest.raises(ValueError, match="not a valid safetensors"):
        load_weights(GraspNets(), evil)
    pt = tmp_path / "evil.pt"
    pt.write_bytes(pickle.dumps(_Boom(), protocol=2))
    with pytest.raises(pickle.UnpicklingError, match="Weights only load failed"):
        torch.load(pt, weights_only=True)  # how checkpoints are read


def _policy():
    torch.manual_seed(0)
    return DualBranchGraspPolicy(nets=GraspNets())


def test_policy_rejects_bad_heightmaps():
    pol = _policy()
    pol.reset(0)
    with pytest.raises(ValueError, match="heightmap"):
        pol.act({"heightmap": np.zeros((50, 50), np.float32)}, {})
    hm = np.zeros((100, 100), np.float32)
    hm[3, 3] = np.nan
    with pytest.raises(ValueError, match="heightmap"):
        pol.act({"heightmap": hm}, {})
    with pytest.raises(ValueError, match="heightmap"):
        pol.act({}, {})


def test_policy_decision_records_q_and_avoids_failed_pixels():
    pol = _policy()
    pol.reset(0)
    hm = np.zeros((100, 100), np.float32)
    hm[40:46, 40:46] = 0.03
    hm[60:66, 60:66] = 0.03
    a = pol.act({"heightmap": hm}, {"primitive": None})
    assert a["primitive"] == 0
    d = pol.last_decision
    assert set(d) >= {"pixel", "theta", "q"} and 0 <= d["q"] <= 1
    assert hm[d["pixel"][0], d["pixel"][1]] > 0  # never the empty table
    first = tuple(d["pixel"])
    pol.act({"heightmap": hm}, {"primitive": 0, "grasp_success": False})
    assert max(abs(np.array(pol.last_decision["pixel"]) - first)) > pol.avoid_radius
    # decision time is measured by `pushgrasp latency`, not asserted here


@pytest.mark.parametrize("name", ["pretrained", "grasp"])
def test_shipped_weights_build_through_the_registry(name):
    from pushgrasp.agents import make_policy
    from pushgrasp.weights import load_card, shipped

    if not shipped(name).is_file():
        pytest.skip(f"{name} weights not shipped yet")
    pol = make_policy(name)
    assert pol.name == name
    assert shipped(name).stat().st_size < 2_000_000
    card = load_card(shipped(name))
    assert card["name"] == name and "command" in card
    pol.reset(0)
    hm = np.zeros((100, 100), np.float32)
    hm[40:48, 40:46] = 0.03
    pol.act({"heightmap": hm}, {})
    assert 0 <= pol.last_decision["q"] <= 1


def test_registry_refuses_bad_weights_path(tmp_path):
    from pushgrasp.agents import make_policy

    with pytest.raises(ValueError, match="weights file"):
        make_policy("grasp", weights=str(tmp_path / "none.safetensors"))


def test_policies_refuse_options_they_do_not_take_and_grids_they_were_not_trained_on():
    from pushgrasp.agents import make_policy
    from pushgrasp.config import SimConfig

    with pytest.raises(ValueError, match="policy 'grasp' takes no threshold"):
        make_policy("grasp", threshold=0.5)
    with pytest.raises(ValueError, match="policy 'oracle' takes no threshold"):
        make_policy("oracle", threshold=0.5)
    with pytest.raises(ValueError, match=r"trained on 100 × 100 heightmaps of 5 mm pixels"):
        make_policy("full", sim=SimConfig(heightmap_size=120))
    with pytest.raises(ValueError, match=r"5 mm pixels.*100 × 100 of 6"):
        make_policy("vpg", sim=SimConfig(workspace_size=0.6))
    policy = make_policy("grasp", sim=SimConfig(block_friction=0.8))
    assert policy.cfg.block_friction == 0.8  # the run's SimConfig reaches the agent
