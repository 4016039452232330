"""Stage 4 (paper §2.4): train the push agent against the frozen grasp agent.

Training scenes (seeds from ``seed_start``) are played by the full system in exploration mode:
the gate pushes when the frozen angle critic's Q < ``threshold``, along the push actor's φ plus
Gaussian noise ``push_noise`` (rad). A push is rewarded by R_push (Eq. 3): the mean success of
the next ``horizon`` = 3 grasps, assigned once those grasps are known (:class:`PushCredit`):

* pushes in between do not count as grasps: an earlier push's window keeps waiting for grasps,
  and the later push opens a window of its own (the windows overlap);
* when the episode ends first, grasps that never happened count as successes if the table was
  cleared and as failures otherwise (``rewards.push_reward``).

Each push is a one-step decision, so TD3 runs with γ = 0 (critic target = R_push), keeping
twin critics, target smoothing, delayed actor updates and Polyak targets (train/td3.py). The
grasp agent is frozen unless ``train_grasp`` is set (then its angle branch keeps learning from
R_ang on the grasps the system executes).

Checkpoints (train/checkpoint.py: push nets with their targets, optimizers, RNG states, counters,
history and the replay buffer as one unit) are written at the end of the first episode that
ends after every ``checkpoint_every`` pushes, and when training stops; ``--resume`` from an
end-of-episode checkpoint continues exactly as an uninterrupted run. The push networks are
initialised from ``seed``, so one seed gives one set of weights.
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

from pushgrasp.config import (
    DEFAULT_THRESHOLD,
    PATCH_SIZE,
    ConfigError,
    SimConfig,
    check_training_family,
    check_training_seeds,
    training_sim,
)
from pushgrasp.eval.metrics import action_efficiency, grasp_success
from pushgrasp.rewards import push_reward
from pushgrasp.train.checkpoint import resume_run, rng_state
from pushgrasp.train.replay import ReplayBuffer, push_fields
from pushgrasp.train.run import RunState
from pushgrasp.train.td3 import TD3, AngleBatch, TD3Config


@dataclass
class PushRLConfig:
    pushes: int = 400
    """Push transitions to collect (the training budget)."""
    max_episodes: int = 600
    """Stop after this many episodes even if fewer pushes were made."""
    threshold: float = DEFAULT_THRESHOLD
    """Gate τ during training: push when Q(patch, θ) < τ."""
    horizon: int = 3
    """T in Eq. 3."""
    max_consecutive_pushes: int = 3
    """The gate's guard: after this many pushes in a row the grasp is executed (agents/system)."""
    seed_start: int = 700_000
    """First training scene seed; the run's seeds stay below VALIDATION_SEED_START."""
    seed: int = 0
    objects: int = 25
    """Blocks per training scene."""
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

    warmup: int = 16
    batch_size: int = 32
    updates_per_push: int = 8
    replay_capacity: int = 5000
    push_noise: float = 0.5
    """Std (rad) of the Gaussian exploration noise on φ."""
    init: str | None = None
    """Push weights to start from (the lookahead teacher's, train/push_teacher.py); None: the
    push nets are initialised from ``seed``."""
    train_grasp: bool = False
    """Keep training the grasp agent's angle branch (co-training) instead of freezing it."""
    checkpoint_every: int = 50
    """Pushes between checkpoints (written at the next episode end); 0: only at the end."""
    threads: int = 1
    td3: TD3Config = field(default_factory=lambda: TD3Config(actor_lr=3e-4, critic_lr=1e-3,
                                                            bc_weight=0.0, policy_noise=0.2,
                                                            noise_clip=0.5))

    def sim(self) -> SimConfig:
        """The training scenes' SimConfig (also recorded in the model card)."""
        return training_sim(self.objects, self.scene_family, self.camera, self.randomize_physics,
                            self.mixture_weights)

    def validate(self):
        if not 0.0 <= self.threshold <= 1.0:
            raise ConfigError(f"threshold τ must be within [0, 1], got {self.threshold}")
        if self.horizon <= 0 or self.pushes < 0 or self.batch_size <= 0:
            raise ConfigError("train push: horizon and batch_size must be positive, pushes ≥ 0")
        check_training_seeds(self.seed_start, self.max_episodes)  # one scene per episode
        check_training_family(self.scene_family)  # no held-out objects
        if self.checkpoint_every < 0:
            raise ConfigError(f"checkpoint_every must be ≥ 0, got {self.checkpoint_every}")
        return self


