"""TD3 update, pretraining, datasets and a tiny physics run of every training stage."""

import copy

import numpy as np
import pytest
import torch
from torch.nn import functional as F

from pushgrasp.config import PATCH_SIZE, TEST_SEED_START, ConfigError
from pushgrasp.geometry import encode_grasp_angle
from pushgrasp.models import GraspNets, normalize_heights
from pushgrasp.train.collect import CollectConfig, collect, load_dataset
from pushgrasp.train.grasp_rl import angle_batch
from pushgrasp.train.pretrain import (
    PretrainConfig,
    crop_batch,
    d4_transform,
    evaluate_split,
    pretrain,
)
from pushgrasp.train.replay import ReplayBuffer, grasp_fields
from pushgrasp.train.td3 import TD3, AngleBatch, TD3Config, polyak


def _batch(n=16, seed=0):
    g = torch.Generator().manual_seed(seed)
    code = F.normalize(torch.randn(n, 2, generator=g), dim=-1)
    return AngleBatch(torch.rand(n, 1, PATCH_SIZE, PATCH_SIZE, generator=g), code,
                      torch.rand(n, generator=g), torch.rand(n, 1, PATCH_SIZE, PATCH_SIZE,
                                                             generator=g), torch.zeros(n))


def _critic_loss(td3, b):
    with torch.no_grad():
        q1, q2 = td3.critic(b.patch, b.code)
        return float(F.mse_loss(q1, b.reward) + F.mse_loss(q2, b.reward))


def test_td3_update_lowers_critic_loss_and_moves_targets_by_tau():
    torch.manual_seed(0)
    nets = GraspNets()
    cfg = TD3Config(gamma=0.0, tau=0.05, policy_delay=1, critic_lr=1e-3)
    td3 = TD3(nets.actor, nets.critic, cfg)
    b = _batch()
    before = _critic_loss(td3, b)
    old_target = copy.deepcopy(td3.critic_target.state_dict())
    old_actor_target = copy.deepcopy(td3.actor_target.state_dict())
    out = td3.update(b)
    assert "actor_loss" in out  # policy_delay = 1: actor and targets updated
    assert _critic_loss(td3, b) < before
    online = td3.critic.state_dict()
    for k, v in td3.critic_target.state_dict().items():
        assert torch.allclose(v, (1 - cfg.tau) * old_target[k] + cfg.tau * online[k], atol=1e-6)
    online_a = td3.actor.state_dict()
    for k, v in td3.actor_target.state_dict().items():
        assert torch.allclose(v, (1 - cfg.tau) * old_actor_target[k] + cfg.tau * online_a[k],
                              atol=1e-6)


def test_td3_delays_actor_updates():
    nets = GraspNets()
    td3 = TD3(nets.actor, nets.critic, TD3Config(policy_delay=2))
    target = copy.deepcopy(td3.actor_target.state_dict())
    assert "actor_loss" not in td3.update(_batch())
    for k, v in td3.actor_target.state_dict().items():
        assert torch.equal(v, target[k])
    assert "actor_loss" in td3.update(_batch())


def test_polyak_exact():
    a, b = torch.nn.Linear(2, 2), torch.nn.Linear(2, 2)
    wa, wb = a.weight.detach().clone(), b.weight.detach().clone()
    polyak(a, b, 0.25)
    assert torch.allclose(b.weight, 0.75 * wb + 0.25 * wa)


def test_replay_buffer_is_bounded():
    buf = ReplayBuffer(3, grasp_fields(size=8, patch=4))
    for i in range(5):
        buf.add(heightmap=np.zeros((8, 8)), pixel=[i, i], r_pos=i, patch=np.zeros((4, 4)),
                code=[0, 1], r_ang=i, next_patch=np.zeros((4, 4)), done=1.0)
    assert len(buf) == 3 and buf.added == 5 and buf.pos == 2
    assert sorted(buf.data["r_ang"]) == [2, 3, 4]
    b = angle_batch(buf, np.array([0, 1]))
    assert isinstance(b, AngleBatch) and b.patch.shape == (2, 1, 4, 4)
    with pytest.raises(ValueError, match="missing field"):
        buf.add(heightmap=np.zeros((8, 8)))


