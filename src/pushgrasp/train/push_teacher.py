"""Stage 3a: start the push agent from a lookahead teacher's labels, before push RL.

R_push (Eq. 3) scores one executed direction per push, three grasps later, so push RL on a CPU
budget sees a few hundred noisy rewards for a 2-D action: the shipped push agent's directions
opened tight clusters barely better than chance. This stage gives the push nets a start.

Training scenes (seeds from ``seed_start``) are played by the full system with the frozen grasp
agent. Wherever the gate pushes, the teacher tries ``directions`` evenly spaced directions, each
on a copy of the simulator (the gate's own start pixel and edge rule), and labels direction k
with r_k = (proposals of the grasp agent, up to ``candidates`` distinct ones, that pass the gate
after the push) / candidates, or 0 if a block left the table. The best direction is executed, so
later pushes are labelled on the scenes a good push agent reaches.

The push critic then regresses r_k for every labelled direction and the actor ascends the
critic (TD3's update with γ = 0 on a fixed dataset), with the patch rotated by 0°, 90°, 180° and
270° and φ with it. The teacher needs the simulator, so it is a training signal only; the policy
that comes out sees the heightmap patch alone, and push RL refines it on R_push as the paper
trains it (``PushRLConfig.init``).
"""

from __future__ import annotations

import copy
import dataclasses
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from pushgrasp.config import (
    DEFAULT_THRESHOLD,
    ConfigError,
    SimConfig,
    check_training_family,
    check_training_seeds,
    training_sim,
)


@dataclass
class PushTeacherConfig:
    episodes: int = 80
    """Training scenes to play (each push in them is labelled)."""
    directions: int = 8
    """Directions the teacher tries per push, evenly spaced over 360°."""
    candidates: int = 12
    """Distinct grasp proposals counted after each trial push (the gate's own GATE_ALTERNATIVES)."""
    threshold: float = DEFAULT_THRESHOLD
    seed_start: int = 800_000
    """First training scene seed; the run's seeds stay below VALIDATION_SEED_START."""
    seed: int = 0
    objects: int = 25
    scene_family: str = "mixture"
    mixture_weights: tuple[float, ...] | None = None
    camera: str = "exact"
    label: str = "gate"
    """What scores a trial push: "gate", the share of proposals that pass the gate afterwards;
    "grasp", whether the full system's next grasp there (its gate's best passing proposal,
    executed on the copy) succeeds: R_push (Eq. 3) over one grasp instead of three (or over
    `grasps`)."""
    grasps: int = 1
    """With the "grasp" label: the label is the share of up to this many gate-chosen grasps in a
    row that hold after the push, stopping at the first that fails or where none passes (1: the
    next grasp alone; 3: Eq. 3's horizon). More than one rewards a push that frees several."""
    pixels: int = 1
    """Pixels each push is labelled from: the proposed one and the next pixels − 1 distinct
    proposals of the grasp agent (each its own labelled patch); the best of all is executed.
    More than one teaches the critic where to push (the full system's ``push_pixels``)."""
    randomize_physics: bool = True
    """Label under per-episode randomised physics, like every other stage."""
    epochs: int = 40
    """Passes over the rotated labels. At 12 the actor reached 0.13 of a best 0.27 on its own
    training labels; at 40 it reached 0.18 on labels of other training seeds (docs/training.md)."""
    batch_size: int = 64
    actor_lr: float = 3e-4
    critic_lr: float = 1e-3
    threads: int = 1

    def sim(self) -> SimConfig:
        return training_sim(self.objects, self.scene_family, self.camera, self.randomize_physics,
                            self.mixture_weights)

    def validate(self):
        if self.episodes <= 0 or self.directions < 2 or self.candidates <= 0:
            raise ConfigError("push teacher: episodes and candidates must be positive, "
                              f"directions ≥ 2 (got {self.episodes}, {self.candidates}, "
                              f"{self.directions})")
        if self.label not in ("gate", "grasp"):
            raise ConfigError(f"push teacher: label must be 'gate' or 'grasp', got {self.label!r}")
        if self.grasps < 1 or self.pixels < 1:
            raise ConfigError(f"push teacher: grasps and pixels must be ≥ 1, got {self.grasps}, "
                              f"{self.pixels}")
        if self.epochs <= 0 or self.batch_size <= 0:
            raise ConfigError("push teacher: epochs and batch_size must be positive")
        check_training_seeds(self.seed_start, self.episodes)
        check_training_family(self.scene_family)
        return self


def teacher_directions(directions: int) -> np.ndarray:
    """The teacher's candidate φ: `directions` evenly spaced yaws in (−π, π]."""
    return np.angle(np.exp(2j * np.pi * np.arange(directions) / directions))


