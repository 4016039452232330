"""Executors: identical results whatever runs the episodes, worker deaths retried or reported,
Ray as an optional extra (these Ray tests run where `ray` is installed: CI installs the extra;
with RAY_ADDRESS set they join that cluster, else they start a local instance)."""

import subprocess
import sys

import pytest

from pushgrasp.eval.evaluate import EpisodeRecord, evaluate, summarize
from pushgrasp.executors import (
    CRASH_EXIT_CODE,
    EpisodeTask,
    ExecutorError,
    InProcessExecutor,
    ProcessExecutor,
    make_executor,
)

SEEDS = [1_000_000, 1_000_001, 1_000_002]
TASK = EpisodeTask("oracle", {}, {"num_objects": 1})


def strip(rec: EpisodeRecord) -> dict:
    return {k: v for k, v in rec.__dict__.items() if k not in ("seconds", "decision_ms")}


@pytest.fixture(scope="module")
def reference():
    """The in-process run every other executor must reproduce."""
    return [strip(o.record) for o in InProcessExecutor().run(TASK, SEEDS)]


def test_processes_reproduce_inprocess(reference):
    outcomes = ProcessExecutor(2).run(TASK, SEEDS)
    assert [o.seed for o in outcomes] == SEEDS
    assert [strip(o.record) for o in outcomes] == reference


def test_dead_worker_is_replaced_and_its_episode_retried(tmp_path, reference):
    task = EpisodeTask("oracle", {}, {"num_objects": 1}, crash_seeds=(SEEDS[1],),
                       crash_dir=str(tmp_path))
    outcomes = ProcessExecutor(2, retries=1).run(task, SEEDS)
    assert (tmp_path / f"crashed-{SEEDS[1]}").exists()  # the worker really did die once
    assert [o.attempts for o in outcomes] == [1, 2, 1]
    assert [strip(o.record) for o in outcomes] == reference


def test_hung_episode_is_killed_after_the_timeout_and_reported(reference):
    task = EpisodeTask("oracle", {}, {"num_objects": 1}, hang_seeds=(SEEDS[1],))
    outcomes = ProcessExecutor(2, retries=1, episode_timeout=3.0).run(task, SEEDS)
    hung = outcomes[1]
    assert hung.record is None and "timed out after 3 s" in hung.error and hung.attempts == 1
    assert [strip(outcomes[i].record) for i in (0, 2)] == [reference[0], reference[2]]


def test_bad_episode_timeout_is_refused():
    with pytest.raises(ValueError, match="episode timeout must be positive"):
        ProcessExecutor(1, episode_timeout=0)


def test_episode_whose_worker_keeps_dying_is_reported_and_the_run_goes_on(reference):
    task = EpisodeTask("oracle", {}, {"num_objects": 1}, crash_seeds=(SEEDS[0],))
    done = []
    outcomes = ProcessExecutor(1, retries=1).run(task, SEEDS, on_done=done.append)
    assert len(done) == 3  # progress saw every seed
    bad, *good = outcomes
    assert bad.record is None and bad.attempts == 2
    assert f"exit code {CRASH_EXIT_CODE}" in bad.error
    assert [strip(o.record) for o in good] == reference[1:]
    records = [EpisodeRecord.failed(bad.seed, bad.error)] + [o.record for o in good]
    s = summarize(records, "oracle")
    assert s["failed_episodes"] == 1 and s["failed"][0]["seed"] == SEEDS[0]
    assert s["episodes"] == 2 and s["completion"] == summarize(records[1:])["completion"]
    assert len(s["per_episode"]) == 3


def test_worker_start_up_error_is_one_executor_error(tmp_path):
    bad = tmp_path / "grasp.safetensors"
    bad.write_bytes(b"not a safetensors file")
    with pytest.raises(ExecutorError, match="worker start-up failed"):
        ProcessExecutor(1).run(EpisodeTask("grasp", {"weights": str(bad)}), SEEDS[:1])


def test_a_policy_or_option_that_does_not_exist_is_refused_when_the_task_is_made():
    with pytest.raises(ValueError, match="unknown policy 'nosuch'"):
        EpisodeTask("nosuch")
    with pytest.raises(ValueError, match="policy 'vpg' takes no threshold"):
        EpisodeTask("vpg", {"threshold": 0.7})


def test_make_executor_rejects_bad_choices():
    from pushgrasp.config import ConfigError

    with pytest.raises(ConfigError, match="unknown executor"):
        make_executor("threads")
    with pytest.raises(ConfigError, match="needs --executor ray"):
        make_executor("processes", ray_address="127.0.0.1:6379")