def test_replay_state_round_trips_and_grows_oldest_first():
    from pushgrasp.train.replay import push_fields

    buf = ReplayBuffer(3, push_fields(patch=2))
    for i in range(5):
        buf.add(patch=np.full((2, 2), i), code=[i, 0], reward=i)
    arrays, counters = buf.state()
    same = ReplayBuffer(3, push_fields(patch=2))
    same.load(arrays, counters)  # same capacity: verbatim, the ring continues where it was
    assert same.pos == buf.pos and same.added == 5
    assert np.array_equal(same.data["reward"], buf.data["reward"])
    bigger = ReplayBuffer(5, push_fields(patch=2))
    bigger.load(arrays, counters)  # larger capacity: every saved row kept, oldest first
    assert list(bigger.data["reward"][:3]) == [2, 3, 4] and len(bigger) == 3 and bigger.pos == 3
    with pytest.raises(ValueError, match="more than the capacity"):
        ReplayBuffer(2, push_fields(patch=2)).load(arrays, counters)
    with pytest.raises(ValueError, match="'patch'"):
        ReplayBuffer(3, push_fields(patch=4)).load(arrays, counters)


def _synthetic(n=24, seed=0):
    rng = np.random.default_rng(seed)
    hm = np.zeros((n, 100, 100), np.float32)
    pix = np.zeros((n, 2), np.int16)
    yaw = np.zeros(n, np.float32)
    for i in range(n):
        r, c = rng.integers(20, 80, 2)
        hm[i, r - 5:r + 5, c - 3:c + 3] = 0.03  # narrow along columns → close along x
        hm[i, r - 1:r + 1, c - 1:c + 1] = 0.06  # the top of the pile marks the target
        hm[i, rng.integers(5, 15), rng.integers(5, 95)] = 0.01  # a low distractor pixel
        pix[i] = (r - 1, c - 1)
    return {"heightmap": hm, "pixel": pix, "yaw": yaw, "seed": np.arange(n), "meta": {}}


def test_pretraining_lowers_pixel_loss_on_synthetic_data():
    data = _synthetic()
    cfg = PretrainConfig(epochs=12, batch_size=8, lr=1e-2, val_fraction=0.0, augment=True)
    torch.manual_seed(0)
    nets = GraspNets()
    idx = np.arange(len(data["yaw"]))
    before = evaluate_split(nets, data, idx, cfg)
    nets, metrics = pretrain(data, cfg, nets=nets, progress=False, log=lambda *_: None)
    after = evaluate_split(nets, data, idx, cfg)
    assert metrics["steps"] == 36
    assert after["position_ce"] < before["position_ce"] - 0.2
    assert after["pixel_error_px"] < before["pixel_error_px"]


def test_blocked_states_teach_the_critic_that_no_grasp_holds_there():
    data = _synthetic()
    rng = np.random.default_rng(1)
    m = 16
    bh = np.zeros((m, 100, 100), np.float32)
    for i in range(m):  # a flush row of three tall blocks: nothing between them for a finger
        r, c = rng.integers(30, 70, 2)
        bh[i, r - 4:r + 4, c - 12:c + 12] = 0.045
    data.update(blocked_heightmap=bh, blocked_pixel=np.tile([[50, 50]], (m, 1)).astype(np.int16),
                blocked_yaw=np.zeros(m, np.float32))
    data["blocked_pixel"][:] = [[int(np.argwhere(b > 0)[40][0]), int(np.argwhere(b > 0)[40][1])]
                                for b in bh]

    def q_blocked(blocked_batch):
        torch.manual_seed(0)
        cfg = PretrainConfig(epochs=10, batch_size=8, lr=3e-3, val_fraction=0.0,
                             blocked_batch=blocked_batch)
        nets, metrics = pretrain(data, cfg, nets=GraspNets(), progress=False, log=lambda *_: None)
        patch = normalize_heights(crop_batch(torch.as_tensor(bh), data["blocked_pixel"]))
        with torch.no_grad():
            q1, q2 = nets.critic(patch, torch.as_tensor(encode_grasp_angle(np.zeros(m)),
                                                        dtype=torch.float32))
        return float(torch.minimum(q1, q2).mean()), metrics

    with_blocked, metrics = q_blocked(8)
    without, _ = q_blocked(0)
    assert metrics["blocked_states"] == m
    assert with_blocked < without - 0.2  # (0.49 against 0.74 here, after 30 steps)


