"""Bad input is refused with one line, nothing is ever unpickled, a physics blow-up ends only its
episode, and training killed with SIGKILL resumes from a checkpoint that is always loadable."""

import json
import os
import pickle
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from pushgrasp.eval.evaluate import evaluate, summarize
from pushgrasp.models import GraspNets
from pushgrasp.weights import save_weights

CLI = [sys.executable, "-m", "pushgrasp.cli"]


class Evil:
    """Unpickling this creates the file `path`: proof that something was unpickled."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


def one_line_error(r: subprocess.CompletedProcess) -> str:
    assert r.returncode != 0, r.stdout
    assert "Traceback" not in r.stderr, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    return lines[0]


# --------------------------------------------------------------------------- bad files, bad values
@pytest.fixture(scope="module")
def bad_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("bad")
    torch.manual_seed(0)
    good = d / "good.safetensors"
    save_weights(GraspNets(), good)
    raw = good.read_bytes()
    (d / "truncated.safetensors").write_bytes(raw[: len(raw) // 2])
    (d / "corrupt.safetensors").write_bytes(os.urandom(4096))
    from pushgrasp.models.push import PushNets

    save_weights(PushNets(), d / "push.safetensors")  # another architecture
    marker = d / "UNPICKLED"
    (d / "evil.pkl").write_bytes(pickle.dumps(Evil(marker)))
    torch.save(Evil(marker), d / "evil.pt")  # torch's zip+pickle format
    data = {"heightmap": np.zeros((2, 100, 100), np.float32), "pixel": np.zeros((2, 2), np.int16),
            "yaw": np.zeros(2, np.float32), "seed": np.zeros(2, np.int64),
            "meta": np.array(json.dumps({}))}
    np.savez_compressed(d / "good.npz", **data)
    raw = (d / "good.npz").read_bytes()
    (d / "truncated.npz").write_bytes(raw[: len(raw) // 2])
    (d / "corrupt.npz").write_bytes(os.urandom(4096))
    np.savez(d / "objects.npz", **{**data, "heightmap": np.array([Evil(marker)], dtype=object)})
    return d


CASES = {
    # name: (command line with {d} for the folder of bad files, words the one line must contain)
    "weights corrupt": ("evaluate --policy grasp --weights {d}/corrupt.safetensors",
                        ["corrupt.safetensors", "not a valid safetensors"]),
    "weights truncated": ("evaluate --policy grasp --weights {d}/truncated.safetensors",
                          ["truncated.safetensors", "not a valid safetensors"]),
    "weights wrong architecture": ("evaluate --policy grasp --weights {d}/push.safetensors",
                                   ["does not match GraspNets"]),
    "weights missing": ("evaluate --policy grasp --weights {d}/nosuch.safetensors",
                        ["does not exist"]),
    "weights are a pickle": ("evaluate --policy grasp --weights {d}/evil.pkl",
                             ["evil.pkl", "not a valid safetensors"]),
    "weights are a torch pickle": ("demo --policy grasp --weights {d}/evil.pt --out {d}/demo",
                                   ["evil.pt", "not a valid safetensors"]),
    "dataset corrupt": ("pretrain --data {d}/corrupt.npz --out {d}/p.safetensors",
                        ["corrupt.npz"]),
    "dataset truncated": ("pretrain --data {d}/truncated.npz --out {d}/p.safetensors",
                          ["truncated.npz"]),
    "dataset is a pickle": ("pretrain --data {d}/evil.pkl --out {d}/p.safetensors",
                            ["evil.pkl"]),
    "dataset holds objects": ("train grasp --init {d}/good.safetensors --data {d}/objects.npz "
                              "--grasps 1 --out {d}/g.safetensors --run-dir {d}/run",
                              ["objects.npz"]),
    "unknown config key": ("evaluate --episodes 1 --sim no_such_key=1", ["no_such_key"]),
    "unknown gripper key": ("evaluate --episodes 1 --sim gripper.thumbs=2", ["thumbs"]),
    "objects zero": ("evaluate --episodes 1 --objects 0", ["--objects", "positive"]),
    "objects negative via --sim": ("evaluate --episodes 1 --sim num_objects=-3",
                                   ["num_objects", "positive"]),
    "tau above one": ("evaluate --policy full --episodes 1 --threshold 1.5",
                      ["threshold", "[0, 1]"]),
    "tau above one in push training": ("train push --grasp-weights {d}/good.safetensors "
                                       "--threshold 1.5 --pushes 1 --quiet "
                                       "--out {d}/push-out.safetensors --run-dir {d}/push-run",
                                       ["threshold", "[0, 1]"]),
    "tau below zero in a sweep": ("sweep --episodes 1 --thresholds 0.5,-0.1 --out {d}/sweep",
                                  ["thresholds", "[0, 1]"]),
    "workspace too small": ("evaluate --episodes 1 --sim workspace_size=0.1",
                            ["workspace_size", "too small for the gripper"]),
    "unknown flag": ("evaluate --episodes 1 --bogus", ["unrecognized arguments"]),
    "bad executor": ("evaluate --episodes 1 --executor threads", ["--executor"]),
    "workers zero": ("evaluate --episodes 1 --workers 0", ["--workers", "positive"]),
}


BATCH = """
import contextlib, io, json, sys, traceback
from pushgrasp.cli import main
out = {}
for name, argv in json.loads(sys.argv[1]).items():
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            rc = main(argv)
        except SystemExit as e:  # argparse
            rc = e.code
        except BaseException:
            rc = 99
            traceback.print_exc()  # what the interpreter would print
    out[name] = [rc, err.getvalue()]
