"""The ONNX Runtime backend gives the PyTorch networks' numbers and decisions."""

import numpy as np
import pytest
import torch

from pushgrasp.agents.grasp import DualBranchGraspPolicy
from pushgrasp.config import PATCH_SIZE, SimConfig
from pushgrasp.env import ClutterEnv
from pushgrasp.models.grasp import GraspNets
from pushgrasp.models.runtime import OnnxGraspRuntime, TorchGraspRuntime, cache_dir, make_runtime


@pytest.fixture(scope="module")
def nets():
    torch.manual_seed(3)
    return GraspNets().eval()


def test_onnx_matches_torch_on_every_network(nets):
    rng = np.random.default_rng(0)
    hm = rng.uniform(0, 1, (100, 100)).astype(np.float32)
    patch = rng.uniform(0, 1, (PATCH_SIZE, PATCH_SIZE)).astype(np.float32)
    code = np.array([0.6, 0.8])
    fast, slow = OnnxGraspRuntime(nets, 100), TorchGraspRuntime(nets)
    assert fast.position(hm).shape == (100, 100)
    np.testing.assert_allclose(fast.position(hm), slow.position(hm), atol=1e-5)
    assert np.array_equal(fast.actor(patch), slow.actor(patch))  # the actor runs in PyTorch
    assert abs(fast.critic_q(patch, code) - slow.critic_q(patch, code)) < 1e-6


def test_exported_graphs_are_cached_and_reused(nets):
    before = set(cache_dir().glob("*.onnx"))
    OnnxGraspRuntime(nets, 100)
    files = set(cache_dir().glob("*.onnx"))
    assert len(files) >= 2 and len(files - before) <= 2
    OnnxGraspRuntime(nets, 100)
    assert set(cache_dir().glob("*.onnx")) == files  # the second build exported nothing


def test_both_runtimes_decide_alike_on_a_pile(nets):
    env = ClutterEnv(num_objects=8)
    policies = [DualBranchGraspPolicy(nets=nets, runtime=r) for r in ("torch", "onnx")]
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        a, b = (p.decide(obs["heightmap"]) for p in policies)
        assert np.array_equal(a.pixel, b.pixel)
        assert abs(a.theta - b.theta) < 1e-5 and abs(a.q - b.q) < 1e-5
        assert a.clear == b.clear


def test_an_unknown_runtime_is_refused_by_name(nets):
    with pytest.raises(ValueError, match="runtime must be one of torch, onnx, got 'tensorrt'"):
        DualBranchGraspPolicy(nets=nets, runtime="tensorrt")
    with pytest.raises(ValueError, match="runtime"):
        make_runtime("jax", nets, SimConfig().heightmap_size)


def test_shipped_policies_run_in_onnx_runtime_and_pickle():
    import pickle

    from pushgrasp.agents import make_policy

    full = make_policy("full")
    assert full.grasp.runtime == "onnx"
    assert make_policy("grasp", runtime="torch").runtime == "torch"
    obs, info = ClutterEnv(num_objects=4).reset(seed=5)
    full.act(obs, info)
    again = pickle.loads(pickle.dumps(full))  # the sessions are left behind and rebuilt
    a, b = full.act(obs, info), again.act(obs, info)
    assert a["primitive"] == b["primitive"] and np.array_equal(a["pixel"], b["pixel"])
    assert again.grasp._runtime is not None