def test_d4_transform_keeps_pixel_on_the_block():
    data = _synthetic(4)
    for k in range(4):
        for flip in (False, True):
            hm, pix, _yaw = d4_transform(data["heightmap"], data["pixel"], data["yaw"], k, flip)
            assert np.all(hm[np.arange(4), pix[:, 0], pix[:, 1]] == 0.06)


def test_dataset_errors(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        load_dataset(str(tmp_path / "nope.npz"))
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"PK\x03\x04 truncated zip")
    with pytest.raises(ValueError, match="corrupt|valid"):
        load_dataset(str(bad))
    obj = tmp_path / "obj.npz"
    np.savez(obj, heightmap=np.array([object()], dtype=object), pixel=np.zeros((1, 2)),
             yaw=np.zeros(1), seed=np.zeros(1), meta=np.array("{}"))
    with pytest.raises(ValueError):
        load_dataset(str(obj))  # object arrays would need pickle: refused
    missing = tmp_path / "missing.npz"
    np.savez(missing, heightmap=np.zeros((1, 100, 100)))
    with pytest.raises(ValueError, match="lacks"):
        load_dataset(str(missing))


def test_collection_never_uses_test_seeds():
    with pytest.raises(ConfigError):
        CollectConfig(episodes=10, seed_start=TEST_SEED_START - 5).validate()


def test_tiny_physics_run_of_collect_and_grasp_rl(tmp_path):
    from pushgrasp.train.grasp_rl import GraspRLConfig, GraspTrainer

    out = str(tmp_path / "d.npz")
    meta = collect(CollectConfig(episodes=2, workers=1, num_objects=1), out, progress=False)
    data = load_dataset(out)
    assert meta["attempts"] >= 1 and len(data["yaw"]) == meta["examples"] == meta["successes"]
    assert data["blocked_heightmap"].shape == (0, 100, 100)  # a lone block always has a grasp
    assert data["meta"]["seed_range"] == [0, 2]

    cfg = GraspRLConfig(grasps=3, num_objects=1, warmup=2, batch_size=4, position_batch=2,
                        checkpoint_every=0, bc_weight=0.0)
    tr = GraspTrainer(cfg, GraspNets(), tmp_path / "run")
    m = tr.train(progress=False)
    assert m["grasps"] == 3 and len(tr.buffer) == 3
    assert (tmp_path / "run" / "checkpoint-000000003" / "MANIFEST.json").is_file()
    # resume continues from the saved counters
    tr2 = GraspTrainer(GraspRLConfig(**{**cfg.__dict__, "grasps": 4}), GraspNets(),
                       tmp_path / "run")
    tr2.load_checkpoint()
    assert tr2.step == 3 and len(tr2.buffer) == 3 and tr2.resumes == 1
    for k, v in tr.nets.state_dict().items():
        assert torch.equal(v, tr2.nets.state_dict()[k])
    assert tr2.train(progress=False)["grasps"] == 4