print(json.dumps(out))
"""

END_TO_END = ("weights corrupt", "dataset is a pickle", "workspace too small")
"""Also run each on its own, exactly as a user would."""


@pytest.fixture(scope="module")
def cli_results(bad_files):
    """Every case through the CLI's main() in one subprocess (one interpreter start-up), and
    the END_TO_END cases each as its own `python -m pushgrasp.cli` process."""
    argvs = {name: cmd.format(d=bad_files).split() for name, (cmd, _) in CASES.items()}
    r = subprocess.run([sys.executable, "-c", BATCH, json.dumps(argvs)], capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    results = {n: subprocess.CompletedProcess(argvs[n], rc, "", err)
               for n, (rc, err) in json.loads(r.stdout.strip().splitlines()[-1]).items()}
    for n in END_TO_END:
        results["process: " + n] = subprocess.run(CLI + argvs[n], capture_output=True, text=True,
                                                  timeout=120)
    return results


@pytest.mark.parametrize("case", list(CASES) + ["process: " + n for n in END_TO_END])
def test_bad_input_is_one_line_naming_the_problem(case, cli_results, bad_files):
    line = one_line_error(cli_results[case])
    for word in CASES[case.removeprefix("process: ")][1]:
        assert word in line, line
    assert not (bad_files / "UNPICKLED").exists(), "a pickle was unpickled"


def test_no_pickle_on_any_load_path():
    """Every loader in the package: safetensors, JSON, npz without pickle, torch weights_only."""
    src = Path(__file__).resolve().parents[1] / "src" / "pushgrasp"
    for path in src.rglob("*.py"):
        text = path.read_text()
        assert "import pickle" not in text and "pickle.load" not in text, path
        assert "allow_pickle=True" not in text, path
        for line in text.splitlines():
            if "torch.load(" in line:
                assert "weights_only=True" in line, f"{path}: {line.strip()}"
            if "np.load(" in line and not line.strip().startswith(("#", '"', "*", "|")):
                assert "allow_pickle=False" in line, f"{path}: {line.strip()}"


@pytest.mark.parametrize("bad, match", [
    (np.full((100, 100), np.nan, np.float32), "NaN"),
    (np.zeros((64, 64), np.float32), "shape"),
    (np.zeros((100, 100, 3), np.float32), "shape"),
])
def test_policies_refuse_nan_or_wrong_shape_heightmaps(bad, match):
    from pushgrasp.agents.grasp import DualBranchGraspPolicy
    from pushgrasp.agents.system import FullSystemPolicy
    from pushgrasp.baselines.vpg.policy import VPGNets, VPGPolicy
    from pushgrasp.models.push import PushNets

    grasp = DualBranchGraspPolicy(nets=GraspNets())
    for policy in (grasp, FullSystemPolicy(grasp, PushNets()), VPGPolicy(nets=VPGNets())):
        policy.reset(0)
        with pytest.raises(ValueError, match=match if not isinstance(policy, VPGPolicy)
                           else "heightmap"):
            policy.act({"heightmap": bad}, {})


# --------------------------------------------------------------------------- physics blow-up
def test_physics_blow_up_ends_only_its_episode(monkeypatch):
    from pushgrasp.env import ClutterEnv
    from pushgrasp.sim import primitives
    from pushgrasp.sim.scene import SimError

    seeds = [1_000_000, 1_000_001, 1_000_002]
    clean = evaluate("oracle", seeds, env_kwargs={"num_objects": 2}, progress=False,
                     executor="inprocess")
    current = {}
    reset, grasp = ClutterEnv.reset, primitives.grasp

    def tracking_reset(self, *, seed=None, options=None):
        current["seed"] = seed
        return reset(self, seed=seed, options=options)

    def exploding_grasp(scene, *a, **kw):
        if current["seed"] == seeds[1]:
            raise SimError("injected blow-up: block 0 flung 3.1 m away")
        return grasp(scene, *a, **kw)

    monkeypatch.setattr(ClutterEnv, "reset", tracking_reset)
    monkeypatch.setattr(primitives, "grasp", exploding_grasp)
    records = evaluate("oracle", seeds, env_kwargs={"num_objects": 2}, progress=False,
                       executor="inprocess")
    assert records[1].end_reason == "sim_error" and "injected" in records[1].sim_error
    assert records[1].actions == 1 and not records[1].cleared
    strip = lambda r: {k: v for k, v in r.__dict__.items() if k not in ("seconds", "decision_ms")}
    assert [strip(r) for r in (records[0], records[2])] == [strip(r) for r in (clean[0], clean[2])]
    s = summarize(records, "oracle")
    assert s["sim_errors"] == 1 and s["episodes"] == 3 and s["failed_episodes"] == 0


# --------------------------------------------------------------------------- crash-safe training
GRASP_SCRIPT = """
import sys
from pushgrasp.train.grasp_rl import GraspRLConfig, run_grasp_rl
init, folder, grasps = sys.argv[1], sys.argv[2], int(sys.argv[3])
cfg = GraspRLConfig(grasps=grasps, num_objects=2, warmup=4, batch_size=4, position_batch=2,
                    replay_capacity=64, checkpoint_every=3, bc_weight=0.0)
