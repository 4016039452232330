"""Stage 3 (paper §2.4): grasp RL from the pretrained networks.

One process plays 25-block training scenes (seeds from ``seed_start``, below VALIDATION_SEED_START)
with the dual-branch policy in exploration mode and updates after every grasp:

* angle branch — TD3 (train/td3.py) on R_ang (Eq. 2), Gaussian noise ``angle_noise`` on θ;
* position branch — per-pixel value: BCE of sigmoid(score at the executed pixel) to R_pos
  (Eq. 1), ε-greedy over the occupied pixels (ε decays linearly from ``epsilon_start`` to
  ``epsilon_end``), plus the pretraining cross-entropy on oracle data with weight ``bc_weight``.

Outputs under ``runs/<name>/``: config.json (every hyperparameter), TensorBoard events
(charts/, losses/) and checkpoints (train/checkpoint.py: online + target nets, optimizers, RNG
states, counters and the replay buffer, committed as one unit). A checkpoint is written at the
end of the first episode that finishes after every ``checkpoint_every`` grasps, and at the end
of the budget. ``--resume`` continues from the newest complete one; from an end-of-episode
checkpoint the run goes on exactly as if it had never stopped (same weights bit for bit). The
final checkpoint may fall mid-episode: a resume with a larger budget starts the next training
scene there, with the interrupted scene's seed.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np
import torch
from torch import nn

from pushgrasp.config import (
    OCCUPIED_HEIGHT,
    PATCH_SIZE,
    ConfigError,
    SimConfig,
    check_training_family,
    check_training_seeds,
    training_sim,
)
from pushgrasp.models.grasp import GraspNets, normalize_heights
from pushgrasp.rewards import angle_reward, position_reward
from pushgrasp.train.checkpoint import resume_run, rng_state
from pushgrasp.train.replay import ReplayBuffer, grasp_fields
from pushgrasp.train.run import RunState
from pushgrasp.train.td3 import TD3, AngleBatch, TD3Config, position_update


@dataclass
class GraspRLConfig:
    grasps: int = 2500
    """Total grasp attempts (environment steps)."""
    seed_start: int = 500_000
    """First training scene seed (collection uses 0…); the run's seeds must stay below
    VALIDATION_SEED_START."""
    seed: int = 0
    num_objects: int = 25
    scene_family: str = "mixture"
    """Scene family of the training scenes (config.SCENE_FAMILIES)."""
    mixture_weights: tuple[float, ...] | None = None
    """The mixture's family weights (SimConfig.mixture_weights; None: its default)."""
    camera: str = "exact"
    """What the agent sees (SimConfig.camera): "exact", "projected" or "projected-noisy"."""
    randomize_physics: bool = True
    """Train under per-episode randomised friction, block density and finger force
    (SimConfig.randomize_physics and its ranges), so the agent holds at any real gripper's
    contact; --set randomize_physics=false trains at the default physics only."""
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
    """Grasps between checkpoints (written at the next episode end); 0: only at the end."""
    threads: int = 1
    td3: TD3Config = field(default_factory=TD3Config)

    def sim(self) -> SimConfig:
        """The training scenes' SimConfig (also recorded in the model card)."""
        return training_sim(self.num_objects, self.scene_family, self.camera,
                            self.randomize_physics, self.mixture_weights)

    def validate(self):
        if self.grasps < 0 or self.batch_size <= 0:
            raise ConfigError("train grasp: grasps must be ≥ 0 and batch_size positive")
        if self.checkpoint_every < 0:
            raise ConfigError(f"checkpoint_every must be ≥ 0, got {self.checkpoint_every}")
        # An episode grasps at least once, so the run draws at most `grasps` scenes.
        check_training_seeds(self.seed_start, max(self.grasps, 1))
        check_training_family(self.scene_family)  # no held-out objects
        return self