def passing_proposals(grasp, hm: np.ndarray, threshold: float, candidates: int) -> int:
    """Distinct proposals of the grasp agent on hm that pass the gate (its memory untouched)."""
    from pushgrasp.agents.system import further_proposals, passes_gate

    return sum(passes_gate(d, threshold) for d in further_proposals(grasp, hm, [], candidates))


def next_grasp_holds(trial, grasp, hm: np.ndarray, info: dict, cfg: PushTeacherConfig) -> float:
    """1.0 if a gate-like grasp on hm (the first proposal if it passes, else the passing one of
    highest Q among up to cfg.candidates, face alignment trusted as the full system trusts it)
    succeeds when executed on `trial` without losing a block, else 0.0 (also when none passes).
    With cfg.grasps > 1, the share of that many such grasps in a row that hold, each on the
    heightmap the last left, stopping at the first failure. The full system's own best
    response holds its alternatives to max(τ, ALTERNATIVE_THRESHOLD); this label holds them to
    τ, as the shipped agent's labels did."""
    from pushgrasp.agents.base import make_action
    from pushgrasp.agents.system import further_proposals, passes_gate

    held = 0
    for _ in range(cfg.grasps):
        proposals = list(further_proposals(grasp, hm, [], cfg.candidates))
        passing = [d for d in proposals if passes_gate(d, cfg.threshold, trust_aligned=True)]
        if not passing:
            break
        d = passing[0] if passing[0] is proposals[0] else max(passing, key=lambda d: d.q)
        obs, _, term, trunc, after = trial.step(make_action(0, d.pixel, d.theta))
        if not (after["successes"] > info["successes"] and after["lost"] == info["lost"]):
            break
        held, hm, info = held + 1, obs["heightmap"], after
        if term or trunc:
            break
    return held / cfg.grasps


def label_push(env, obs, info, pixel, grasp, cfg: PushTeacherConfig):
    """(φ_k, r_k, action_k) for every teacher direction k of a push from `pixel`: each is
    executed on a copy of env and scored by cfg.label (0 if a block left the table)."""
    from pushgrasp.agents.base import make_action
    from pushgrasp.agents.system import keep_on_table, push_start

    phis = teacher_directions(cfg.directions)
    rewards, actions = np.zeros(len(phis)), []
    for k, phi in enumerate(phis):
        turned = keep_on_table(pixel, float(phi), env.sim_cfg, np.asarray(obs["heightmap"]))
        action = make_action(1, push_start(np.asarray(obs["heightmap"]), pixel, turned), turned)
        trial = copy.deepcopy(env)
        actions.append(action)
        after, _, term, trunc, after_info = trial.step(action)
        if cfg.label == "grasp" and (term or trunc):
            continue  # the push ended the episode: no grasp follows it, the label stays 0
        if after_info["lost"] == info["lost"]:
            rewards[k] = (next_grasp_holds(trial, grasp, after["heightmap"], after_info, cfg)
                          if cfg.label == "grasp" else
                          passing_proposals(grasp, after["heightmap"], cfg.threshold,
                                            cfg.candidates) / cfg.candidates)
    return phis, rewards, actions


def push_sources(grasp, hm: np.ndarray, decision: dict, pixels: int) -> list:
    """(pixel, patch) of the gate's proposed push and of the next pixels − 1 distinct proposals
    of the grasp agent on hm (its memory untouched): where the teacher tries pushes from."""
    from pushgrasp.agents.system import further_proposals

    offered = [tuple(int(x) for x in decision["pixel"])]
    return [(decision["pixel"], decision["patch"])] + [
        (d.pixel, d.patch) for d in further_proposals(grasp, hm, offered, pixels - 1)]


def teacher_push(env, obs, info, grasp, decision: dict, cfg: PushTeacherConfig):
    """The teacher at one push of the gate: every direction from each of push_sources' pixels
    labelled on copies of env (label_push). Returns the labelled rows, (patch, φ_k, r_k) per
    pixel, and the action to execute: the best-scoring push, the first on a tie."""
    rows, best, action = [], -1.0, None
    for pixel, patch in push_sources(grasp, obs["heightmap"], decision, cfg.pixels):
        phi, r, actions = label_push(env, obs, info, pixel, grasp, cfg)
        rows.append((np.asarray(patch, np.float32), phi, r))
        if r.max() > best:
            best, action = float(r.max()), actions[int(np.argmax(r))]
    return rows, action


