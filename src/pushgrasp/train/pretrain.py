"""Stage 2 (paper §2.4): supervised pretraining of the grasp networks on the oracle dataset.

* Position: cross-entropy over the pixels of each heightmap with the oracle pixel as the class.
  The target is a Gaussian (σ = ``label_sigma`` px, 1 px by default) around the oracle pixel
  rather than a one-hot, since a grasp a pixel off the centre is as good; the softmax runs over
  occupied pixels only (the policy never grasps the empty table either). A small calibration
  term (weight ``calib_weight``) makes ``sigmoid(score)`` meaningful for RL: BCE towards 1 at the
  oracle pixel and towards ``calib_negative`` = 0.5 at random occupied pixels ≥ 3 px away.
* Angle actor: MSE between the raw output and [sin2θ, cos2θ] of the oracle yaw, on patches
  cropped at the oracle pixel jittered by ±1 px.
* Angle critic (our addition, so that Q is meaningful before RL and for the push gate): both
  heads regress, with MSE, Q(patch, code(θ_oracle + Δ)) towards
  max(exp(−(Δ/σ_Δ)²), R_ang-failure(θ_oracle + Δ)), Δ = 0 for a quarter of the batch and
  U(−π/2, π/2) otherwise, σ_Δ = ``critic_sigma`` (0.3 rad ≈ 17°): a prior — the oracle angle
  succeeds, far-off angles get the occlusion-shaped failure value. TD3 then refines it.
* Blocked states (the dataset's ``blocked_*``: the oracle found no antipodal grasp, and tried a
  fallback): ``blocked_batch`` of them join each step, and both critic heads regress Q at the
  fallback pixel (±1 px), at the fallback yaw for a quarter of them and a uniform yaw otherwise,
  towards the failure value R_ang(False), with weight ``blocked_weight``. Without them the
  critic never sees a scene where no grasp holds, and the gate has no reason to push there.
* Augmentation: the 8 symmetries of the square (rotations by 90° and mirror images) applied to
  heightmap, pixel and yaw together.

Held-out split: the last ``val_fraction`` of the scene seeds. Reported: losses, mean pixel error
(px), fraction within 2 px, mean angle error (deg, mod π) and the same mod π/2.
"""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch.nn import functional as F

from pushgrasp.config import OCCUPIED_HEIGHT, PATCH_SIZE, ConfigError, SimConfig
from pushgrasp.geometry import encode_grasp_angle, wrap_half_turn
from pushgrasp.models.grasp import GraspNets, normalize_heights
from pushgrasp.rewards import angle_reward


@dataclass
class PretrainConfig:
    epochs: int = 8
    batch_size: int = 32
    lr: float = 1e-3
    weight_decay: float = 1e-5
    label_sigma: float = 1.0
    """Std (px) of the Gaussian target around the oracle pixel."""
    calib_weight: float = 0.1
    calib_negative: float = 0.5
    critic_sigma: float = 0.3
    blocked_batch: int = 16
    """Blocked states per step (0: none; a dataset without them trains as before)."""
    blocked_weight: float = 1.0
    """Weight of the blocked states' critic loss beside the labelled examples' critic loss."""
    val_fraction: float = 0.1
    augment: bool = True
    threads: int = 1
    """Torch threads; 1 is fastest when other processes share the 2 cores."""
    seed: int = 0

    def validate(self):
        if self.epochs < 0 or self.batch_size <= 0 or self.lr <= 0:
            raise ConfigError("pretrain: epochs must be ≥ 0, batch_size and lr positive")
        if not 0 <= self.val_fraction < 1:
            raise ConfigError(f"val_fraction must be in [0, 1), got {self.val_fraction}")
        if self.blocked_batch < 0 or self.blocked_weight < 0:
            raise ConfigError("pretrain: blocked_batch and blocked_weight must be ≥ 0, got "
                              f"{self.blocked_batch} and {self.blocked_weight}")
        return self


# --------------------------------------------------------------------------- augmentation
def d4_transform(hm: np.ndarray, pixel: np.ndarray, yaw: np.ndarray, k: int, flip: bool):
    """Apply flip (mirror columns: world x → −x) then k CCW quarter turns to a batch.

    hm (B, n, n), pixel (B, 2), yaw (B,) → transformed copies. A CCW quarter turn of the image
    is a CCW quarter turn of the world (x right, y up), so θ → θ + π/2; a column mirror maps
    θ → −θ (mod π).
    """
    n = hm.shape[-1]
    p, y = pixel.astype(np.int64).copy(), yaw.astype(np.float64).copy()
    if flip:
        hm = hm[..., ::-1]
        p[:, 1] = n - 1 - p[:, 1]
        y = -y
    for _ in range(k % 4):
        hm = np.rot90(hm, 1, axes=(-2, -1))
        p = np.stack([n - 1 - p[:, 1], p[:, 0]], axis=1)
        y = y + np.pi / 2
    return np.ascontiguousarray(hm), p, wrap_half_turn(y)