def test_commands_report_bad_input_in_one_line(tmp_path, capsys):
    from pushgrasp.cli import main

    assert main(["pretrain", "--data", str(tmp_path / "none.npz"), "--quiet",
                 "--out", str(tmp_path / "p.safetensors"), "--run-dir", str(tmp_path / "p")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("pushgrasp pretrain: error:") and "\n" not in err
    bad = tmp_path / "w.safetensors"
    bad.write_bytes(b"junk")
    assert main(["train", "grasp", "--init", str(bad), "--grasps", "1", "--quiet",
                 "--run-dir", str(tmp_path / "r"), "--out", str(tmp_path / "g.safetensors")]) == 2
    assert "weights file" in capsys.readouterr().err


def test_collect_resumes_from_saved_episodes_without_replaying_them(tmp_path, monkeypatch):
    import numpy as np

    from pushgrasp.train import collect as C

    cfg = C.CollectConfig(episodes=2, workers=1, seed_start=0, num_objects=2)
    full = tmp_path / "full.npz"
    C.collect(cfg, str(full), progress=False)
    assert not (tmp_path / "full.npz.parts").exists()  # parts are removed once the set is written
    # an interrupted run left episode 0 behind; --resume must load it, not play it again
    out = tmp_path / "resumed.npz"
    parts = str(out) + ".parts"
    (tmp_path / "resumed.npz.parts").mkdir()
    import pushgrasp.episode as episode
    from pushgrasp.agents import make_policy
    from pushgrasp.env import ClutterEnv

    env = ClutterEnv(sim=C.CollectConfig(num_objects=2).sim())
    C._save_part(parts, 0, episode.successful_grasps(env, make_policy("oracle-free"), 0))

    real = episode.successful_grasps

    def only_new(env, policy, seed):
        assert seed != 0, "episode 0 was replayed"
        return real(env, policy, seed)

    monkeypatch.setattr(episode, "successful_grasps", only_new)
    C.collect(cfg, str(out), progress=False, resume=True)
    a, b = C.load_dataset(str(full)), C.load_dataset(str(out))
    for key in ("heightmap", "pixel", "yaw", "seed"):
        assert np.array_equal(a[key], b[key]), key


def test_pretraining_killed_after_an_epoch_resumes_to_the_uninterrupted_result(tmp_path):
    import pushgrasp.train.pretrain as P

    data = _synthetic(16)
    cfg = PretrainConfig(epochs=2, batch_size=8, lr=1e-2, val_fraction=0.0, augment=True)
    quiet = dict(progress=False, log=lambda *_: None)
    torch.manual_seed(0)
    whole, _ = pretrain(data, cfg, nets=GraspNets(), checkpoint_dir=tmp_path / "a", **quiet)

    class Killed(Exception):
        pass

    real_save = P._save_checkpoint

    def save_then_die(folder, *args):
        real_save(folder, *args)
        raise Killed  # the process dies right after the first end-of-epoch checkpoint

    torch.manual_seed(0)
    P._save_checkpoint = save_then_die
    try:
        with pytest.raises(Killed):
            pretrain(data, cfg, nets=GraspNets(), checkpoint_dir=tmp_path / "b", **quiet)
    finally:
        P._save_checkpoint = real_save
    resumed, metrics = pretrain(data, cfg, nets=GraspNets(), checkpoint_dir=tmp_path / "b",
                                resume=True, **quiet)
    assert metrics["steps"] == 4 and [h["epoch"] for h in metrics["history"]] == [1, 2]
    for a, b in zip(whole.parameters(), resumed.parameters()):
        assert torch.allclose(a, b, atol=1e-6)


def test_collection_runs_on_the_shared_executors_with_the_same_dataset_everywhere(tmp_path):
    from pushgrasp.train.collect import CollectConfig, collect

    data = {}
    for executor, workers in (("inprocess", 1), ("processes", 2)):
        out = str(tmp_path / f"{executor}.npz")
        collect(CollectConfig(episodes=2, workers=workers, num_objects=3, executor=executor),
                out, progress=False)
        with np.load(out, allow_pickle=False) as z:
            data[executor] = {k: z[k] for k in ("heightmap", "pixel", "yaw", "seed")}
    assert len(data["inprocess"]["pixel"]) > 0
    for k, v in data["inprocess"].items():
        assert np.array_equal(v, data["processes"][k]), k
    with pytest.raises(ConfigError, match="executor must be auto or one of"):
        CollectConfig(executor="threads").validate()