def collect_labels(cfg: PushTeacherConfig, grasp_policy, progress: bool = True) -> dict:
    """Play cfg.episodes training scenes with the full system, the teacher choosing every push;
    return the labels: patch (N, P, P) float32, phi (N, K), reward (N, K), seed (N,)."""
    from tqdm import tqdm

    from pushgrasp.agents.system import FullSystemPolicy
    from pushgrasp.env import ClutterEnv
    from pushgrasp.models.push import PushNets

    env = ClutterEnv(sim=cfg.sim())
    system = FullSystemPolicy(grasp_policy, PushNets().eval(), cfg.threshold)
    patches, phis, rewards, seeds = [], [], [], []
    bar = tqdm(range(cfg.episodes), desc="push teacher", unit="ep", disable=not progress)
    for e in bar:
        seed = cfg.seed_start + e
        system.reset(seed)
        obs, info = env.reset(seed=seed)
        done = not info["blocks"]["ids"].size
        while not done:
            action = system.act(obs, info)
            d = system.last_decision
            if d["choice"] == "push":
                rows, action = teacher_push(env, obs, info, system.grasp, d, cfg)
                for patch, phi, r in rows:
                    patches.append(patch)
                    phis.append(phi)
                    rewards.append(r)
                    seeds.append(seed)
                d["phi"] = float(action["angle"][0])
            obs, _, term, trunc, info = env.step(action)
            done = term or trunc
        bar.set_postfix(pushes=len(patches))
    bar.close()
    p = np.stack(patches) if patches else np.zeros((0, 24, 24), np.float32)
    k = cfg.directions
    return {"patch": p, "phi": np.asarray(phis, np.float64).reshape(-1, k),
            "reward": np.asarray(rewards, np.float64).reshape(-1, k),
            "seed": np.asarray(seeds, np.int64)}


