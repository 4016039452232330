"""Checkpoints commit as one unit and every trainer is bit-reproducible: a commit killed at any
of its steps resumes from a complete checkpoint, a run killed 20 times at random instants
(real SIGKILLs) ends with the weights of an uninterrupted run, one seed gives one set of weights
for grasp RL, push RL and VPG, and nothing is unpickled."""

import json
import multiprocessing as mp
import os
import signal
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from pushgrasp.train import checkpoint as C
from pushgrasp.weights import read_tensors, save_weights

REPO = Path(__file__).resolve().parents[1]


class Killed(BaseException):
    """Stands for the process dying: not an Exception, so nothing on the way catches it."""


def _net(seed: int) -> torch.nn.Module:
    torch.manual_seed(seed)
    return torch.nn.Sequential(torch.nn.Linear(3, 4), torch.nn.Linear(4, 2))


def _adam_after_steps(net, steps=3):
    opt = torch.optim.Adam(net.parameters(), lr=1e-2)
    for _ in range(steps):
        opt.zero_grad()
        net(torch.ones(2, 3)).pow(2).sum().backward()
        opt.step()
    return opt


def _state(v: int, net) -> dict:
    opt = _adam_after_steps(net)
    return {"v": v, "opt": opt.state_dict(), "rng": C.rng_state(np.random.default_rng(v)),
            "history": [{"x": 0.5, "none": None}], "nan": float("nan"), "t": (1, "a")}


# --------------------------------------------------------------------------- state trees
def test_state_round_trips_without_pickle_and_optimizer_continues_bit_identically():
    net = _net(0)
    opt = _adam_after_steps(net)
    tree = {"opt": opt.state_dict(), "rng": C.rng_state(np.random.default_rng(3)),
            "odd": {1: "int key", "$x": [1.5, float("inf"), (2, None)]}, "arr": np.arange(3.0)}
    skeleton, tensors = C.encode_state(tree)
    text = json.dumps(skeleton, allow_nan=False)  # strict JSON
    back = C.decode_state(json.loads(text), tensors)
    assert back["odd"] == {1: "int key", "$x": [1.5, float("inf"), (2, None)]}
    assert np.array_equal(back["arr"], np.arange(3.0))
    twin = _net(0)
    opt2 = torch.optim.Adam(twin.parameters(), lr=1e-2)
    twin.load_state_dict(net.state_dict())
    opt2.load_state_dict(back["opt"])
    for o, n in ((opt, net), (opt2, twin)):
        o.zero_grad()
        n(torch.ones(2, 3)).pow(2).sum().backward()
        o.step()
    for a, b in zip(net.parameters(), twin.parameters()):
        assert torch.equal(a, b)
    g = np.random.default_rng(0)
    C.restore_rng(g, back["rng"])
    assert g.integers(1 << 30) == np.random.default_rng(3).integers(1 << 30)
    with pytest.raises(TypeError, match="cannot store"):
        C.encode_state({"f": object()})


def test_no_file_under_src_calls_torch_load_or_reads_a_pickle():
    for path in (REPO / "src").rglob("*.py"):
        text = path.read_text()
        for bad in ("torch.load(", "pickle.load", "allow_pickle=True", "torch.save("):
            assert bad not in text, f"{path.relative_to(REPO)} uses {bad}"


# --------------------------------------------------------------------------- commit and load
def test_commit_layout_and_load(tmp_path):
    d = C.CheckpointDir(tmp_path)
    net = _net(1)
    d.commit(5, net, _state(1, net), {"a": np.arange(4, dtype=np.float16)})
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["checkpoint-000000005", "latest"]
    assert (tmp_path / "latest").read_text().strip() == "checkpoint-000000005"
    folder = tmp_path / "checkpoint-000000005"
    assert sorted(p.name for p in folder.iterdir()) == sorted(
        ["MANIFEST.json", "weights.safetensors", "state.safetensors", "state.json",
         "replay.safetensors"])
    manifest = json.loads((folder / "MANIFEST.json").read_text())
    assert manifest["step"] == 5 and manifest["serial"] == 1 and len(manifest["files"]) == 4
    ck = C.CheckpointDir(tmp_path).load(_net(9), replay=True)
    assert ck["v"] == 1 and ck.step == 5 and ck.replay["a"].dtype == np.float16
    assert np.isnan(ck["nan"]) and ck["t"] == (1, "a")
    with pytest.raises(ValueError, match=r"lacks 'stats.successes'"):
        ck["stats.successes"]
    # two more commits: the newest two are kept
    for step in (6, 7):
        d.commit(step, net, _state(step, net))
    assert sorted(p.name for p in tmp_path.iterdir() if p.is_dir()) == [
        "checkpoint-000000006", "checkpoint-000000007"]