def test_ray_missing_is_one_line_naming_the_extra():
    code = ("import sys; sys.modules['ray'] = None\n"
            "from pushgrasp.cli import main\n"
            "sys.exit(main(['evaluate', '--executor', 'ray', '--episodes', '1', "
            "'--objects', '1']))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "pip install 'pushgrasp[ray]'" in lines[0]


# --------------------------------------------------------------------------- Ray
@pytest.fixture(scope="module")
def ray_executor():
    pytest.importorskip("ray")
    from pushgrasp.executors import RayExecutor

    ex = RayExecutor(workers=2)
    yield ex
    ex.close()


def test_ray_reproduces_inprocess(ray_executor, reference):
    outcomes = ray_executor.run(TASK, SEEDS)
    assert [strip(o.record) for o in outcomes] == reference


def test_ray_retries_the_episode_of_a_dead_worker(ray_executor, tmp_path, reference):
    """Ray's own retry (max_retries) reruns it: the driver sees one submission."""
    task = EpisodeTask("oracle", {}, {"num_objects": 1}, crash_seeds=(SEEDS[2],),
                       crash_dir=str(tmp_path))
    outcomes = ray_executor.run(task, SEEDS)
    assert (tmp_path / f"crashed-{SEEDS[2]}").exists()  # the worker really did die once
    assert all(o.error is None for o in outcomes)
    assert [strip(o.record) for o in outcomes] == reference


def test_ray_episode_whose_worker_keeps_dying_is_reported_and_the_run_goes_on(ray_executor,
                                                                             reference):
    task = EpisodeTask("oracle", {}, {"num_objects": 1}, crash_seeds=(SEEDS[0],))
    done = []
    bad, *good = ray_executor.run(task, SEEDS, on_done=done.append)
    assert len(done) == 3
    assert bad.record is None and "Ray worker died (2 attempt(s))" in bad.error
    assert bad.attempts == 1 + ray_executor.retries == 2
    assert [strip(o.record) for o in good] == reference[1:]


def test_ray_hung_episode_is_cancelled_after_the_timeout_and_reported(ray_executor, reference):
    task = EpisodeTask("oracle", {}, {"num_objects": 1}, hang_seeds=(SEEDS[1],))
    limit, ray_executor.episode_timeout = ray_executor.episode_timeout, 3.0
    try:
        outcomes = ray_executor.run(task, SEEDS)
    finally:
        ray_executor.episode_timeout = limit
    hung = outcomes[1]
    assert hung.record is None and "timed out after 3 s" in hung.error
    assert [strip(outcomes[i].record) for i in (0, 2)] == [reference[0], reference[2]]


def test_ray_worker_start_up_error_is_one_executor_error(ray_executor, tmp_path):
    bad = tmp_path / "bad.safetensors"
    bad.write_bytes(b"not safetensors")
    task = EpisodeTask("grasp", {"weights": str(bad)}, {"num_objects": 1})
    with pytest.raises(ExecutorError, match="Ray worker start-up failed.*not a valid safetensors"):
        ray_executor.run(task, SEEDS[:2])


def test_ray_ships_weights_through_the_object_store(ray_executor, tmp_path):
    """Workers build the grasp policy from bytes put once into the object store."""
    import torch

    from pushgrasp.models import GraspNets
    from pushgrasp.weights import save_weights

    torch.manual_seed(0)
    path = tmp_path / "g.safetensors"
    save_weights(GraspNets(), path)
    kw, env = {"weights": str(path)}, {"num_objects": 1}
    local = evaluate("grasp", SEEDS[:2], workers=1, policy_kwargs=kw, env_kwargs=env,
                     progress=False)
    remote = evaluate("grasp", SEEDS[:2], policy_kwargs=kw, env_kwargs=env, progress=False,
                      executor=ray_executor)
    assert set(ray_executor.last_blobs) == {"weights"}
    assert [strip(r) for r in remote] == [strip(r) for r in local]


def test_cli_evaluate_on_ray_matches_processes(tmp_path):
    """The user's path: `pushgrasp evaluate --executor ray` (joins RAY_ADDRESS if set)."""
    pytest.importorskip("ray")
    import json

    outs = {}
    for ex in ("ray", "processes"):
        outs[ex] = tmp_path / f"{ex}.json"
        r = subprocess.run([sys.executable, "-m", "pushgrasp.cli", "evaluate", "--executor", ex,
                            "--workers", "2", "--episodes", "2", "--objects", "1",
                            "--out", str(outs[ex])], capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr[-2000:]
    ray_json, proc_json = (json.loads(outs[k].read_text()) for k in ("ray", "processes"))
    assert ray_json["executor"] == "ray" and ray_json["failed_episodes"] == 0
    strip_all = lambda s: [{k: v for k, v in e.items() if k not in ("seconds", "decision_ms")}
                           for e in s["per_episode"]]
    assert strip_all(ray_json) == strip_all(proc_json)