def crop_batch(hm: torch.Tensor, pixel: np.ndarray, size: int = PATCH_SIZE) -> torch.Tensor:
    """(B, n, n) tensor → (B, 1, size, size) patches centred as geometry.crop_patch does."""
    half = size // 2
    padded = F.pad(hm, (half, half, half, half))
    out = torch.stack([padded[i, r:r + size, c:c + size] for i, (r, c) in enumerate(pixel)])
    return out[:, None]


def gaussian_targets(pixel: np.ndarray, n: int, sigma: float) -> torch.Tensor:
    rr = torch.arange(n, dtype=torch.float32)
    r = torch.as_tensor(pixel[:, 0], dtype=torch.float32)[:, None]
    c = torch.as_tensor(pixel[:, 1], dtype=torch.float32)[:, None]
    gr = torch.exp(-0.5 * ((rr[None] - r) / sigma) ** 2)
    gc = torch.exp(-0.5 * ((rr[None] - c) / sigma) ** 2)
    return gr[:, :, None] * gc[:, None, :]


# --------------------------------------------------------------------------- losses
def position_loss(nets: GraspNets, hm: torch.Tensor, pixel: np.ndarray, cfg: PretrainConfig,
                  rng: np.random.Generator):
    """Masked soft cross-entropy + calibration BCE; returns (loss, scores)."""
    b, n, _ = hm.shape
    scores = nets.position(normalize_heights(hm)[:, None])
    occupied = hm > OCCUPIED_HEIGHT
    occupied[torch.arange(b), pixel[:, 0], pixel[:, 1]] = True
    target = gaussian_targets(pixel, n, cfg.label_sigma) * occupied
    target = target / target.sum(dim=(1, 2), keepdim=True)
    logits = scores.masked_fill(~occupied, -1e4).reshape(b, -1)
    ce = -(target.reshape(b, -1) * F.log_softmax(logits, dim=1)).sum(1).mean()
    loss = ce
    if cfg.calib_weight > 0:
        pos = scores[torch.arange(b), pixel[:, 0], pixel[:, 1]]
        negs, neg_idx = [], []
        occ = occupied.numpy()
        for i in range(b):
            cand = np.argwhere(occ[i])
            far = cand[np.abs(cand - pixel[i]).max(axis=1) >= 3]
            if len(far):
                j = far[rng.integers(len(far))]
                neg_idx.append(i)
                negs.append(scores[i, j[0], j[1]])
        bce = F.binary_cross_entropy_with_logits(pos, torch.ones_like(pos))
        if negs:
            negs = torch.stack(negs)
            bce = bce + F.binary_cross_entropy_with_logits(
                negs, torch.full_like(negs, cfg.calib_negative))
        loss = loss + cfg.calib_weight * bce
    return loss, ce, scores


def blocked_critic_loss(nets: GraspNets, hm: torch.Tensor, pixel: np.ndarray, yaw: np.ndarray,
                        rng: np.random.Generator, jitter: int = 1):
    """Critic MSE towards R_ang(False) where no grasp holds (the module docstring)."""
    b, n, _ = hm.shape
    p = np.clip(pixel + rng.integers(-jitter, jitter + 1, size=pixel.shape), 0, n - 1)
    theta = rng.uniform(-np.pi / 2, np.pi / 2, size=b)
    keep = rng.uniform(size=b) < 0.25
    theta[keep] = yaw[keep]
    hm_np = hm.numpy()
    fail = np.array([angle_reward(False, hm_np[i], p[i], theta[i]) for i in range(b)])
    patch = normalize_heights(crop_batch(hm, p))
    q1, q2 = nets.critic(patch, torch.as_tensor(encode_grasp_angle(theta), dtype=torch.float32))
    qt = torch.as_tensor(fail, dtype=torch.float32)
    return F.mse_loss(q1, qt) + F.mse_loss(q2, qt)


