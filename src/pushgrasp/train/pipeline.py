"""The training pipeline: collect → pretrain → train grasp (→ train push), from scratch, timed;
optionally both VPG baselines beside it (`pushgrasp pipeline` parses its options)."""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

from pushgrasp.config import check_training_family


def _train_vpg_variants(steps: int, family: str, out_dir: str, command: str,
                        camera: str = "exact", mixture=None) -> dict:
    """Both VPG baselines, one after the other, on one core (run beside our stages)."""
    import os

    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from pushgrasp.baselines.vpg.train import VPGTrainConfig, run_vpg_training

    times = {}
    for variant in ("vpg", "vpg-grasp-only"):
        t = time.perf_counter()
        cfg = VPGTrainConfig(variant=variant, steps=steps, scene_family=family, camera=camera,
                             mixture_weights=mixture)
        run_vpg_training(cfg, str(Path(out_dir) / f"{variant}.safetensors"),
                         str(Path(out_dir) / "logs" / variant), command=command, progress=False)
        times[f"train_{variant}_s"] = time.perf_counter() - t
    return times


def run_pipeline(out_dir: str, data: str, episodes: int, workers: int, epochs: int,
                 grasps: int, eval_episodes: int = 0, progress: bool = True,
                 pushes: int = 0, family: str = "mixture", oracle: str = "oracle-free",
                 vpg_steps: int = 0, push_episodes: int | None = None,
                 explore_clearance: bool = True, camera: str = "exact",
                 command: str = "", mixture_weights=None, push_teacher: int = 0) -> dict:
    """collect → pretrain → train grasp (→ train push when pushes > 0) from scratch; writes the
    weights + cards into out_dir, each stage's logs and checkpoints under out_dir/logs/, and a
    timing summary pipeline.json. With vpg_steps > 0 both VPG baselines are trained for that
    many actions each in a second process, beside our stages after the collection (the two
    cores are then shared: one for them, one for ours). camera is what every stage's agent sees
    (SimConfig.camera; VPG's included). command is recorded in every model card. push_teacher
    > 0 starts the push agent from a lookahead teacher's labels on that many scenes
    (train/push_teacher.py) before push RL."""
    from pushgrasp.train.collect import CollectConfig, collect
    from pushgrasp.train.grasp_rl import GraspRLConfig, run_grasp_rl
    from pushgrasp.train.pretrain import PretrainConfig, run_pretrain
    from pushgrasp.weights import save_card

    check_training_family(family, "--family")  # before any stage starts
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    cmd = command
    mixture = tuple(mixture_weights) if mixture_weights else None
    times = {}
    t0 = time.perf_counter()
    meta = collect(CollectConfig(episodes=episodes, workers=workers, oracle=oracle,
                                 scene_family=family, camera=camera, mixture_weights=mixture),
            data, progress=progress)
    times["collect_s"] = time.perf_counter() - t0
    vpg_pool, vpg_job = _start_vpg(vpg_steps, family, out, cmd, camera, mixture)
    t = time.perf_counter()
    pre = str(out / "pretrained.safetensors")
    run_pretrain(data, pre, PretrainConfig(epochs=epochs), run_dir=str(out / "logs" / "pretrain"),
                 command=cmd, progress=progress)
    times["pretrain_s"] = time.perf_counter() - t
    t = time.perf_counter()
    gr = str(out / "grasp.safetensors")
    run_grasp_rl(pre, gr, GraspRLConfig(grasps=grasps, scene_family=family, camera=camera,
                                        explore_clearance=explore_clearance,
                                        mixture_weights=mixture),
                 str(out / "logs" / "grasp"), data, command=cmd, progress=progress)
    times["train_grasp_s"] = time.perf_counter() - t
    if pushes > 0:
        times.update(_push_stages(gr, out, pushes, push_episodes, push_teacher, family, camera,
                                  cmd, progress, mixture))
    if vpg_job is not None:
        times.update(vpg_job.result())
        vpg_pool.shutdown()
    times["total_s"] = time.perf_counter() - t0
    summary = {"command": cmd, "times": times, "data_examples": meta["examples"]}
    if eval_episodes:
        for name, path in (("pretrained", pre), ("grasp", gr)):
            summary[f"eval_{name}"] = _evaluate(name, path, eval_episodes, workers, progress)
    save_card(summary, out / "pipeline.json")
    return summary


def _start_vpg(steps: int, family: str, out: Path, cmd: str, camera: str, mixture):
    """(pool, job) training both VPG baselines in a second process, or (None, None)."""
    if steps <= 0:
        return None, None
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    pool = ProcessPoolExecutor(1, mp_context=mp.get_context("spawn"))
    return pool, pool.submit(_train_vpg_variants, steps, family, str(out), cmd, camera, mixture)


def _push_stages(gr: str, out: Path, pushes: int, push_episodes, push_teacher: int,
                 family: str, camera: str, cmd: str, progress: bool, mixture) -> dict:
    """The lookahead teacher's start (if push_teacher > 0), then push RL; their times."""
    times, t = {}, time.perf_counter()
    init = None
    if push_teacher > 0:
        init = _push_teacher(gr, out, push_teacher, family, camera, cmd, progress, mixture)
        times["push_teacher_s"] = time.perf_counter() - t
        t = time.perf_counter()
    _train_push(gr, out, pushes, push_episodes, family, camera, cmd, progress, mixture, init)
    times["train_push_s"] = time.perf_counter() - t
    return times


def _push_teacher(gr: str, out: Path, episodes: int, family: str, camera: str, cmd: str,
                  progress: bool, mixture=None) -> str:
    """The lookahead teacher's start for the push agent against the grasp agent in gr; returns
    the weights file it wrote."""
    from pushgrasp.train.push_teacher import PushTeacherConfig, run_push_teacher

    path = str(out / "push_teacher.safetensors")
    run_push_teacher(gr, path, PushTeacherConfig(episodes=episodes, scene_family=family,
                                                 camera=camera, mixture_weights=mixture),
                     str(out / "logs" / "push_teacher"), command=cmd, progress=progress)
    return path


def _train_push(gr: str, out: Path, pushes: int, push_episodes: int | None, family: str,
                camera: str, cmd: str, progress: bool, mixture=None, init=None) -> None:
    """The push stage against the grasp agent in gr (from the push weights init, if given)."""
    from pushgrasp.train.push_rl import PushRLConfig, run_push_rl

    push_cfg = PushRLConfig(pushes=pushes, scene_family=family, camera=camera,
                            mixture_weights=mixture, init=init)
    if push_episodes:
        push_cfg = dataclasses.replace(push_cfg, max_episodes=push_episodes)
    run_push_rl(gr, str(out / "push.safetensors"), push_cfg, str(out / "logs" / "push"),
                command=cmd, progress=progress)


def _evaluate(name: str, path: str, episodes: int, workers: int, progress: bool) -> dict:
    """Evaluate a stage's weights on the first test seeds; record the metrics in its card."""
    from pushgrasp.eval import evaluate as ev
    from pushgrasp.weights import record_test_metrics

    recs = ev.evaluate(name, ev.test_seeds(episodes), workers=workers,
                       policy_kwargs={"weights": path}, progress=progress)
    s = ev.summarize(recs, name)
    s.pop("per_episode")
    record_test_metrics(Path(path).with_suffix(".json"), f"evaluate: {name}", s,
                        f"pushgrasp evaluate --policy {name} --weights {path} "
                        f"--episodes {episodes}")
    return s