card = run_grasp_rl(init, folder + "/grasp.safetensors", cfg, folder + "/run", None,
                    resume="--resume" in sys.argv, progress=False)
print("DONE", card["steps"])
"""

PUSH_SCRIPT = """
import sys
from pushgrasp.train.push_rl import PushRLConfig, run_push_rl
init, folder, pushes = sys.argv[1], sys.argv[2], int(sys.argv[3])
cfg = PushRLConfig(pushes=pushes, objects=2, threshold=1.0, warmup=4, batch_size=4,
                   updates_per_push=1, replay_capacity=64, checkpoint_every=3)
card = run_push_rl(init, folder + "/push.safetensors", cfg, folder + "/run",
                   resume="--resume" in sys.argv, progress=False)
print("DONE", card["steps"])
"""


def kill_after_checkpoint(script, args, run_dir: Path, checkpoints: int = 2, timeout=90):
    """Start a training subprocess; SIGKILL it once `checkpoints` checkpoints were written."""
    p = subprocess.Popen([sys.executable, "-c", script, *args], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    ckpt, seen, last, t0 = run_dir / "latest", 0, None, time.time()  # updated by every commit
    while time.time() - t0 < timeout and p.poll() is None:
        m = ckpt.stat().st_mtime_ns if ckpt.exists() else None
        if m is not None and m != last:
            seen, last = seen + 1, m
            if seen >= checkpoints:
                time.sleep(0.05 * checkpoints)  # land anywhere: in a rollout or mid-write
                break
        time.sleep(0.01)
    assert p.poll() is None, f"training ended before it could be killed: {p.communicate()}"
    p.send_signal(signal.SIGKILL)
    p.wait()
    assert p.returncode == -signal.SIGKILL


def test_grasp_training_killed_twice_resumes_and_completes(tmp_path, grasp_init):
    from pushgrasp.train.grasp_rl import GraspRLConfig, GraspTrainer

    total, run = 40, tmp_path / "run"
    args = [str(grasp_init), str(tmp_path), str(total)]
    steps = []
    for attempt in range(2):
        kill_after_checkpoint(GRASP_SCRIPT, args + (["--resume"] if attempt else []), run,
                              checkpoints=2 + attempt)
        # what a kill leaves on disk is always a loadable checkpoint
        trainer = GraspTrainer(GraspRLConfig(grasps=total, num_objects=2, replay_capacity=64),
                               GraspNets(), run)
        trainer.load_checkpoint()
        trainer.writer.close()
        steps.append(trainer.step)
        assert 0 < trainer.step < total
    assert steps[1] > steps[0]  # the second run continued from the first one's checkpoint
    r = subprocess.run([sys.executable, "-c", GRASP_SCRIPT, *args, "--resume"],
                       capture_output=True, text=True, timeout=180)
    assert r.returncode == 0, r.stderr[-2000:]
    assert f"DONE {total}" in r.stdout
    card = json.loads((tmp_path / "grasp.json").read_text())
    assert card["steps"] == total


def test_push_training_killed_resumes_and_completes(tmp_path, grasp_init):
    total, run = 24, tmp_path / "run"
    args = [str(grasp_init), str(tmp_path), str(total)]
    kill_after_checkpoint(PUSH_SCRIPT, args, run, checkpoints=2)
    r = subprocess.run([sys.executable, "-c", PUSH_SCRIPT, *args, "--resume"],
                       capture_output=True, text=True, timeout=180)
    assert r.returncode == 0, r.stderr[-2000:]
    steps = int(r.stdout.split("DONE")[1])
    assert steps >= total
    assert (tmp_path / "push.safetensors").is_file()


def test_resume_never_unpickles_a_crafted_checkpoint(tmp_path, grasp_init):
    """A run dir whose checkpoint state files are crafted pickles (with manifests that match
    them): --resume refuses it in one line."""
    import hashlib

    run = tmp_path / "run"
    r = subprocess.run([sys.executable, "-c", GRASP_SCRIPT, str(grasp_init), str(tmp_path), "4"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    marker = tmp_path / "UNPICKLED"
    for folder in run.glob("checkpoint-*"):
        torch.save(Evil(marker), folder / "state.safetensors")
        manifest = json.loads((folder / "MANIFEST.json").read_text())
        data = (folder / "state.safetensors").read_bytes()
        manifest["files"]["state.safetensors"] = {"sha256": hashlib.sha256(data).hexdigest(),
                                                  "bytes": len(data)}
        (folder / "MANIFEST.json").write_text(json.dumps(manifest))
    # The grasp CLI's --resume path, with the same tiny run dir.
    r = subprocess.run(CLI + ["train", "grasp", "--init", str(grasp_init), "--grasps", "8",
                              "--bc-weight", "0", "--run-dir", str(run), "--resume", "--quiet",
                              "--out", str(tmp_path / "g2.safetensors")],
                       capture_output=True, text=True, timeout=120)
    line = one_line_error(r)
    assert "checkpoint" in line
    assert not marker.exists()


def test_write_json_is_atomic(tmp_path, monkeypatch):
    """An interrupted write leaves the previous file intact and no temp file behind."""
    from pushgrasp.eval import evaluate as ev

    path = tmp_path / "summary.json"
    ev.write_json({"episodes": 1}, path)

    def broken_dump(obj, f, **kw):
        f.write('{"episodes": 2, "trunc')
        raise KeyboardInterrupt

    monkeypatch.setattr(ev.json, "dump", broken_dump)
    with pytest.raises(KeyboardInterrupt):
        ev.write_json({"episodes": 2}, path)
    assert json.loads(path.read_text()) == {"episodes": 1}
    assert list(tmp_path.iterdir()) == [path]