def angle_losses(nets: GraspNets, hm: torch.Tensor, pixel: np.ndarray, yaw: np.ndarray,
                 cfg: PretrainConfig, rng: np.random.Generator, jitter: int = 1):
    """Actor MSE to the oracle code and critic prior regression; returns (actor, critic)."""
    b, n, _ = hm.shape
    p = pixel + (rng.integers(-jitter, jitter + 1, size=pixel.shape) if jitter else 0)
    p = np.clip(p, 0, n - 1)
    patch = normalize_heights(crop_batch(hm, p))
    target = torch.as_tensor(encode_grasp_angle(yaw), dtype=torch.float32)
    actor = F.mse_loss(nets.actor.raw(patch), target)
    delta = rng.uniform(-np.pi / 2, np.pi / 2, size=b)
    delta[rng.uniform(size=b) < 0.25] = 0.0
    theta = yaw + delta
    hm_np = hm.numpy()
    fail = np.array([angle_reward(False, hm_np[i], p[i], theta[i]) for i in range(b)])
    q_target = np.maximum(np.exp(-(delta / cfg.critic_sigma) ** 2), fail)
    code = torch.as_tensor(encode_grasp_angle(theta), dtype=torch.float32)
    q1, q2 = nets.critic(patch, code)
    qt = torch.as_tensor(q_target, dtype=torch.float32)
    critic = F.mse_loss(q1, qt) + F.mse_loss(q2, qt)
    return actor, critic


@torch.no_grad()
def evaluate_split(nets: GraspNets, data: dict, idx: np.ndarray, cfg: PretrainConfig,
                   batch: int = 64) -> dict:
    rng = np.random.default_rng(123)
    nets.eval()
    errs, ang, ang4, ce_sum, act_sum, cri_sum, k = [], [], [], 0.0, 0.0, 0.0, 0
    for s in range(0, len(idx), batch):
        j = idx[s:s + batch]
        hm = torch.as_tensor(data["heightmap"][j])
        pix, yaw = data["pixel"][j].astype(np.int64), data["yaw"][j].astype(np.float64)
        _, ce, scores = position_loss(nets, hm, pix, dataclasses.replace(cfg, calib_weight=0), rng)
        a_loss, c_loss = angle_losses(nets, hm, pix, yaw, cfg, rng, jitter=0)
        ce_sum += float(ce) * len(j)
        act_sum += float(a_loss) * len(j)
        cri_sum += float(c_loss) * len(j)
        k += len(j)
        masked = scores.masked_fill(hm <= OCCUPIED_HEIGHT, -1e4).reshape(len(j), -1)
        flat = masked.argmax(1).numpy()
        pred = np.stack(np.unravel_index(flat, hm.shape[1:]), axis=1)
        errs.extend(np.linalg.norm(pred - pix, axis=1))
        patch = normalize_heights(crop_batch(hm, pix))
        code = nets.actor(patch).numpy()
        th = np.arctan2(code[:, 0], code[:, 1]) / 2
        d = np.abs(wrap_half_turn(th - yaw))
        ang.extend(np.degrees(d))
        ang4.extend(np.degrees(np.minimum(d, np.pi / 2 - d)))
    nets.train()
    errs = np.asarray(errs)
    return {"position_ce": ce_sum / k, "actor_mse": act_sum / k, "critic_mse": cri_sum / k,
            "pixel_error_px": float(errs.mean()), "pixel_within_2px": float((errs <= 2).mean()),
            "angle_error_deg": float(np.mean(ang)),
            "angle_error_mod90_deg": float(np.mean(ang4)), "examples": int(k)}


def split_by_seed(seeds: np.ndarray, val_fraction: float):
    uniq = np.unique(seeds)
    n_val = round(len(uniq) * val_fraction)
    val_seeds = uniq[len(uniq) - n_val:] if n_val else uniq[:0]
    val = np.isin(seeds, val_seeds)
    return np.flatnonzero(~val), np.flatnonzero(val)


def _save_checkpoint(ckpt, nets, opt, sched, rng, epoch: int, step: int, history: list,
                     wall_s: float, resumes: int) -> None:
    """End-of-epoch checkpoint (train/checkpoint.py), one unit."""
    from pushgrasp.train.checkpoint import rng_state

    ckpt.commit(epoch, nets, {"trainer": "pretrain", "opt": opt.state_dict(),
                              "sched": sched.state_dict(), "epoch": epoch, "step": step,
                              "history": history, "wall_s": wall_s, "resumes": resumes,
                              "rng": rng_state(rng)})


