import json

import numpy as np
import torch

from pushgrasp.agents.grasp import DualBranchGraspPolicy
from pushgrasp.models.push import PushNets
from pushgrasp.train.push_rl import PushRLConfig, PushTrainer, run_push_rl
from pushgrasp.weights import save_weights


def tiny_cfg(**kw):
    base = dict(pushes=6, max_episodes=1, threshold=1.0, objects=1, warmup=1, batch_size=4,
                updates_per_push=1, checkpoint_every=0, max_consecutive_pushes=10_000)
    return PushRLConfig(**{**base, **kw})


def test_push_training_assigns_rewards_updates_and_resumes(tmp_path):
    torch.manual_seed(0)
    grasp = DualBranchGraspPolicy()
    nets = PushNets()
    trainer = PushTrainer(tiny_cfg(), grasp, nets, tmp_path)
    before = [p.detach().clone() for p in nets.critic.parameters()]
    trainer.train(progress=False)
    # τ = 1: every decision is a push; with no grasp at all every window closes at the
    # episode's end as failures (R_push = 0), one transition per push
    # (the episode may end early if a push sends the block off the table)
    n = trainer.buffer.added
    assert trainer.pushes == n >= 1 and np.all(trainer.buffer.data["reward"][:n] == 0)
    assert any(not (a == b).all() for a, b in zip(before, nets.critic.parameters()))
    assert trainer.history[0]["pushes"] == trainer.pushes
    resumed = PushTrainer(tiny_cfg(), DualBranchGraspPolicy(), PushNets(), tmp_path)
    resumed.load_checkpoint()
    assert resumed.pushes == trainer.pushes and resumed.td3.updates == trainer.td3.updates
    for a, b in zip(resumed.nets.parameters(), nets.parameters()):
        assert (a == b).all()


def test_run_push_rl_writes_weights_card_and_curve(tmp_path):
    grasp_path = tmp_path / "g.safetensors"
    save_weights(DualBranchGraspPolicy().nets, grasp_path)
    out = tmp_path / "push.safetensors"
    card = run_push_rl(str(grasp_path), str(out), tiny_cfg(pushes=2), str(tmp_path / "run"),
                       progress=False)
    assert out.is_file() and (tmp_path / "grasp_for_push.safetensors").is_file()
    assert json.loads(out.with_suffix(".json").read_text())["steps"] == card["steps"] >= 2
    from PIL import Image

    with Image.open(tmp_path / "run" / "push_curve.png") as curve:
        picture = np.asarray(curve.convert("RGB"))
    assert picture.shape[0] >= 200 and picture.shape[1] >= 300 and picture.std() > 10
