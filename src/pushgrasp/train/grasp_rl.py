"""Stage 3 (paper §2.4): grasp RL from the pretrained networks.

One process plays 25-block training scenes (seeds from ``seed_start``, below TEST_SEED_START)
with the dual-branch policy in exploration mode and updates after every grasp:

* angle branch — TD3 (train/td3.py) on R_ang (Eq. 2), Gaussian noise ``angle_noise`` on θ;
* position branch — per-pixel value: BCE of sigmoid(score at the executed pixel) to R_pos
  (Eq. 1), ε-greedy over the occupied pixels (ε decays linearly from ``epsilon_start`` to
  ``epsilon_end``), plus the pretraining cross-entropy on oracle data with weight ``bc_weight``.

Outputs under ``runs/<name>/``: config.json (every hyperparameter), TensorBoard events
(charts/, losses/), ``checkpoint.safetensors`` (online + target nets) and ``checkpoint.pt``
(optimizers, RNG, counters; plain tensors/dicts, read with ``weights_only=True``) and
``replay.npz``; ``--resume`` continues from them.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn

from pushgrasp.config import PATCH_SIZE, TEST_SEED_START, ConfigError, SimConfig
from pushgrasp.models import GraspNets, normalize_heights
from pushgrasp.rewards import OCCUPIED_HEIGHT, angle_reward, position_reward
from pushgrasp.train.td3 import TD3, ReplayBuffer, TD3Config, position_update


@dataclass
class GraspRLConfig:
    grasps: int = 2500
    """Total grasp attempts (environment steps)."""
    seed_start: int = 500_000
    """First training scene seed (collection uses 0…); must stay below TEST_SEED_START."""
    seed: int = 0
    num_objects: int = 25
    scene_family: str = "mixture"
    """Scene family of the training scenes (config.SCENE_FAMILIES)."""
    warmup: int = 64
    """Grasps collected before updates start."""
    batch_size: int = 32
    position_batch: int = 8
    updates_per_grasp: int = 1
    replay_capacity: int = 4000
    epsilon_start: float = 0.10
    epsilon_end: float = 0.02
    angle_noise: float = 0.15
    """Std (rad) of the Gaussian exploration noise on θ."""
    explore_clearance: bool = True
    """Pass greedy exploration grasps through the finger-clearance check (agents.grasp), so the
    critic's Q describes the grasps made at evaluation; False explores as the paper's agent.
    Chosen on validation seeds: with it the full system (τ = 0.7) pushed 0.5 instead of 1.8
    times per pile episode and 1.25 instead of 1.7 per dense one, at the same grasp success."""
    position_lr: float = 5e-5
    bc_weight: float = 0.5
    """Weight of the pretraining loss on oracle data (position CE); 0 to disable."""
    checkpoint_every: int = 500
    threads: int = 1
    td3: TD3Config = field(default_factory=TD3Config)

    def validate(self):
        if self.grasps < 0 or self.batch_size <= 0:
            raise ConfigError("train grasp: grasps must be ≥ 0 and batch_size positive")
        if not 0 <= self.seed_start < TEST_SEED_START - 100_000:
            raise ConfigError(f"seed_start must be a training seed below {TEST_SEED_START - 100_000}")
        return self


class GraspTrainer:
    def __init__(self, cfg: GraspRLConfig, nets: GraspNets, run_dir, data: dict | None = None):
        from torch.utils.tensorboard import SummaryWriter

        from pushgrasp.agents.grasp import DualBranchGraspPolicy
        from pushgrasp.env import ClutterEnv

        self.cfg = cfg.validate()
        self.run_dir = Path(run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.nets = nets
        self.sim = dataclasses.replace(SimConfig(), num_objects=cfg.num_objects,
                                       scene_family=cfg.scene_family).validate()
        self.env = ClutterEnv(sim=self.sim)
        self.policy = DualBranchGraspPolicy(nets=nets, epsilon=cfg.epsilon_start,
                                            angle_noise=cfg.angle_noise,
                                            explore_clearance=cfg.explore_clearance)
        self.td3 = TD3(nets.actor, nets.critic, cfg.td3)
        self.pos_opt = torch.optim.Adam(nets.position.parameters(), lr=cfg.position_lr)
        self.buffer = ReplayBuffer(cfg.replay_capacity, self.sim.heightmap_size, PATCH_SIZE)
        self.rng = np.random.default_rng(cfg.seed)
        torch.manual_seed(cfg.seed)
        self.data = data
        self.step = 0
        self.episode = 0
        self.stats = {"successes": 0, "episodes_cleared": 0, "episodes": 0}
        self.writer = SummaryWriter(str(self.run_dir))
        with open(self.run_dir / "config.json", "w") as f:
            json.dump({"grasp_rl": dataclasses.asdict(cfg)}, f, indent=1)

    # ------------------------------------------------------------------ checkpoints
    def _modules(self) -> nn.ModuleDict:
        return self.td3.modules(self.nets)

    def save_checkpoint(self) -> None:
        from pushgrasp.train import checkpoint

        state = {**self.td3.optimizer_state(), "pos_opt": self.pos_opt.state_dict(),
                 "step": torch.tensor(self.step), "episode": torch.tensor(self.episode),
                 "stats": {k: torch.tensor(v) for k, v in self.stats.items()},
                 **checkpoint.rng_state(self.rng)}
        checkpoint.save_checkpoint(self.run_dir, self._modules(), state, self.buffer.state())

    def load_checkpoint(self) -> None:
        from pushgrasp.train import checkpoint

        s, replay = checkpoint.load_checkpoint(self.run_dir, self._modules(), replay=True)
        self.td3.load_optimizer_state(s)
        self.pos_opt.load_state_dict(s["pos_opt"])
        self.step, self.episode = int(s["step"]), int(s["episode"])
        self.stats = {k: int(v) for k, v in s["stats"].items()}
        checkpoint.restore_rng(self.rng, s)
        self.buffer.load(replay)

    # ------------------------------------------------------------------ updates
    def _bc_batch(self, n: int):
        from pushgrasp.train.pretrain import crop_batch, d4_transform, gaussian_targets

        d = self.data
        j = np.sort(self.rng.integers(len(d["yaw"]), size=n))
        hm, pix, yaw = d4_transform(d["heightmap"][j], d["pixel"][j], d["yaw"][j],
                                    int(self.rng.integers(4)), bool(self.rng.integers(2)))
        hm_t = torch.as_tensor(hm)
        mask = hm_t > OCCUPIED_HEIGHT
        mask[torch.arange(n), pix[:, 0], pix[:, 1]] = True
        target = gaussian_targets(pix, hm.shape[-1], 1.0) * mask
        target = target / target.sum(dim=(1, 2), keepdim=True)
        from pushgrasp.geometry import encode_grasp_angle

        patches = normalize_heights(crop_batch(hm_t, pix))
        code = torch.as_tensor(encode_grasp_angle(yaw), dtype=torch.float32)
        return (normalize_heights(hm_t)[:, None], target, mask), (patches, code)

    def update(self) -> dict:
        cfg = self.cfg
        self.nets.train()
        out = {}
        bc_pos = bc_ang = None
        if self.data is not None and cfg.bc_weight > 0:
            bc_pos, bc_ang = self._bc_batch(cfg.position_batch)
        idx = self.buffer.sample(cfg.batch_size, self.rng)
        out.update(self.td3.update(self.buffer.angle_batch(idx), bc=bc_ang))
        j = idx[:cfg.position_batch]
        d = self.buffer.data
        hm = normalize_heights(d["heightmap"][j].astype(np.float32))[:, None]
        out.update(position_update(self.nets.position, self.pos_opt, hm,
                                   torch.as_tensor(d["pixel"][j]), torch.as_tensor(d["r_pos"][j]),
                                   bc=bc_pos, bc_weight=cfg.bc_weight))
        self.nets.eval()
        return out

    # ------------------------------------------------------------------ rollout
    def train(self, progress: bool = True, log=print) -> dict:
        from tqdm import tqdm

        cfg = self.cfg
        if cfg.threads:
            torch.set_num_threads(cfg.threads)
        t0 = time.perf_counter()
        recent = deque(maxlen=100)
        bar = tqdm(total=cfg.grasps, initial=self.step, desc="train grasp", unit="grasp",
                   disable=not progress)
        obs = info = None
        pending = None  # buffer index waiting for its next patch
        done = True
        while self.step < cfg.grasps:
            if done:
                seed = cfg.seed_start + self.episode
                self.policy.reset(seed)
                obs, info = self.env.reset(seed=seed)
                done = not info["blocks"]["ids"].size
                if done:
                    self.episode += 1
                    continue
            frac = min(1.0, self.step / max(cfg.grasps, 1))
            self.policy.epsilon = cfg.epsilon_start + frac * (cfg.epsilon_end - cfg.epsilon_start)
            hm, blocks = obs["heightmap"], info["blocks"]
            action = self.policy.act(obs, info, explore=True)
            d = self.policy._full
            if pending is not None:
                self.buffer.set_next(pending, d["patch"], 0.0)
            obs, _, term, trunc, info = self.env.step(action)
            ok = bool(info["grasp_success"])
            r_pos = position_reward(ok, hm, d["pixel"], blocks["xy"], self.sim)
            r_ang = angle_reward(ok, hm, d["pixel"], d["theta"], self.sim)
            pending = self.buffer.add(heightmap=hm, pixel=d["pixel"], r_pos=r_pos,
                                      patch=d["patch"], code=d["code"], r_ang=r_ang,
                                      next_patch=np.zeros_like(d["patch"]), done=1.0)
            done = term or trunc
            if done:
                pending = None
                self.episode += 1
                self.stats["episodes"] += 1
                self.stats["episodes_cleared"] += int(info["is_success"])
                self.writer.add_scalar("charts/episode_cleared", float(info["is_success"]), self.step)
            self.step += 1
            self.stats["successes"] += int(ok)
            recent.append(ok)
            w = self.writer
            w.add_scalar("charts/grasp_success_100", float(np.mean(recent)), self.step)
            w.add_scalar("charts/r_pos", r_pos, self.step)
            w.add_scalar("charts/r_ang", r_ang, self.step)
            w.add_scalar("charts/q", d["q"], self.step)
            if len(self.buffer) >= cfg.warmup:
                for _ in range(cfg.updates_per_grasp):
                    losses = self.update()
                if self.step % 10 == 0:
                    for k, v in losses.items():
                        w.add_scalar(f"losses/{k}", v, self.step)
            bar.update()
            bar.set_postfix(success=f"{np.mean(recent):.2f}", ep=self.episode)
            if cfg.checkpoint_every and self.step % cfg.checkpoint_every == 0:
                self.save_checkpoint()
        bar.close()
        self.save_checkpoint()
        self.writer.close()
        wall = time.perf_counter() - t0
        return {"grasps": self.step, "episodes": self.episode, "wall_s": wall,
                "train_grasp_success": self.stats["successes"] / max(self.step, 1),
                "train_grasp_success_last100": float(np.mean(recent)) if recent else None,
                "train_episodes_finished": self.stats["episodes"],
                "train_episodes_cleared": self.stats["episodes_cleared"]}


def run_grasp_rl(init: str, out: str, cfg: GraspRLConfig, run_dir: str, data_path: str | None,
                 resume: bool = False, command: str = "", progress: bool = True) -> dict:
    """Fine-tune the networks in `init` (a GraspNets safetensors file) and write `out` + card."""
    from pushgrasp.train.collect import load_dataset
    from pushgrasp.weights import load_card, load_weights, save_weights

    nets = GraspNets()
    load_weights(nets, init)
    data = load_dataset(data_path) if data_path and cfg.bc_weight > 0 else None
    trainer = GraspTrainer(cfg, nets, run_dir, data)
    if resume:
        trainer.load_checkpoint()
    metrics = trainer.train(progress=progress)
    card = {
        "name": "grasp", "architecture": "GraspNets (PositionNet + AngleActor + AngleCritic)",
        "stage": "grasp RL from the pretrained networks (paper §2.4 stage 2): TD3 on the angle "
                 "branch with R_ang, per-pixel value regression on R_pos for the position branch",
        "parameters": int(sum(p.numel() for p in nets.parameters())),
        "init": init, "init_card": load_card(init) or None,
        "grasp_rl_config": dataclasses.asdict(cfg), "sim_config": dataclasses.asdict(dataclasses.replace(
            SimConfig(), num_objects=cfg.num_objects, scene_family=cfg.scene_family)),
        "seed_range": [cfg.seed_start, cfg.seed_start + trainer.episode],
        "data": data_path, "steps": metrics["grasps"], "wall_s": metrics["wall_s"],
        "metrics": {"training": metrics}, "command": command, "run_dir": run_dir,
    }
    save_weights(nets, out, card=card)
    return card
