"""Self-supervised Q-learning of VPG (Zeng et al. 2018, §IV) in this simulator.

Per action (VPG's ``main.py`` / ``trainer.py`` loop, CPU-sized):

1. Q maps of the current heightmap at 16 rotations (both primitives; the grasp net only for
   the grasp-only variant) pick the action: the masked argmax, or with probability
   ε_t = max(ε_0·0.9998^t, 0.1) an exploratory one (below).
2. The action runs in physics; the reward is 1 for a successful grasp, 0.5 for a push that
   changed the scene, else 0.
3. Target y = r + γ·max Q(s′) with γ = 0.5 (max over both primitives, masked like the decision,
   or over grasps only for the grasp-only variant); as in VPG the future term is 0 when
   nothing changed and no grasp succeeded, and it is 0 on a terminal state (table cleared).
4. Huber loss at the executed pixel and rotation only (for a grasp also at rotation k + 8: a
   parallel-jaw grasp is the same after a half turn, as VPG trained both). Optimizer: Adam,
   lr 3e-4, weight decay 2e-5 by default; VPG's SGD (momentum 0.9) is ``--optimizer sgd``
   (below for why).
5. Prioritized experience replay as in VPG: one past transition per step with the executed
   primitive and the *opposite* reward value, drawn by a power law (exponent 2) over the
   transitions ranked by their last |Q − y| (surprise); its stored target is replayed and its
   surprise updated.

Decisions (documented and tested where testable):

* **Change detection** (push reward and the future term): a pixel changed when its height moved
  by more than 1 cm (and less than 30 cm, as VPG); the scene changed when more than
  ``change_pixels`` = 48 pixels did, or a grasp succeeded. VPG counted > 300 changed pixels on
  its 2 mm heightmap (12 cm²); the same *area* on our 5 mm pixels is 300·(2/5)² = 48 pixels.
* **Exploration**: with probability ε the primitive is drawn at random (VPG's rule; always a
  grasp for grasp-only) *and* the pixel and rotation are drawn uniformly over that primitive's
  candidate pixels. VPG kept the location greedy, relying on an ImageNet-pretrained trunk for
  sensible early choices; a trunk trained from scratch needs exploration over locations too.
* **Optimizer** Adam (lr 3e-4) instead of VPG's SGD (lr 1e-4, momentum 0.9): VPG fine-tuned
  an ImageNet-pretrained trunk; this one starts from scratch with the same 2500-action budget.
  Pilots: (1) grasp-only, 600 actions: SGD lr 1e-4 reached a training grasp success of 0.365
  (last 100: 0.42), SGD lr 1e-3 0.535 (0.61). (2) Full VPG with SGD lr 1e-3 for 2500 actions
  learnt to grasp (training grasp success 0.73, last 100: 0.85) but its push net stayed flat
  (push Q 0.38–0.44 over every pixel and rotation of a test scene, std 0.001; held-out AUC of
  "push changed the scene" 0.69), so the greedy policy never pushed; refitting that push net
  offline on the same 492 pushes with Adam lr 3e-4 reached a held-out AUC of 0.87 after one
  pass and 0.91 after three. ``--optimizer sgd --lr 1e-4`` restores VPG's values.
* **Training scenes**: ``num_objects`` = 10 blocks, as VPG trained with 10 objects (tested with
  30); seeds from ``seed_start`` = 300 000 up (training range, disjoint from the oracle
  collection's 0–200 000, below the validation and test seeds; ``config.check_training_seeds``).
  An episode ends by the env's
  rules (cleared, 10 failed grasps in a row, action cap), then the next seed is loaded.
* **Resume**: checkpoints (train/checkpoint.py) commit the weights, the optimizer, counters,
  RNG states and the replay memory as one unit (safetensors + JSON, no pickle). They are written
  at the end of the first episode that ends after every ``checkpoint_every`` actions, so a
  resume continues exactly as an uninterrupted run, and when the budget is spent (possibly
  mid-episode: a resume with a larger budget starts the next scene there).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np
import torch
from torch.nn import functional as F

from pushgrasp.agents.memory import FailureMemory
from pushgrasp.baselines.vpg.policy import (
    CHANGE_HEIGHT,
    CHANGE_PIXELS,
    GRASP,
    PUSH,
    VPGNets,
    action_of,
    best_action,
    candidate_masks,
    scene_changed,
)
from pushgrasp.config import (
    ConfigError,
    SimConfig,
    check_training_family,
    check_training_seeds,
    training_sim,
)
from pushgrasp.train.checkpoint import load_optimizer, resume_run, rng_state
from pushgrasp.train.replay import ReplayBuffer, vpg_fields
from pushgrasp.train.run import RunState

VARIANTS = ("vpg", "vpg-grasp-only")


@dataclass
class VPGTrainConfig:
    variant: str = "vpg"
    """"vpg" (push + grasp) or "vpg-grasp-only" (never pushes)."""
    steps: int = 2500
    """Actions in the environment (VPG's training budget was 2500)."""
    num_objects: int = 10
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
    seed_start: int = 300_000
    gamma: float = 0.5
    optimizer: str = "adam"
    """"adam" (default, see module doc) or "sgd" (VPG's, with momentum)."""
    lr: float = 3e-4
    """VPG: SGD 1e-4 for a pretrained trunk; Adam 3e-4 for this one from scratch."""
    momentum: float = 0.9
    weight_decay: float = 2e-5
    huber_delta: float = 1.0
    eps_start: float = 0.5
    eps_decay: float = 0.9998
    eps_min: float = 0.1
    push_reward: float = 0.5
    change_height: float = CHANGE_HEIGHT
    """Metres a pixel must move to count as changed."""
    change_pixels: int = CHANGE_PIXELS
    """Changed pixels above which the scene changed (VPG's 300 at 2 mm, same area at 5 mm)."""
    replay_per_step: int = 1
    replay_power: float = 2.0
    checkpoint_every: int = 250
    """Actions between checkpoints (written at the next episode end); 0: only at the end."""
    threads: int = 1
    seed: int = 0
    width: int = 24

    def sim(self) -> SimConfig:
        """The training scenes' SimConfig (also recorded in the model card)."""
        return training_sim(self.num_objects, self.scene_family, self.camera,
                            self.randomize_physics, self.mixture_weights)

    def validate(self) -> VPGTrainConfig:
        if self.variant not in VARIANTS:
            raise ConfigError(f"variant must be one of {', '.join(VARIANTS)}, got {self.variant!r}")
        if self.steps <= 0:
            raise ConfigError(f"steps must be positive, got {self.steps}")
        if self.num_objects <= 0:
            raise ConfigError(f"num_objects must be positive, got {self.num_objects}")
        check_training_seeds(self.seed_start, self.steps)  # an episode takes ≥ 1 action
        check_training_family(self.scene_family)  # no held-out objects
        if not 0.0 <= self.gamma < 1.0:
            raise ConfigError(f"gamma must be within [0, 1), got {self.gamma}")
        if self.optimizer not in ("adam", "sgd"):
            raise ConfigError(f"optimizer must be 'adam' or 'sgd', got {self.optimizer!r}")
        if self.lr <= 0:
            raise ConfigError(f"lr must be positive, got {self.lr}")
        if self.checkpoint_every < 0:
            raise ConfigError(f"checkpoint_every must be ≥ 0, got {self.checkpoint_every}")
        return self

    @property
    def grasp_only(self) -> bool:
        return self.variant == "vpg-grasp-only"


def vpg_reward(primitive: int, grasp_success: bool, changed: bool,
               push_reward: float = 0.5) -> float:
    """1 for a successful grasp, push_reward for a push that changed the scene, else 0."""
    if primitive == GRASP:
        return 1.0 if grasp_success else 0.0
    return push_reward if changed else 0.0


def replay_memory(capacity: int, size: int) -> ReplayBuffer:
    """VPG's memory: every transition with its stored target (label) and surprise |Q − y|."""
    return ReplayBuffer(capacity, vpg_fields(size))


def sample_opposite(replay: ReplayBuffer, primitive: int, reward: float,
                    rng: np.random.Generator, power: float = 2.0) -> int | None:
    """Index of a transition with this primitive and reward value, high surprise favoured
    (VPG: rank ascending by surprise, pick rank ⌊power-law(2)·(n − 1)⌉); None if none."""
    d, n = replay.data, len(replay)
    mask = (d["primitive"][:n] == primitive) & np.isclose(d["reward"][:n], reward)
    return replay.ranked(mask, "surprise", rng, power)


@dataclass
class _Step:
    """What one training action produced (VPGTrainer._act_and_learn)."""

    prim: int
    ok: bool
    changed: bool
    reward: float
    label: float
    q_pred: float
    loss_c: float
    index: int
    """Its row in the replay buffer."""
    term: bool
    trunc: bool
    info: dict
    hm2: np.ndarray
    q2: dict | None


class VPGTrainer(RunState):
    def __init__(self, cfg: VPGTrainConfig, run_dir, nets: VPGNets | None = None):
        from pushgrasp.env import ClutterEnv

        self.cfg = cfg.validate()
        torch.manual_seed(cfg.seed)
        self.nets = nets or VPGNets(width=cfg.width)
        self.env = ClutterEnv(sim=cfg.sim())
        self.sim = self.env.sim_cfg
        if cfg.optimizer == "sgd":
            self.opt = torch.optim.SGD(self.nets.parameters(), lr=cfg.lr, momentum=cfg.momentum,
                                       weight_decay=cfg.weight_decay)
        else:
            self.opt = torch.optim.Adam(self.nets.parameters(), lr=cfg.lr,
                                        weight_decay=cfg.weight_decay)
        self.replay = replay_memory(cfg.steps, self.sim.heightmap_size)
        self.rng = np.random.default_rng(cfg.seed)
        self.step = 0
        # self.recent, self.recent_push: the last 100 grasps and pushes of the whole run
        self.open_run(run_dir, "vpg_train", cfg,
                      stats=("grasps", "successes", "pushes", "pushes_changed", "episodes",
                             "episodes_cleared"), windows=("recent", "recent_push"))

    @property
    def primitives(self) -> tuple[int, ...]:
        return (GRASP,) if self.cfg.grasp_only else (PUSH, GRASP)

    def epsilon(self, t: int) -> float:
        c = self.cfg
        return max(c.eps_start * c.eps_decay ** t, c.eps_min)

    # ------------------------------------------------------------------ checkpoints
    def save_checkpoint(self, wall: float | None = None) -> None:
        """Commit weights, optimizer, RNG, counters and replay as one checkpoint; wall: training
        seconds so far, this run and earlier ones (kept across --resume)."""
        arrays, counters = self.replay.state()
        state = {"trainer": "vpg", "variant": self.cfg.variant, "optimizer": self.opt.state_dict(),
                 "step": self.step, **self.run_state(wall), "replay": counters,
                 "rng": rng_state(self.rng)}
        self.checkpoints.commit(self.step, self.nets, state, arrays)

    def load_checkpoint(self) -> None:
        """Continue from the run folder's newest complete checkpoint (one-line ValueError if
        there is none, it does not fit, or it is another variant's)."""
        ck = self.checkpoints.load(self.nets, replay=True)
        if ck["variant"] != self.cfg.variant:
            raise ValueError(f"--resume: checkpoint {ck.path.name} is a {ck['variant']!r} run, "
                             f"not {self.cfg.variant!r}")
        load_optimizer(self.opt, ck["optimizer"], "optimizer")
        self.step = int(ck["step"])
        self.restore_run(ck)
        self.wall_before, self.resumes = resume_run(ck, self.replay, self.rng)

    # ------------------------------------------------------------------ decisions
    @torch.no_grad()
    def q_maps(self, hm) -> dict[int, np.ndarray]:
        self.nets.eval()
        return {k: v.numpy() for k, v in self.nets.q_maps(hm, primitives=self.primitives).items()}

    def choose(self, q, masks, eps: float) -> tuple[int, int, np.ndarray, bool]:
        """(primitive, rotation, pixel, explored)."""
        if self.rng.uniform() < eps:
            prim = GRASP if self.cfg.grasp_only else int(self.rng.integers(2))
            cand = np.argwhere(masks[prim])
            pixel = cand[self.rng.integers(len(cand))]
            return prim, int(self.rng.integers(self.nets.num_rotations)), pixel, True
        prim, k, pixel, _ = best_action(q, masks, self.primitives)
        return prim, k, pixel, False

    def future_value(self, q, masks) -> float:
        return float(best_action(q, masks, self.primitives)[3])

    # ------------------------------------------------------------------ updates
    def backprop(self, hm, primitive: int, rotation: int, pixel, label: float) -> float:
        """One SGD step of the Huber loss at (primitive, rotation, pixel) (and rotation + R/2
        for a grasp); returns the new |Q − label| at the executed rotation (surprise)."""
        self.nets.train()
        r = self.nets.num_rotations
        rots = [rotation, (rotation + r // 2) % r] if primitive == GRASP else [rotation]
        q = self.nets.q_maps(np.asarray(hm, dtype=np.float32), rots, primitives=(primitive,))
        pred = q[primitive][:, int(pixel[0]), int(pixel[1])]
        target = torch.full_like(pred, float(label))
        loss = F.huber_loss(pred, target, delta=self.cfg.huber_delta, reduction="sum")
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        self.opt.step()
        self.nets.eval()
        return float(loss.item())

    # ------------------------------------------------------------------ rollout
    def _new_episode(self):
        seed = self.cfg.seed_start + self.episode
        check_training_seeds(seed, name="training scene seed")  # empty scenes skip one
        obs, info = self.env.reset(seed=seed)
        return obs, info

    def train(self, progress: bool = True) -> dict:
        from tqdm import tqdm

        cfg = self.cfg
        if cfg.threads:
            torch.set_num_threads(cfg.threads)
        t0 = time.perf_counter()
        failed = FailureMemory()  # the policy's memory of failed grasps, as at test time
        bar = tqdm(total=cfg.steps, initial=self.step, desc=f"train {cfg.variant}", unit="act",
                   disable=not progress)
        obs, info = self._new_episode()
        hm = obs["heightmap"]
        q = self.q_maps(hm)
        loss_r = float("nan")
        while self.step < cfg.steps:
            eps = self.epsilon(self.step)
            st = self._act_and_learn(hm, q, failed, eps)
            loss_r = self._replay_opposite(st, loss_r)
            self.step += 1
            self._log_step(st, eps, loss_r)
            if st.term or st.trunc:
                self._end_episode(st.info, t0)
                failed.forget()
                obs, info = self._new_episode()
                hm = obs["heightmap"]
                q = self.q_maps(hm)
            else:
                hm, q = st.hm2, st.q2
            bar.update()
            bar.set_postfix(gs=f"{np.mean(self.recent) if self.recent else 0:.2f}",
                            push=self.stats["pushes"], ep=self.episode, eps=f"{eps:.2f}")
        bar.close()
        return self._summary(self.close_run(self.step, t0))

    def _act_and_learn(self, hm, q, failed: FailureMemory, eps: float) -> _Step:
        """One action: choose it (ε-greedy over the masked Q maps), step the env, update the
        failure memory, label it (reward + γ·future) and backpropagate it; store it in replay."""
        cfg = self.cfg
        masks = candidate_masks(hm, failed)
        prim, k, pixel, _explored = self.choose(q, masks, eps)
        q_pred = float(q[prim][k, pixel[0], pixel[1]])
        obs2, _, term, trunc, info = self.env.step(action_of(prim, k, pixel,
                                                             self.nets.num_rotations))
        hm2 = obs2["heightmap"]
        ok = bool(info["grasp_success"])
        changed = scene_changed(hm, hm2, ok, cfg.change_height, cfg.change_pixels)
        reward = vpg_reward(prim, ok, changed, cfg.push_reward)
        if prim == GRASP and not ok:
            failed.remember(pixel)
        elif changed:
            failed.forget()
        q2 = self.q_maps(hm2) if not term else None
        future = 0.0
        if q2 is not None and changed:
            future = self.future_value(q2, candidate_masks(hm2, failed))
        label = reward + cfg.gamma * future
        loss_c = self.backprop(hm, prim, k, pixel, label)
        i = self.replay.add(heightmap=hm.astype(np.float16), primitive=prim, rotation=k,
                            pixel=pixel, reward=reward, label=label,
                            surprise=abs(q_pred - label))
        return _Step(prim, ok, changed, reward, label, q_pred, loss_c, i, term, trunc, info,
                     hm2, q2)

    def _replay_opposite(self, st: _Step, loss_r: float) -> float:
        """VPG's prioritized experience replay: replay_per_step samples of the opposite
        outcome; returns the last replay loss (loss_r if none was replayed)."""
        cfg = self.cfg
        prim, reward = st.prim, st.reward
        for _ in range(cfg.replay_per_step):
            opposite = (0.0 if reward > 0 else (1.0 if prim == GRASP else cfg.push_reward))
            j = sample_opposite(self.replay, prim, opposite, self.rng, cfg.replay_power)
            if j is None or j == st.index:
                continue
            d = self.replay.data
            with torch.no_grad():
                self.nets.eval()
                qj = self.nets.q_at(d["heightmap"][j].astype(np.float32), int(d["primitive"][j]),
                                    int(d["rotation"][j]), d["pixel"][j])
            loss_r = self.backprop(d["heightmap"][j].astype(np.float32), int(d["primitive"][j]),
                                   int(d["rotation"][j]), d["pixel"][j], float(d["label"][j]))
            d["surprise"][j] = abs(float(qj) - float(d["label"][j]))
        return loss_r

    def _log_step(self, st: _Step, eps: float, loss_r: float) -> None:
        """Counters, the 100-action windows and the step's TensorBoard scalars."""
        s, w = self.stats, self.writer
        if st.prim == GRASP:
            s["grasps"] += 1
            s["successes"] += int(st.ok)
            self.recent.append(st.ok)
        else:
            s["pushes"] += 1
            s["pushes_changed"] += int(st.changed)
            self.recent_push.append(st.changed)
        w.add_scalar("charts/epsilon", eps, self.step)
        w.add_scalar("charts/q_executed", st.q_pred, self.step)
        w.add_scalar("charts/label", st.label, self.step)
        w.add_scalar("charts/push", float(st.prim == PUSH), self.step)
        if self.recent:
            w.add_scalar("charts/grasp_success_100", float(np.mean(self.recent)), self.step)
        if self.recent_push:
            w.add_scalar("charts/push_changed_100", float(np.mean(self.recent_push)), self.step)
        w.add_scalar("losses/huber_current", st.loss_c, self.step)
        if np.isfinite(loss_r):
            w.add_scalar("losses/huber_replay", loss_r, self.step)

    def _end_episode(self, info: dict, t0: float) -> None:
        """Count the finished episode; checkpoint when one is due."""
        s, w, cfg = self.stats, self.writer, self.cfg
        self.episode += 1
        s["episodes"] += 1
        s["episodes_cleared"] += int(info["is_success"])
        w.add_scalar("charts/episode_cleared", float(info["is_success"]), self.step)
        w.add_scalar("charts/episode_actions", info["actions"], self.step)
        if self.step < cfg.steps and self.checkpoint_due(self.step, cfg.checkpoint_every):
            self.save_checkpoint(wall=self.elapsed(t0))

    def _summary(self, wall: float) -> dict:
        s, recent = self.stats, self.recent
        return {"steps": self.step, "episodes": self.episode, "wall_s": wall,
                "resumes": self.resumes,
                "train_grasps": s["grasps"], "train_pushes": s["pushes"],
                "train_grasp_success": s["successes"] / max(s["grasps"], 1),
                "train_grasp_success_last100": float(np.mean(recent)) if recent else None,
                "train_push_changed_fraction": s["pushes_changed"] / max(s["pushes"], 1),
                "train_episodes_finished": s["episodes"],
                "train_episodes_cleared": s["episodes_cleared"]}


def run_vpg_training(cfg: VPGTrainConfig, out, run_dir, resume: bool = False, command: str = "",
                     progress: bool = True) -> dict:
    """Train one variant; write `out` (safetensors) and its model card; return the card."""
    from pushgrasp.weights import save_weights

    trainer = VPGTrainer(cfg, run_dir)
    if resume:
        trainer.load_checkpoint()
    metrics = trainer.train(progress=progress)
    nets = trainer.nets
    card = {
        "name": cfg.variant,
        "architecture": "VPGNets: push and grasp QTrunk FCNs (depth only, 16 rotations)",
        "baseline": "VPG, Zeng et al. 2018 (Learning Synergies between Pushing and Grasping "
                    "with Self-supervised Deep RL), re-implemented in this simulator",
        "deviations": [
            "small conv trunk from scratch instead of ImageNet DenseNet-121 (no weights offline, "
            "CPU budget)",
            "depth heightmap only (the observation has no colour)",
            "exploration draws primitive, pixel and rotation at random with probability ε "
            "(VPG: primitive only)",
            "candidate pixels: grasps on block pixels, pushes within 4 cm of a block",
            "change threshold 48 changed pixels > 1 cm (VPG's 300 at 2 mm, same area)",
            f"optimizer {cfg.optimizer} lr {cfg.lr} (VPG: SGD lr 1e-4, momentum 0.9)",
            "no test-time learning; failed grasp neighbourhoods avoided until the scene changes",
        ] + (["grasp-only: never pushes"] if cfg.grasp_only else []),
        "parameters": int(sum(p.numel() for p in nets.parameters())),
        "vpg_train_config": dataclasses.asdict(cfg),
        "sim_config": dataclasses.asdict(cfg.sim()),
        "data": f"online self-supervised interaction, training seeds "
                f"[{cfg.seed_start}, {cfg.seed_start + trainer.episode}] with "
                f"{cfg.num_objects} blocks",
        "seed_range": [cfg.seed_start, cfg.seed_start + trainer.episode],
        "steps": metrics["steps"], "wall_s": metrics["wall_s"], "resumes": metrics["resumes"],
        "budget": f"{metrics['steps']} actions (VPG's budget: 2500)",
        "metrics": {"training": metrics}, "command": command, "run_dir": str(run_dir),
        "torch_threads": cfg.threads,
    }
    save_weights(nets, out, card=card)
    return card