class GraspTrainer(RunState):
    def __init__(self, cfg: GraspRLConfig, nets: GraspNets, run_dir, data: dict | None = None):
        from pushgrasp.agents.grasp import DualBranchGraspPolicy
        from pushgrasp.env import ClutterEnv

        self.cfg = cfg.validate()
        self.nets = nets
        self.sim = cfg.sim()
        self.env = ClutterEnv(sim=self.sim)
        self.policy = DualBranchGraspPolicy(nets=nets, epsilon=cfg.epsilon_start,
                                            angle_noise=cfg.angle_noise,
                                            explore_clearance=cfg.explore_clearance)
        self.td3 = TD3(nets.actor, nets.critic, cfg.td3)
        self.pos_opt = torch.optim.Adam(nets.position.parameters(), lr=cfg.position_lr)
        self.buffer = ReplayBuffer(cfg.replay_capacity,
                                   grasp_fields(self.sim.heightmap_size, PATCH_SIZE))
        self.rng = np.random.default_rng(cfg.seed)
        torch.manual_seed(cfg.seed)
        self.data = data
        self.step = 0
        # self.recent: outcomes of the last 100 grasps of the whole run (kept across --resume)
        self.open_run(run_dir, "grasp_rl", cfg, stats=("successes", "episodes_cleared",
                                                       "episodes"), windows=("recent",))

    # ------------------------------------------------------------------ checkpoints
    def _modules(self) -> nn.ModuleDict:
        return self.td3.modules(self.nets)

    def save_checkpoint(self, wall: float | None = None) -> None:
        """Commit nets, optimizers, RNG, counters and replay as one checkpoint; wall: training
        seconds of the whole run so far."""
        arrays, counters = self.buffer.state()
        state = {"trainer": "grasp", **self.td3.optimizer_state(),
                 "pos_opt": self.pos_opt.state_dict(), "step": self.step,
                 **self.run_state(wall), "replay": counters, "rng": rng_state(self.rng)}
        self.checkpoints.commit(self.step, self._modules(), state, arrays)

    def load_checkpoint(self) -> None:
        """Continue from the run folder's newest complete checkpoint (one-line ValueError if
        there is none or it does not fit)."""
        from pushgrasp.train.checkpoint import load_optimizer

        ck = self.checkpoints.load(self._modules(), replay=True)
        self.td3.load_optimizer_state(ck)
        load_optimizer(self.pos_opt, ck["pos_opt"], "pos_opt")
        self.step = int(ck["step"])
        self.restore_run(ck)
        self.wall_before, self.resumes = resume_run(ck, self.buffer, self.rng)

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
        out.update(self.td3.update(angle_batch(self.buffer, idx), bc=bc_ang))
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
        recent = self.recent
        bar = tqdm(total=cfg.grasps, initial=self.step, desc="train grasp", unit="grasp",
                   disable=not progress)
        obs = info = None
        pending = None  # buffer index waiting for its next patch
        done = True
        while self.step < cfg.grasps:
            if done:
                obs, info = self._new_episode()
                done = not info["blocks"]["ids"].size
                if done:
                    self.episode += 1
                    continue
            frac = min(1.0, self.step / max(cfg.grasps, 1))
            self.policy.epsilon = cfg.epsilon_start + frac * (cfg.epsilon_end - cfg.epsilon_start)
            hm, blocks = obs["heightmap"], info["blocks"]
            action = self.policy.act(obs, info, explore=True)
            d = self.policy.last_full_decision
            if pending is not None:
                self.buffer.set(pending, next_patch=d.patch, done=0.0)
            obs, _, term, trunc, info = self.env.step(action)
            ok = bool(info["grasp_success"])
            r_pos = position_reward(ok, hm, d.pixel, blocks["xy"], self.sim)
            r_ang = angle_reward(ok, hm, d.pixel, d.theta, self.sim)
            pending = self.buffer.add(heightmap=hm, pixel=d.pixel, r_pos=r_pos,
                                      patch=d.patch, code=d.code, r_ang=r_ang,
                                      next_patch=np.zeros_like(d.patch), done=1.0)
            done = term or trunc
            if done:
                pending = None
                self._end_episode(info)
            self.step += 1
            self._log_grasp(ok, r_pos, r_ang, d.q)
            self._learn()
            bar.update()
            bar.set_postfix(success=f"{np.mean(recent):.2f}", ep=self.episode)
            if done and self.checkpoint_due(self.step, cfg.checkpoint_every):
                self.save_checkpoint(wall=self.elapsed(t0))
        bar.close()
        wall = self.close_run(self.step, t0)
        return {"grasps": self.step, "episodes": self.episode, "wall_s": wall,
                "resumes": self.resumes,
                "train_grasp_success": self.stats["successes"] / max(self.step, 1),
                "train_grasp_success_last100": float(np.mean(recent)) if recent else None,
                "train_episodes_finished": self.stats["episodes"],
                "train_episodes_cleared": self.stats["episodes_cleared"]}

    def _new_episode(self):
        """Reset the policy and the env to the next training scene; (obs, info)."""
        seed = self.cfg.seed_start + self.episode
        check_training_seeds(seed, name="training scene seed")  # empty scenes skip one
        self.policy.reset(seed)
        return self.env.reset(seed=seed)

    def _end_episode(self, info: dict) -> None:
        self.episode += 1
        self.stats["episodes"] += 1
        self.stats["episodes_cleared"] += int(info["is_success"])
        self.writer.add_scalar("charts/episode_cleared", float(info["is_success"]), self.step)

    def _log_grasp(self, ok: bool, r_pos: float, r_ang: float, q: float) -> None:
        """Count the grasp just taken; its scalars and the last-100 success rate."""
        self.stats["successes"] += int(ok)
        self.recent.append(ok)
        w = self.writer
        w.add_scalar("charts/grasp_success_100", float(np.mean(self.recent)), self.step)
        w.add_scalar("charts/r_pos", r_pos, self.step)
        w.add_scalar("charts/r_ang", r_ang, self.step)
        w.add_scalar("charts/q", q, self.step)

    def _learn(self) -> None:
        """updates_per_grasp updates once the buffer holds warmup rows; losses every 10."""
        cfg = self.cfg
        if len(self.buffer) >= cfg.warmup:
            for _ in range(cfg.updates_per_grasp):
                losses = self.update()
            if self.step % 10 == 0:
                for k, v in losses.items():
                    self.writer.add_scalar(f"losses/{k}", v, self.step)


def angle_batch(buffer: ReplayBuffer, idx) -> AngleBatch:
    """The TD3 batch of grasp rows idx (patches normalized, (B, 1, P, P))."""
    d = buffer.data
    return AngleBatch(normalize_heights(d["patch"][idx])[:, None],
                      torch.as_tensor(d["code"][idx]), torch.as_tensor(d["r_ang"][idx]),
                      normalize_heights(d["next_patch"][idx])[:, None],
                      torch.as_tensor(d["done"][idx]))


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
        "grasp_rl_config": dataclasses.asdict(cfg), "sim_config": dataclasses.asdict(cfg.sim()),
        "seed_range": [cfg.seed_start, cfg.seed_start + trainer.episode],
        "data": data_path, "steps": metrics["grasps"], "wall_s": metrics["wall_s"],
        "resumes": metrics["resumes"],
        "metrics": {"training": metrics}, "command": command, "run_dir": run_dir,
    }
    save_weights(nets, out, card=card)
    return card