def _load_checkpoint(ckpt, nets, opt, sched, rng) -> tuple[int, int, list, float, int]:
    """(epoch, step, history, wall_s, resumes) of the newest complete checkpoint."""
    from pushgrasp.train.checkpoint import load_optimizer, restore_rng

    ck = ckpt.load(nets)
    load_optimizer(opt, ck["opt"], "opt")
    load_optimizer(sched, ck["sched"], "sched")
    restore_rng(rng, ck["rng"])
    return (int(ck["epoch"]), int(ck["step"]), list(ck["history"]), float(ck["wall_s"]),
            int(ck["resumes"]) + 1)


def _batch_loss(nets: GraspNets, data: dict, j, cfg: PretrainConfig, rng):
    """(loss, position CE, actor loss, critic loss) of the examples j, augmented, plus the
    blocked-state critic term on a batch of blocked states."""
    hm, pix, yaw = data["heightmap"][j], data["pixel"][j], data["yaw"][j]
    if cfg.augment:
        hm, pix, yaw = d4_transform(hm, pix, yaw, int(rng.integers(4)),
                                    bool(rng.integers(2)))
    hm_t = torch.as_tensor(hm)
    pix = pix.astype(np.int64)
    p_loss, ce, _ = position_loss(nets, hm_t, pix, cfg, rng)
    a_loss, c_loss = angle_losses(nets, hm_t, pix, np.asarray(yaw, np.float64), cfg, rng)
    loss = p_loss + a_loss + c_loss
    n_blocked = len(data.get("blocked_yaw", ()))
    if n_blocked and cfg.blocked_batch > 0:
        jb = np.sort(rng.choice(n_blocked, size=min(cfg.blocked_batch, n_blocked),
                                replace=False))
        bh, bp, by = (data[k][jb] for k in ("blocked_heightmap", "blocked_pixel",
                                            "blocked_yaw"))
        if cfg.augment:
            bh, bp, by = d4_transform(bh, bp, by, int(rng.integers(4)),
                                      bool(rng.integers(2)))
        loss = loss + cfg.blocked_weight * blocked_critic_loss(
            nets, torch.as_tensor(bh), bp.astype(np.int64), np.asarray(by, np.float64),
            rng)
    return loss, ce, a_loss, c_loss


def _validate(nets, data, val_idx, cfg, writer, step: int, log, epoch: int) -> dict:
    """The held-out metrics after an epoch, logged."""
    val = evaluate_split(nets, data, val_idx, cfg)
    if writer is not None:
        for k, v in val.items():
            writer.add_scalar(f"val/{k}", v, step)
    log(f"epoch {epoch + 1}: " + json.dumps({k: round(v, 4) for k, v in val.items()}))
    return val


