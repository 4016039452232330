"""Stage 1 (paper §2.4): run an oracle in training scenes and keep its successful grasps as a
supervised dataset of (heightmap, pixel, yaw).

The oracle is ``oracle-free`` by default: tallest block first, with a grasp that keeps both
fingers clear of its neighbours (agents.oracle.FreeSideOraclePolicy), in scenes of the
``mixture`` family (piles, dense piles, packed clusters). ``oracle`` with family ``pile`` is
the paper's pretraining (centre of the tallest block, across its narrow side, loose piles).

Scenes use seeds ``seed_start .. seed_start + episodes - 1``, all below
``config.VALIDATION_SEED_START`` (``config.check_training_seeds``), so no validation or test
scene is ever collected. The dataset is one compressed
``.npz`` of plain arrays (loaded with ``allow_pickle=False``):

* ``heightmap`` — shape: (N, 100, 100) float32; meaning: metres above the table, before the grasp
* ``pixel`` — shape: (N, 2) int16; meaning: oracle (row, col)
* ``yaw`` — shape: (N,) float32; meaning: oracle closing yaw (rad, mod π)
* ``seed`` — shape: (N,) int64; meaning: scene seed each example came from
* ``blocked_heightmap`` — shape: (M, 100, 100) float32; meaning: states where the oracle found no
  antipodal grasp
* ``blocked_pixel``, ``blocked_yaw`` — shape: (M, 2) int16, (M,) float32; meaning: the fallback
  grasp it tried there
* ``meta`` — shape: () str; meaning: JSON: seed range, attempts, successes, config, wall time
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
from dataclasses import dataclass

import numpy as np

from pushgrasp.config import (
    TRAIN_SEED_START,
    ConfigError,
    SimConfig,
    check_training_family,
    check_training_seeds,
    training_sim,
)

DATA_KEYS = ("heightmap", "pixel", "yaw", "seed", "meta")
BLOCKED_KEYS = ("blocked_heightmap", "blocked_pixel", "blocked_yaw")
"""Optional: datasets written before these existed load with M = 0."""


@dataclass
class CollectConfig:
    episodes: int = 150
    """Oracle episodes (25-block scenes); ~22 successful grasps each."""
    seed_start: int = TRAIN_SEED_START
    """First training seed; the range must stay below config.VALIDATION_SEED_START."""
    workers: int = 2
    num_objects: int = 25
    oracle: str = "oracle-free"
    """Labelling policy: "oracle-free" (free sides, ours) or "oracle" (the paper's)."""
    scene_family: str = "mixture"
    """Scene family of the collection scenes (config.SCENE_FAMILIES)."""
    mixture_weights: tuple[float, ...] | None = None
    """The mixture's family weights (SimConfig.mixture_weights; None: its default)."""
    camera: str = "exact"
    """What the agent sees (SimConfig.camera): "exact", "projected" or "projected-noisy"."""
    randomize_physics: bool = True
    """Train under per-episode randomised friction, block density and finger force
    (SimConfig.randomize_physics and its ranges), so the agent holds at any real gripper's
    contact; --set randomize_physics=false trains at the default physics only."""
    executor: str = "auto"
    """Where the episodes run (executors.EXECUTORS: inprocess, processes, ray); "auto" is one
    process for one worker, else local processes (``--set executor=ray`` scales out)."""

    def sim(self) -> SimConfig:
        return training_sim(self.num_objects, self.scene_family, self.camera,
                            self.randomize_physics, self.mixture_weights)

    def validate(self) -> CollectConfig:
        if self.episodes <= 0:
            raise ConfigError(f"episodes must be positive, got {self.episodes}")
        check_training_seeds(self.seed_start, self.episodes)
        check_training_family(self.scene_family)  # no held-out objects
        if self.workers <= 0:
            raise ConfigError(f"workers must be positive, got {self.workers}")
        from pushgrasp.executors import EXECUTORS

        if self.executor != "auto" and self.executor not in EXECUTORS:
            raise ConfigError(f"executor must be auto or one of {', '.join(EXECUTORS)}, "
                              f"got {self.executor!r}")
        if self.oracle not in ("oracle", "oracle-free"):
            raise ConfigError(f"oracle must be 'oracle' or 'oracle-free', got {self.oracle!r}")
        self.sim()
        return self


def _part_path(parts: str, seed: int) -> str:
    return os.path.join(parts, f"{seed}.npz")


def _save_part(parts: str, seed: int, result) -> None:
    """One finished episode, written atomically: the checkpoint `--resume` continues from."""
    h, p, y, a, k, (bh, bp, by) = result
    n = SimConfig().heightmap_size
    tmp = os.path.join(parts, f".{seed}.tmp.npz")
    np.savez(tmp, heightmap=np.asarray(h, dtype=np.float32).reshape(-1, n, n),
             pixel=np.asarray(p, dtype=np.int64).reshape(-1, 2),
             yaw=np.asarray(y, dtype=np.float64).reshape(-1), counts=np.array([a, k]),
             blocked_heightmap=np.asarray(bh, dtype=np.float32).reshape(-1, n, n),
             blocked_pixel=np.asarray(bp, dtype=np.int64).reshape(-1, 2),
             blocked_yaw=np.asarray(by, dtype=np.float64).reshape(-1))
    os.replace(tmp, _part_path(parts, seed))


def _load_part(parts: str, seed: int):
    with np.load(_part_path(parts, seed), allow_pickle=False) as z:
        a, k = (int(v) for v in z["counts"])
        blocked = (list(z["blocked_heightmap"]), [tuple(v) for v in z["blocked_pixel"]],
                   list(z["blocked_yaw"]))
        return list(z["heightmap"]), [tuple(v) for v in z["pixel"]], list(z["yaw"]), a, k, blocked


def collect(cfg: CollectConfig, out: str, progress: bool = True, resume: bool = False) -> dict:
    """Run the oracle episodes in cfg.workers processes and write the dataset to out.

    Every finished episode is saved at once under ``out + ".parts/"``; with resume=True the
    episodes already there are loaded instead of replayed (after a kill, nothing is lost), and
    the folder is removed once the dataset is written.
    """
    import shutil

    from tqdm import tqdm

    cfg.validate()
    t0 = time.perf_counter()
    seeds = list(range(cfg.seed_start, cfg.seed_start + cfg.episodes))
    parts = out + ".parts"
    if not resume and os.path.isdir(parts):
        shutil.rmtree(parts)
    os.makedirs(parts, exist_ok=True)
    results = _saved_parts(parts, seeds) if resume else {}
    todo = [s for s in seeds if s not in results]
    bar = tqdm(total=len(seeds), initial=len(results), desc="collect oracle", unit="ep",
               disable=not progress)
    if todo:
        _run_episodes(cfg, todo, parts, results, bar)
    bar.close()
    meta, arrays = _dataset(cfg, seeds, results, t0)
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    tmp = out + ".tmp.npz"
    np.savez_compressed(tmp, **arrays)
    os.replace(tmp, out)
    shutil.rmtree(parts, ignore_errors=True)
    return meta


def _saved_parts(parts: str, seeds) -> dict:
    """The episodes an interrupted run already saved (a damaged part is collected again)."""
    results = {}
    for s in seeds:
        if os.path.isfile(_part_path(parts, s)):
            try:
                results[s] = _load_part(parts, s)
            except (OSError, ValueError, KeyError):
                pass  # a damaged part is simply collected again
    return results


def _run_episodes(cfg: CollectConfig, todo: list[int], parts: str, results: dict, bar) -> None:
    """Play the oracle episodes of todo on the executor; save each as it finishes."""
    from pushgrasp.executors import EpisodeTask, make_executor

    task = EpisodeTask(cfg.oracle, env_kwargs={"sim": cfg.sim()}, job="collect")
    failed = []

    def done(outcome):
        if outcome.error is not None:
            failed.append(f"seed {outcome.seed}: {outcome.error}")
            return
        results[outcome.seed] = outcome.record
        _save_part(parts, outcome.seed, outcome.record)
        bar.update()

    executor = make_executor(None if cfg.executor == "auto" else cfg.executor,
                             workers=cfg.workers)
    try:
        executor.run(task, todo, on_done=done)
    finally:
        executor.close()
    if failed:
        bar.close()
        raise RuntimeError(f"{len(failed)} collection episode(s) failed (the others are "
                           f"kept: --resume collects only these): {failed[0]}")


def _dataset(cfg: CollectConfig, seeds, results: dict, t0: float) -> tuple[dict, dict]:
    """(meta, arrays) of the dataset: every episode's examples in seed order."""
    hms, pix, yaws, sds = [], [], [], []
    b_hms, b_pix, b_yaws = [], [], []
    attempts = successes = 0
    for s in seeds:
        h, p, y, a, k, (bh, bp, by) = results[s]
        hms += h
        pix += p
        yaws += y
        b_hms += bh
        b_pix += bp
        b_yaws += by
        sds += [s] * len(h)
        attempts += a
        successes += k
    n = SimConfig().heightmap_size
    meta = {
        "seed_range": [cfg.seed_start, cfg.seed_start + cfg.episodes],
        "episodes": cfg.episodes, "attempts": attempts, "successes": successes,
        "oracle_grasp_success": successes / max(attempts, 1), "examples": len(hms),
        "blocked_states": len(b_hms),
        # the grasps the oracle called antipodal (every attempt but the blocked fallbacks)
        "antipodal_grasp_success": len(hms) / max(attempts - len(b_hms), 1),
        "collect_config": dataclasses.asdict(cfg),
        "sim_config": dataclasses.asdict(cfg.sim()),
        "wall_s": time.perf_counter() - t0,
    }
    arrays = {
        "heightmap": np.asarray(hms, dtype=np.float32).reshape(-1, n, n),
        "pixel": np.asarray(pix, dtype=np.int16).reshape(-1, 2),
        "yaw": np.asarray(yaws, dtype=np.float32),
        "seed": np.asarray(sds, dtype=np.int64),
        "meta": np.array(json.dumps(meta)),
        "blocked_heightmap": np.asarray(b_hms, dtype=np.float32).reshape(-1, n, n),
        "blocked_pixel": np.asarray(b_pix, dtype=np.int16).reshape(-1, 2),
        "blocked_yaw": np.asarray(b_yaws, dtype=np.float32),
    }
    return meta, arrays


def load_dataset(path: str) -> dict:
    """Load and validate a dataset written by :func:`collect`; ValueError on anything wrong."""
    if not os.path.isfile(path):
        raise ValueError(f"dataset {path!r} does not exist (run `pushgrasp collect` first)")
    try:
        with np.load(path, allow_pickle=False) as z:
            missing = [k for k in DATA_KEYS if k not in z.files]
            if missing:
                raise ValueError(f"dataset {path!r} lacks array(s) {', '.join(missing)}")
            data = {k: z[k] for k in DATA_KEYS}
            data.update({k: z[k] for k in BLOCKED_KEYS if k in z.files})
    except ValueError as err:
        if "dataset" in str(err):
            raise
        raise ValueError(f"dataset {path!r} is not a valid npz of plain arrays: {err}") from None
    except Exception as err:  # zipfile.BadZipFile, OSError, EOFError ...
        raise ValueError(f"dataset {path!r} is corrupt or truncated: "
                         f"{type(err).__name__}: {err}") from None
    hm, pix, yaw = data["heightmap"], data["pixel"], data["yaw"]
    n = len(hm)
    if hm.ndim != 3 or pix.shape != (n, 2) or yaw.shape != (n,) or n == 0:
        raise ValueError(f"dataset {path!r} has inconsistent shapes: heightmap {hm.shape}, "
                         f"pixel {pix.shape}, yaw {yaw.shape}")
    if not np.all(np.isfinite(hm)):
        raise ValueError(f"dataset {path!r}: heightmap contains NaN or inf")
    if pix.min() < 0 or pix.max() >= hm.shape[1]:
        raise ValueError(f"dataset {path!r}: pixel out of the heightmap range")
    n_map = hm.shape[1]
    data.setdefault("blocked_heightmap", np.zeros((0, n_map, n_map), np.float32))
    data.setdefault("blocked_pixel", np.zeros((0, 2), np.int16))
    data.setdefault("blocked_yaw", np.zeros(0, np.float32))
    bh, bp, by = (data[k] for k in BLOCKED_KEYS)
    m = len(bh)
    if bh.shape[1:] != hm.shape[1:] or bp.shape != (m, 2) or by.shape != (m,):
        raise ValueError(f"dataset {path!r} has inconsistent blocked shapes: heightmap "
                         f"{bh.shape}, pixel {bp.shape}, yaw {by.shape}")
    if m and (not np.all(np.isfinite(bh)) or bp.min() < 0 or bp.max() >= n_map):
        raise ValueError(f"dataset {path!r}: blocked states hold NaN, inf or off-map pixels")
    data["meta"] = json.loads(str(data["meta"]))
    return data