def rotated(labels: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every (patch, code, reward) pair of the labels under the four quarter turns: rotating the
    patch by np.rot90 k times is the world turned by k·90°, so φ becomes φ + k·π/2
    (geometry.direction_in_pixels)."""
    from pushgrasp.geometry import encode_push_angle

    patches, codes, rewards = [], [], []
    n, kdir = labels["reward"].shape
    for turn in range(4):
        p = np.rot90(labels["patch"], turn, axes=(1, 2))
        phi = labels["phi"] + turn * np.pi / 2
        patches.append(np.repeat(p, kdir, axis=0))
        codes.append(encode_push_angle(phi).reshape(-1, 2))
        rewards.append(labels["reward"].reshape(-1))
    return (np.concatenate(patches).astype(np.float32), np.concatenate(codes).astype(np.float32),
            np.concatenate(rewards).astype(np.float32))


def fit_push_nets(nets, labels: dict, cfg: PushTeacherConfig) -> dict:
    """Train nets (PushNets) on the labels: TD3 with γ = 0 over the fixed, rotated dataset.
    Returns the last epoch's mean critic loss and the mean critic value of the actor's φ."""
    from pushgrasp.models.grasp import normalize_heights
    from pushgrasp.train.td3 import TD3, AngleBatch, TD3Config

    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    patch, code, reward = rotated(labels)
    if not len(reward):
        return {"critic_loss": None, "pairs": 0}
    x = normalize_heights(patch)[:, None]
    code_t, reward_t = torch.as_tensor(code), torch.as_tensor(reward)
    td3 = TD3(nets.actor, nets.critic, TD3Config(actor_lr=cfg.actor_lr, critic_lr=cfg.critic_lr,
                                                 bc_weight=0.0, policy_delay=2))
    nets.train()
    losses = []
    for _ in range(cfg.epochs):
        order = rng.permutation(len(reward))
        losses = []
        for start in range(0, len(order), cfg.batch_size):
            idx = torch.as_tensor(order[start:start + cfg.batch_size])
            b = AngleBatch(x[idx], code_t[idx], reward_t[idx], x[idx], torch.ones(len(idx)))
            losses.append(td3.update(b)["critic_loss"])
    nets.eval()
    with torch.no_grad():
        q = nets.critic.q1(x, nets.actor(x)).mean().item()
    return {"critic_loss": float(np.mean(losses)), "actor_q": q, "pairs": int(len(reward))}


def parse_source(text: str) -> tuple[str, int, int]:
    """A label source FAMILY:EPISODES[:SEED_START] (the CLI's --label) as (family, episodes,
    seed_start); the seed start defaults to PushTeacherConfig's."""
    parts = text.split(":")
    try:
        if len(parts) not in (2, 3):
            raise ValueError
        start = int(parts[2]) if len(parts) == 3 else PushTeacherConfig.seed_start
        return parts[0], int(parts[1]), start
    except ValueError:
        raise ConfigError(f"--label must be FAMILY:EPISODES[:SEED_START], got {text!r}") from None


def _source_labels(cfg: PushTeacherConfig, grasp_weights: str, run: Path, progress: bool) -> dict:
    """One source's labels, kept in run/ as labels.npz and reused when the stage is rerun with
    the same labelling config and grasp weights (labelling is deterministic per seed). The
    weights are known by their SHA-256, not their path: retrained weights at the same path are
    labelled anew, and a moved checkout keeps its labels."""
    import json

    from pushgrasp.agents.grasp import DualBranchGraspPolicy
    from pushgrasp.weights import sha256_file

    run.mkdir(parents=True, exist_ok=True)
    stored, labels_path = run / "labels.json", run / "labels.npz"
    fit_fields = ("epochs", "batch_size", "actor_lr", "critic_lr", "threads")
    labelling = {k: v for k, v in dataclasses.asdict(cfg).items() if k not in fit_fields}
    for later in ("grasps", "pixels"):  # fields that came later: at their defaults, labels
        if labelling[later] == 1:       # made before them keep their key
            del labelling[later]
    record = json.dumps({"config": labelling, "grasp_weights_sha256": sha256_file(grasp_weights)},
                        sort_keys=True)
    if labels_path.exists() and stored.exists() and stored.read_text() == record:
        with np.load(labels_path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    labels = collect_labels(cfg, DualBranchGraspPolicy(weights=grasp_weights), progress=progress)
    partial = run / "labels.partial.npz"
    np.savez_compressed(partial, **labels)
    os.replace(partial, labels_path)  # a stopped run never leaves half a file
    stored.write_text(record)
    return labels


def _label_summary(r: np.ndarray, cfg: PushTeacherConfig) -> dict:
    """The card's record of one source's labels (mixture weights for a mixture source only)."""
    mixture = cfg.sim().mixture_weights if cfg.scene_family == "mixture" else None
    return {"family": cfg.scene_family, "mixture_weights": mixture,
            "pushes": int(len(r)),
            "seeds": [cfg.seed_start, cfg.seed_start + cfg.episodes],
            "mean_best_reward": float(r.max(1).mean()) if len(r) else None,
            "mean_reward": float(r.mean()) if len(r) else None,
            "no_direction_helps": int((r.max(1) == 0).sum()) if len(r) else 0}


def _label_words(cfg: PushTeacherConfig) -> str:
    """What the labels score, in words, for the card."""
    if cfg.label == "gate":
        return "the proposals that pass the gate"
    if cfg.grasps == 1:
        return "whether the next grasp holds"
    return f"the share of the next {cfg.grasps} grasps that hold"


def run_push_teacher(grasp_weights: str, out: str, cfg: PushTeacherConfig, run_dir: str,
                     command: str = "", progress: bool = True,
                     sources: list[tuple[str, int, int]] | None = None) -> dict:
    """Label pushes against the grasp agent in grasp_weights, fit push nets, write out + model
    card. sources, (family, episodes, seed_start) each, label several families into one fit
    (cfg's own family, episodes and seed start when None; cfg's mixture weights apply to a
    mixture source only); each is kept in its own folder of
    run_dir and reused when rerun with the same config (the fit alone takes minutes)."""
    from pushgrasp.models.push import PushNets
    from pushgrasp.weights import load_card, save_weights

    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    if sources is None:
        cfgs, runs = [cfg.validate()], [Path(run_dir)]
    else:
        cfgs = [dataclasses.replace(cfg, scene_family=f, episodes=n, seed_start=s,
                                    mixture_weights=cfg.mixture_weights if f == "mixture"
                                    else None).validate() for f, n, s in sources]
        runs = [Path(run_dir) / f"{c.scene_family}-{c.seed_start}-{c.episodes}" for c in cfgs]
    t0 = time.perf_counter()
    parts = [_source_labels(c, grasp_weights, r, progress) for c, r in zip(cfgs, runs)]
    labels = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    collect_s = time.perf_counter() - t0
    torch.manual_seed(cfg.seed)
    nets = PushNets()
    fit = fit_push_nets(nets, labels, cfg)
    data = _label_summary(labels["reward"], cfgs[0])
    if sources is not None:
        data = {k: v for k, v in data.items() if k not in ("family", "seeds", "mixture_weights")}
        data["sources"] = [_label_summary(p["reward"], c) for p, c in zip(parts, cfgs)]
    card = {
        "name": "push_teacher",
        "architecture": "PushNets (AngleActor → [sinφ, cosφ] + twin AngleCritic)",
        "stage": "push agent fitted to a lookahead teacher's labels (stage 3a, ours): TD3 "
                 "with γ = 0 on " + _label_words(cfg)
                 + f" after each of {cfg.directions} trial directions"
                 + (f" from each of {cfg.pixels} proposals' pixels" if cfg.pixels > 1 else ""),
        "parameters": int(sum(p.numel() for p in nets.parameters())),
        "grasp_weights": grasp_weights, "grasp_card": load_card(grasp_weights) or None,
        "push_teacher_config": dataclasses.asdict(cfg),
        "sim_config": dataclasses.asdict(cfgs[0].sim()),
        "data": data, "metrics": {"fit": fit}, "wall_s": time.perf_counter() - t0,
        "label_s": collect_s, "command": command, "run_dir": run_dir,
    }
    save_weights(nets, out, card=card)
    return card