def pretrain(data: dict, cfg: PretrainConfig, nets: GraspNets | None = None, writer=None,
             progress: bool = True, log=print, checkpoint_dir=None,
             resume: bool = False) -> tuple[GraspNets, dict]:
    """Train nets (fresh by default) on a dataset from collect.load_dataset; returns
    (nets, metrics with train/val entries). With checkpoint_dir, a checkpoint is written after
    every epoch and resume=True continues from the last one."""
    from tqdm import tqdm

    cfg.validate()
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    nets = nets or GraspNets()
    nets.train()
    train_idx, val_idx = split_by_seed(data["seed"], cfg.val_fraction)
    if len(train_idx) == 0:
        raise ValueError("pretrain: the dataset has no training examples after the split")
    params = list(nets.parameters())
    steps_per_epoch = max(1, len(train_idx) // cfg.batch_size)
    total = steps_per_epoch * cfg.epochs
    opt, sched = _optimizer(params, cfg, total)
    from pushgrasp.train.checkpoint import CheckpointDir

    t0 = time.perf_counter()
    history = []
    step = first_epoch = resumes = 0
    wall_before = 0.0
    ckpt = CheckpointDir(checkpoint_dir) if checkpoint_dir else None
    if ckpt is not None and resume:
        first_epoch, step, history, wall_before, resumes = _load_checkpoint(ckpt, nets, opt,
                                                                            sched, rng)
    bar = tqdm(total=total, initial=step, desc="pretrain", unit="batch", disable=not progress)
    for epoch in range(first_epoch, cfg.epochs):
        perm = rng.permutation(train_idx)
        for s in range(steps_per_epoch):
            j = np.sort(perm[s * cfg.batch_size:(s + 1) * cfg.batch_size])
            losses = _step(nets, data, j, cfg, rng, params, opt, sched)
            step += 1
            _log_step(bar, writer, step, losses)
        entry = {"epoch": epoch + 1, "wall_s": wall_before + time.perf_counter() - t0}
        if len(val_idx):
            entry["val"] = _validate(nets, data, val_idx, cfg, writer, step, log, epoch)
        history.append(entry)
        if ckpt is not None:
            nets.eval()
            _save_checkpoint(ckpt, nets, opt, sched, rng, epoch + 1, step, history,
                             wall_before + time.perf_counter() - t0, resumes)
            nets.train()
    bar.close()
    metrics = {"steps": step, "wall_s": wall_before + time.perf_counter() - t0,
               "resumes": resumes, "history": history,
               "train_examples": len(train_idx), "val_examples": len(val_idx),
               "blocked_states": len(data.get("blocked_yaw", ()))}
    if len(val_idx):
        metrics["val"] = history[-1]["val"] if history else evaluate_split(nets, data, val_idx, cfg)
    nets.eval()
    return nets, metrics


def _log_step(bar, writer, step: int, losses) -> None:
    ce, a_loss, c_loss = losses
    bar.update()
    bar.set_postfix(ce=f"{ce.item():.2f}", actor=f"{a_loss.item():.3f}",
                    critic=f"{c_loss.item():.3f}")
    if writer is not None and step % 10 == 0:
        for name, v in zip(("position_ce", "actor_mse", "critic_mse"), losses):
            writer.add_scalar(f"losses/{name}", v.item(), step)


def _step(nets, data, j, cfg: PretrainConfig, rng, params, opt, sched):
    """One optimizer step on the examples j (gradients clipped to norm 10); its (position CE,
    actor loss, critic loss)."""
    loss, ce, a_loss, c_loss = _batch_loss(nets, data, j, cfg, rng)
    opt.zero_grad(set_to_none=True)
    loss.backward()
    torch.nn.utils.clip_grad_norm_(params, 10.0)
    opt.step()
    sched.step()
    return ce, a_loss, c_loss


def _optimizer(params, cfg: PretrainConfig, total: int):
    """Adam with weight decay under a one-cycle learning-rate schedule over total steps."""
    opt = torch.optim.Adam(params, lr=cfg.lr, weight_decay=cfg.weight_decay)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=cfg.lr, total_steps=max(total, 1),
                                                pct_start=0.15)
    return opt, sched


def run_pretrain(data_path: str, out: str, cfg: PretrainConfig, run_dir: str | None = None,
                 command: str = "", progress: bool = True, resume: bool = False) -> dict:
    """Load the dataset, pretrain, write weights + model card (+ TensorBoard logs)."""
    from pushgrasp.train.collect import load_dataset
    from pushgrasp.weights import save_weights

    data = load_dataset(data_path)
    writer = None
    if run_dir:
        from torch.utils.tensorboard import SummaryWriter

        Path(run_dir).mkdir(parents=True, exist_ok=True)
        with open(Path(run_dir) / "config.json", "w") as f:
            json.dump({"pretrain": dataclasses.asdict(cfg), "data": data_path}, f, indent=1)
        writer = SummaryWriter(run_dir)
    nets, metrics = pretrain(data, cfg, writer=writer, progress=progress, checkpoint_dir=run_dir,
                             resume=resume)
    if writer is not None:
        writer.close()
    card = {
        "name": "pretrained", "architecture": "GraspNets (PositionNet + AngleActor + AngleCritic)",
        "stage": "supervised pretraining on oracle grasps (paper §2.4 stage 1)",
        "parameters": int(sum(p.numel() for p in nets.parameters())),
        "pretrain_config": dataclasses.asdict(cfg),
        # the scenes and physics the labels came from (collect's meta), not the defaults
        "sim_config": data["meta"].get("sim_config") or dataclasses.asdict(SimConfig()),
        "data": {"path": data_path, **{k: data["meta"].get(k) for k in
                 ("seed_range", "episodes", "examples", "blocked_states",
                  "oracle_grasp_success", "antipodal_grasp_success")}},
        "steps": metrics["steps"], "wall_s": metrics["wall_s"], "resumes": metrics["resumes"],
        "metrics": {"heldout": metrics.get("val"), "train_examples": metrics["train_examples"],
                    "val_examples": metrics["val_examples"],
                    "blocked_states": metrics["blocked_states"]},
        "command": command,
    }
    save_weights(nets, out, card=card)
    return card