class PushCredit:
    """Open R_push windows: each push waits for the outcomes of the next `horizon` grasps."""

    def __init__(self, horizon: int = 3):
        self.horizon = horizon
        self.open: list[tuple[object, list[bool]]] = []

    def push(self, key) -> None:
        self.open.append((key, []))

    def grasp(self, success: bool) -> list[tuple[object, float]]:
        """Record a grasp outcome; return (key, R_push) of the windows it completes."""
        done, still = [], []
        for key, outcomes in self.open:
            outcomes.append(bool(success))
            if len(outcomes) >= self.horizon:
                done.append((key, push_reward(outcomes, self.horizon)))
            else:
                still.append((key, outcomes))
        self.open = still
        return done

    def end(self, cleared: bool) -> list[tuple[object, float]]:
        """Episode over: close every open window (missing grasps per `push_reward`)."""
        done = [(key, push_reward(outcomes, self.horizon, cleared)) for key, outcomes in self.open]
        self.open = []
        return done


def push_batch(buffer: ReplayBuffer, idx) -> AngleBatch:
    """The TD3 batch of push rows idx: one-step decisions (next state unused, done = 1)."""
    from pushgrasp.models.grasp import normalize_heights

    d = buffer.data
    p = normalize_heights(d["patch"][idx])[:, None]
    return AngleBatch(p, torch.as_tensor(d["code"][idx]), torch.as_tensor(d["reward"][idx]),
                      p, torch.ones(len(idx)))


class PushTrainer(RunState):
    def __init__(self, cfg: PushRLConfig, grasp_policy, push_nets, run_dir):
        from pushgrasp.agents.system import FullSystemPolicy
        from pushgrasp.env import ClutterEnv

        self.cfg = cfg.validate()
        self.nets = push_nets

        self.env = ClutterEnv(sim=cfg.sim())
        self.system = FullSystemPolicy(grasp_policy, push_nets, cfg.threshold, cfg.push_noise,
                                       cfg.max_consecutive_pushes)
        self.td3 = TD3(push_nets.actor, push_nets.critic, cfg.td3)
        self.buffer = ReplayBuffer(cfg.replay_capacity, push_fields(PATCH_SIZE))
        self.rng = np.random.default_rng(cfg.seed)
        torch.manual_seed(cfg.seed)
        self.pushes = 0
        self.history: list[dict] = []
        """One row per finished episode: grasp success, pushes, mean R_push so far."""
        self._saved: tuple[int, int] | None = None  # (episode, pushes) of the last commit
        self.open_run(run_dir, "push_rl", cfg)

    # ------------------------------------------------------------------ checkpoints
    def _modules(self) -> nn.ModuleDict:
        return self.td3.modules(self.nets)

    def save_checkpoint(self, wall: float | None = None) -> None:
        """Commit nets, optimizers, RNG, counters, history and replay as one checkpoint."""
        arrays, counters = self.buffer.state()
        state = {"trainer": "push", **self.td3.optimizer_state(), **self.run_state(wall),
                 "pushes": self.pushes, "history": self.history, "replay": counters,
                 "rng": rng_state(self.rng)}
        self.checkpoints.commit(self.pushes, self._modules(), state, arrays)
        self._saved = (self.episode, self.pushes)

    def load_checkpoint(self) -> None:
        """Continue from the run folder's newest complete checkpoint (one-line ValueError if
        there is none or it does not fit)."""
        ck = self.checkpoints.load(self._modules(), replay=True)
        self.td3.load_optimizer_state(ck)
        self.restore_run(ck)
        self.pushes = int(ck["pushes"])
        self.history = list(ck["history"])
        self.wall_before, self.resumes = resume_run(ck, self.buffer, self.rng)
        self._saved = (self.episode, self.pushes)

    # ------------------------------------------------------------------ training
    def _learn(self) -> dict:
        out = {}
        if len(self.buffer) < self.cfg.warmup:
            return out
        self.nets.train()
        for _ in range(self.cfg.updates_per_push):
            idx = self.rng.integers(len(self.buffer), size=self.cfg.batch_size)
            out = self.td3.update(push_batch(self.buffer, idx))
        self.nets.eval()
        return out

    def play_episode(self) -> dict:
        """One training episode; returns its row of the learning curve."""
        cfg, env, system = self.cfg, self.env, self.system
        seed = cfg.seed_start + self.episode
        system.reset(seed)
        obs, info = env.reset(seed=seed)
        credit = PushCredit(cfg.horizon)
        patches: dict[int, tuple] = {}
        rewards: list[float] = []
        done = not info["blocks"]["ids"].size
        while not done:
            action = system.act(obs, info, explore=True)
            dec = system.last_decision
            obs, _, term, trunc, info = env.step(action)
            done = term or trunc
            if dec["choice"] == "push":
                key = self.pushes
                from pushgrasp.geometry import encode_push_angle

                patches[key] = (dec["patch"], encode_push_angle(dec["phi"]))
                credit.push(key)
                self.pushes += 1
                closed = []
            else:
                closed = credit.grasp(info["grasp_success"])
            if done:
                closed += credit.end(cleared=bool(info["is_success"]))
            for key, r in closed:
                patch, code = patches.pop(key)
                self.buffer.add(patch=patch, code=code, reward=r)
                rewards.append(r)
                losses = self._learn()
                for k, v in losses.items():
                    self.writer.add_scalar(f"losses/{k}", v, self.pushes)
        self.episode += 1
        gs = grasp_success(info["successes"], info["grasps"])
        row = {"episode": self.episode, "seed": seed, "grasp_success": gs,
               "action_efficiency": action_efficiency(info["successes"], info["actions"]),
               "pushes": info["pushes"], "actions": info["actions"],
               "cleared": bool(info["is_success"]),
               "mean_push_reward": float(np.mean(rewards)) if rewards else None,
               "total_pushes": self.pushes}
        self.history.append(row)
        w = self.writer
        if gs is not None:
            w.add_scalar("charts/grasp_success", gs, self.episode)
        w.add_scalar("charts/pushes_per_episode", info["pushes"], self.episode)
        if rewards:
            w.add_scalar("charts/push_reward", row["mean_push_reward"], self.episode)
        return row

    def train(self, progress: bool = True) -> dict:
        from tqdm import tqdm

        cfg = self.cfg
        if cfg.threads:
            torch.set_num_threads(cfg.threads)
        t0 = time.perf_counter()
        recent = deque(maxlen=20)
        bar = tqdm(total=cfg.pushes, initial=min(self.pushes, cfg.pushes), desc="train push",
                   unit="push", disable=not progress)
        every = cfg.checkpoint_every
        while self.pushes < cfg.pushes and self.episode < cfg.max_episodes:
            before = self.pushes
            row = self.play_episode()
            if row["grasp_success"] is not None:
                recent.append(row["grasp_success"])
            bar.update(min(self.pushes, cfg.pushes) - min(before, cfg.pushes))
            bar.set_postfix(ep=self.episode,
                            grasp_success=f"{np.mean(recent):.2f}" if recent else "-")
            if self.checkpoint_due(self.pushes, every):
                self.save_checkpoint(wall=self.elapsed(t0))
        bar.close()
        wall = self.elapsed(t0)
        if self._saved != (self.episode, self.pushes):
            self.save_checkpoint(wall=wall)
        self.writer.close()
        rewards = [r["mean_push_reward"] for r in self.history if r["mean_push_reward"] is not None]
        success = [r["grasp_success"] for r in self.history if r["grasp_success"] is not None]
        return {"pushes": self.pushes, "episodes": self.episode, "wall_s": wall,
                "resumes": self.resumes,
                "train_grasp_success": float(np.mean(success)) if success else None,
                "train_mean_push_reward": float(np.mean(rewards)) if rewards else None}