def test_resume_falls_back_past_a_damaged_checkpoint_and_says_why_when_none_is_left(tmp_path):
    d = C.CheckpointDir(tmp_path)
    nets = {v: _net(v) for v in (1, 2)}
    for v, net in nets.items():
        d.commit(v, net, _state(v, net))
    newest = tmp_path / "checkpoint-000000002" / "state.json"
    newest.write_text(newest.read_text().replace('"v": 2', '"v": 3'))  # bit rot
    target = _net(0)
    ck = C.CheckpointDir(tmp_path).load(target)
    assert ck["v"] == 1
    assert torch.equal(target[0].weight, nets[1][0].weight)
    assert not (tmp_path / "checkpoint-000000002").exists()  # the damaged one is gone
    (tmp_path / "checkpoint-000000001" / "weights.safetensors").write_bytes(b"junk")
    with pytest.raises(ValueError) as err:
        C.CheckpointDir(tmp_path).load(target)
    assert "no complete checkpoint" in str(err.value) and "\n" not in str(err.value)
    with pytest.raises(ValueError, match="no checkpoint in"):
        C.CheckpointDir(tmp_path / "empty").load(target)
    old = tmp_path / "old"
    old.mkdir()
    (old / "checkpoint.pt").write_bytes(b"\x80\x02pickle")
    with pytest.raises(ValueError, match="old format"):
        C.CheckpointDir(old).load(target)
    C.CheckpointDir(tmp_path).commit(1, nets[1], {})
    with pytest.raises(ValueError, match="does not match"):  # another architecture
        C.CheckpointDir(tmp_path).load(torch.nn.Linear(3, 3))


def test_a_fresh_run_replaces_what_an_earlier_run_left(tmp_path):
    net = _net(1)
    C.CheckpointDir(tmp_path).commit(100, net, _state(1, net))
    C.CheckpointDir(tmp_path).commit(3, net, _state(2, net))  # fresh run, lower step
    assert [p.name for p in tmp_path.iterdir() if p.is_dir()] == ["checkpoint-000000003"]
    assert C.CheckpointDir(tmp_path).load(_net(0))["v"] == 2


def _fault_labels(tmp_path, monkeypatch, same_step: bool) -> list[str]:
    labels = []
    net = _net(1)
    d = C.CheckpointDir(tmp_path / "count")
    d.commit(1, net, _state(1, net), {"a": np.zeros(3)})
    monkeypatch.setattr(C, "_fault", labels.append)
    d.commit(1 if same_step else 2, net, _state(2, net), {"a": np.ones(3)})
    monkeypatch.setattr(C, "_fault", lambda label: None)
    return labels