def run_push_rl(grasp_weights: str, out: str, cfg: PushRLConfig, run_dir: str,
                resume: bool = False, command: str = "", progress: bool = True) -> dict:
    """Train a push agent against the grasp agent in grasp_weights; write out + model card,
    and the grasp agent it was trained with beside it (grasp_for_push.safetensors)."""
    from pushgrasp.agents.grasp import DualBranchGraspPolicy
    from pushgrasp.eval.viz import plot_push_curve
    from pushgrasp.models.push import PushNets
    from pushgrasp.weights import load_card, load_weights, save_weights

    grasp = DualBranchGraspPolicy(weights=grasp_weights)
    if not cfg.train_grasp:
        grasp.nets.requires_grad_(False)
    torch.manual_seed(cfg.seed)  # the push nets' initial weights come from the seed
    nets = PushNets()
    if cfg.init:
        load_weights(nets, cfg.init)
    trainer = PushTrainer(cfg, grasp, nets, run_dir)
    if resume:
        trainer.load_checkpoint()
    metrics = trainer.train(progress=progress)
    with open(Path(run_dir) / "history.json", "w") as f:
        json.dump(trainer.history, f)
    plot_push_curve(trainer.history, str(Path(run_dir) / "push_curve.png"))
    card = {
        "name": "push", "architecture": "PushNets (AngleActor → [sinφ, cosφ] + twin AngleCritic)",
        "stage": "push RL against the frozen grasp agent (paper §2.4 stage 3): TD3, γ = 0, "
                 "R_push over the next 3 grasps",
        "parameters": int(sum(p.numel() for p in nets.parameters())),
        "grasp_weights": grasp_weights, "grasp_card": load_card(grasp_weights) or None,
        "init_card": load_card(cfg.init) if cfg.init else None,
        "push_rl_config": dataclasses.asdict(cfg), "sim_config": dataclasses.asdict(cfg.sim()),
        "seed_range": [cfg.seed_start, cfg.seed_start + trainer.episode],
        "steps": metrics["pushes"], "wall_s": metrics["wall_s"], "resumes": metrics["resumes"],
        "metrics": {"training": metrics}, "command": command, "run_dir": run_dir,
    }
    save_weights(nets, out, card=card)
    save_weights(grasp.nets, Path(out).with_name("grasp_for_push.safetensors"),
                 card={"name": "grasp_for_push", "note": "the grasp agent the push agent was "
                       "trained against", "source": grasp_weights,
                       "source_card": load_card(grasp_weights) or None})
    return card