@pytest.mark.parametrize("same_step", [False, True])
def test_commit_killed_at_each_of_its_steps_resumes_from_a_complete_checkpoint(
        tmp_path, monkeypatch, same_step):
    """Commit 1 (v=1) is complete; commit 2 (v=2; the same step, i.e. a swap, or the next one)
    dies before its k-th write / fsync / rename / removal. Resume then loads v=1 or v=2 whole
    (weights, state and replay of one commit, never a mix), v=2 once its manifest is written,
    and leaves no temporary behind."""
    labels = _fault_labels(tmp_path, monkeypatch, same_step)
    assert "write MANIFEST.json" in labels and "rename" in labels and "replace latest" in labels
    after_manifest = labels.index("fsync MANIFEST.json")
    nets = {1: _net(1), 2: _net(2)}
    for k in range(len(labels) + 1):
        run = tmp_path / f"k{k}"
        d = C.CheckpointDir(run)
        d.commit(1, nets[1], _state(1, nets[1]), {"a": np.zeros(3)})
        calls = []

        def fault(label, k=k, calls=calls):
            calls.append(label)
            if len(calls) == k + 1:
                raise Killed(label)

        monkeypatch.setattr(C, "_fault", fault)
        try:
            d.commit(1 if same_step else 2, nets[2], _state(2, nets[2]), {"a": np.ones(3)})
            killed = False
        except Killed:
            killed = True
        monkeypatch.setattr(C, "_fault", lambda label: None)
        assert killed == (k < len(labels)), k
        target = _net(0)
        ck = C.CheckpointDir(run).load(target, replay=True)
        v = ck["v"]
        assert v == (2 if k >= after_manifest else 1), (k, labels[k] if killed else "done")
        assert torch.equal(target[0].weight, nets[v][0].weight)
        assert ck.replay["a"][0] == v - 1
        left = sorted(p.name for p in run.iterdir())
        assert not [n for n in left if n.startswith(C.TMP_PREFIX)], left
        assert (run / "latest").read_text().strip() == ck.path.name
        # the run goes on from there: the next commit works and is the one loaded
        C.CheckpointDir(run).load(_net(0))
        d2 = C.CheckpointDir(run, resume=True)
        d2.load(_net(0))
        d2.commit(9, nets[1], _state(9, nets[1]))
        assert C.CheckpointDir(run).load(_net(0))["v"] == 9


# --------------------------------------------------------------------------- trainers
def _grasp_cfg(**kw):
    from pushgrasp.train.grasp_rl import GraspRLConfig

    base = {"grasps": 10, "num_objects": 2, "warmup": 3, "batch_size": 4, "position_batch": 2,
            "replay_capacity": 32, "checkpoint_every": 3, "bc_weight": 0.0}
    return GraspRLConfig(**{**base, **kw})


def _weights(path) -> dict:
    return read_tensors(path)


def _same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def test_grasp_rl_is_bit_reproducible_and_resumes_with_the_whole_run_in_its_card(
        tmp_path, grasp_init):
    from pushgrasp.train.grasp_rl import run_grasp_rl

    cards = {}
    for name in ("a", "b"):
        cards[name] = run_grasp_rl(str(grasp_init), str(tmp_path / f"{name}.safetensors"),
                                   _grasp_cfg(), str(tmp_path / name), None, progress=False)
    assert _same(_weights(tmp_path / "a.safetensors"), _weights(tmp_path / "b.safetensors"))
    # stop after 6 grasps, resume to 10: the card records the whole run
    run_grasp_rl(str(grasp_init), str(tmp_path / "c.safetensors"), _grasp_cfg(grasps=6),
                 str(tmp_path / "c"), None, progress=False)
    card = run_grasp_rl(str(grasp_init), str(tmp_path / "c.safetensors"), _grasp_cfg(),
                        str(tmp_path / "c"), None, resume=True, progress=False)
    whole, resumed = cards["a"]["metrics"]["training"], card["metrics"]["training"]
    assert card["resumes"] == resumed["resumes"] == 1 and resumed["grasps"] == 10
    assert resumed["wall_s"] > json.loads((tmp_path / "a.json").read_text())["wall_s"] * 0.3
    assert resumed["train_grasp_success"] == whole["train_grasp_success"]
    assert resumed["train_episodes_finished"] >= whole["train_episodes_finished"] - 1


def test_push_rl_one_seed_one_set_of_weights(tmp_path):
    """`train push --seed S` twice: the push nets are built after the seed is set."""
    from pushgrasp.agents.grasp import DualBranchGraspPolicy
    from pushgrasp.train.push_rl import PushRLConfig, run_push_rl

    torch.manual_seed(0)
    grasp = tmp_path / "g.safetensors"
    save_weights(DualBranchGraspPolicy().nets, grasp)
    cfg = PushRLConfig(pushes=6, max_episodes=2, threshold=1.0, objects=2, warmup=2,
                       batch_size=4, updates_per_push=2, checkpoint_every=2,
                       max_consecutive_pushes=10_000, seed=3)
    for name in ("a", "b"):
        torch.manual_seed(int(name == "b"))  # whatever came before must not matter
        run_push_rl(str(grasp), str(tmp_path / name / "push.safetensors"), cfg,
                    str(tmp_path / name / "run"), progress=False)
    a, b = (_weights(tmp_path / n / "push.safetensors") for n in ("a", "b"))
    assert _same(a, b)
    other = run_push_rl(str(grasp), str(tmp_path / "c" / "push.safetensors"),
                        PushRLConfig(**{**cfg.__dict__, "seed": 4}), str(tmp_path / "c" / "run"),
                        progress=False)
    assert other["steps"] >= 1
    assert not _same(a, _weights(tmp_path / "c" / "push.safetensors"))


def test_vpg_training_is_bit_reproducible(tmp_path):
    from pushgrasp.baselines.vpg.train import VPGTrainConfig, run_vpg_training

    cfg = VPGTrainConfig(steps=4, num_objects=2, checkpoint_every=2, width=8)
    for name in ("a", "b"):
        torch.manual_seed(int(name == "b"))
        run_vpg_training(cfg, tmp_path / f"{name}.safetensors", tmp_path / name, progress=False)
    assert _same(_weights(tmp_path / "a.safetensors"), _weights(tmp_path / "b.safetensors"))


# --------------------------------------------------------------------------- 20 real kills
TINY = {"warmup": 3, "batch_size": 4, "position_batch": 2, "replay_capacity": 32}
"""Budget-sized defaults for the killed CLI runs (the CLI exposes grasps, objects and
checkpoint interval; the child process narrows the rest)."""


def _cli_child(argv, log, kill_at_fault):
    """In a forked child of the forkserver: `pushgrasp <argv>`, SIGKILLed at its
    kill_at_fault-th checkpoint write step if given; exits with the CLI's status."""
    import functools
    import threading

    import tqdm

    fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    tqdm.tqdm.set_lock(threading.RLock())  # not a semaphore a SIGKILL would leak
    from pushgrasp.train import checkpoint, grasp_rl

    grasp_rl.GraspRLConfig = functools.partial(grasp_rl.GraspRLConfig, **TINY)
    if kill_at_fault:
        seen = [0]

        def fault(label):
            seen[0] += 1
            if seen[0] == kill_at_fault:
                os.kill(os.getpid(), signal.SIGKILL)

        checkpoint._fault = fault
    from pushgrasp.cli import main

    rc = main(argv)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(rc)


def test_train_grasp_killed_20_times_at_random_instants_ends_with_the_uninterrupted_weights(
        tmp_path, grasp_init):
    """`pushgrasp train grasp` SIGKILLed 20 times — 10 after a random delay, 10 at a random
    write / fsync / rename / removal step of a checkpoint commit — each time followed by
    `--resume` (or, while no checkpoint is complete yet, the one-line refusal and a fresh
    start); the final weights and training metrics equal an uninterrupted run's."""
    ctx = mp.get_context("forkserver")
    # the server imports once what every run needs (torch.optim pulls in torch._dynamo, ~3 s)
    ctx.set_forkserver_preload(["pushgrasp.cli", "pushgrasp.train.grasp_rl", "pushgrasp.env",
                                "torch._dynamo", "torch.utils.tensorboard", "test_checkpoint"])
    grasps = 24

    def argv(run, resume):
        return (["train", "grasp", "--init", str(grasp_init), "--bc-weight", "0", "--objects",
                 "2", "--grasps", str(grasps), "--checkpoint-every", "3", "--quiet",
                 "--run-dir", str(run), "--out", str(run / "grasp.safetensors")]
                + (["--resume"] if resume else []))

    def start(args, log, kill_at_fault=0):
        p = ctx.Process(target=_cli_child, args=(args, str(log), kill_at_fault))
        p.start()
        return p

    for name in ("whole", "again"):  # twice: one seed, one set of weights, across processes
        t = time.perf_counter()
        p = start(argv(tmp_path / name, False), tmp_path / f"{name}.log")
        p.join(120)
        duration = time.perf_counter() - t  # the second one: with the server already up
        assert p.exitcode == 0, (tmp_path / f"{name}.log").read_text()[-2000:]
    reference = _weights(tmp_path / "whole" / "grasp.safetensors")
    assert _same(reference, _weights(tmp_path / "again" / "grasp.safetensors"))
    ref_card = json.loads((tmp_path / "whole" / "grasp.json").read_text())
    strip = lambda m: {k: v for k, v in m.items() if k not in ("wall_s", "resumes")}

    rng = np.random.default_rng(20)
    kills = refusals = attempts = rounds = 0
    while kills < 20:  # a round: one run, killed until it completes; then compared
        rounds += 1
        run, resume = tmp_path / f"round{rounds}", False
        while True:
            attempts += 1
            assert attempts < 100, "no progress"
            log = tmp_path / f"attempt{attempts}.log"
            by_fault = kills < 20 and rng.uniform() < 0.5
            p = start(argv(run, resume), log, int(rng.integers(1, 40)) if by_fault else 0)
            if kills < 20 and not by_fault:
                p.join(rng.uniform(0.05, 0.8 * duration))
                if p.exitcode is None:
                    os.kill(p.pid, signal.SIGKILL)
            p.join(120)
            # a child killed before it opened its log (a loaded machine) left none
            text = log.read_text() if log.exists() else ""
            if p.exitcode == -signal.SIGKILL:
                kills, resume = kills + 1, True
                continue
            if p.exitcode == 2:  # killed before a checkpoint was complete: says so, one line
                line = text.strip()
                assert "\n" not in line and "Traceback" not in text, text
                assert "no checkpoint" in line or "no complete checkpoint" in line, line
                refusals, resume = refusals + 1, False
                continue
            assert p.exitcode == 0, text[-2000:]
            break
        assert _same(reference, _weights(run / "grasp.safetensors")), f"round {rounds}"
        card = json.loads((run / "grasp.json").read_text())
        assert strip(card["metrics"]["training"]) == strip(ref_card["metrics"]["training"])
        assert card["steps"] == grasps
        assert not [n for n in os.listdir(run) if n.startswith(C.TMP_PREFIX)]
    print(f"{kills} kills in {rounds} rounds, {attempts} runs, {refusals} refusals; "
          f"an uninterrupted run takes {duration:.1f} s")


def test_cli_resume_from_a_checkpoint_that_lacks_a_key_is_one_line_and_exit_2(
        tmp_path, grasp_init, monkeypatch, capsys):
    """A checkpoint whose files all match its manifest but whose state lacks `actor_opt`."""
    import functools
    import hashlib

    from pushgrasp.cli import main
    from pushgrasp.train import grasp_rl

    monkeypatch.setattr(grasp_rl, "GraspRLConfig",
                        functools.partial(grasp_rl.GraspRLConfig, **TINY))
    run = tmp_path / "run"
    args = ["train", "grasp", "--init", str(grasp_init), "--bc-weight", "0", "--objects", "2",
            "--grasps", "4", "--quiet", "--run-dir", str(run), "--out", str(tmp_path / "g.st")]
    assert main(args) == 0
    for folder in run.glob("checkpoint-*"):
        state = json.loads((folder / "state.json").read_text())
        del state["actor_opt"]
        data = json.dumps(state).encode()
        (folder / "state.json").write_bytes(data)
        manifest = json.loads((folder / "MANIFEST.json").read_text())
        manifest["files"]["state.json"] = {"sha256": hashlib.sha256(data).hexdigest(),
                                           "bytes": len(data)}
        (folder / "MANIFEST.json").write_text(json.dumps(manifest))
    capsys.readouterr()
    assert main([*args[:-4], "--grasps", "6", *args[-4:], "--resume"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "'actor_opt'" in err, err
