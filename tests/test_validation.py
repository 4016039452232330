"""Bad input is refused before any work starts, and outputs are never half-written (issue 11).

One regression test per row of the issue's table that concerns configs, scenes, actions and
output paths, and Hypothesis properties over config fields, scene dicts and actions. None of
the refusals reaches the physics: every check runs before an episode (or a reset) starts.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pushgrasp import outputs, scenes
from pushgrasp.cli import main
from pushgrasp.config import ConfigError, GripperConfig, SimConfig
from pushgrasp.env import ClutterEnv

FAST = settings(max_examples=25, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture])


@pytest.fixture
def no_episode(monkeypatch):
    """Fail loudly if anything builds an env (no episode may start for refused input)."""
    def refuse(*args, **kwargs):
        raise AssertionError("an env was built: the input was not refused up front")

    monkeypatch.setattr(ClutterEnv, "__init__", refuse)


def one_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def listing(folder) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


# --------------------------------------------------------------------------- output paths
FILE_COMMANDS = {
    "evaluate": ["evaluate", "--policy", "oracle", "--episodes", "1", "--workers", "1"],
    "explain": ["explain", "--policy", "oracle"],
    "benchmark": ["benchmark", "--objects", "1", "--repeats", "1"],
    "latency": ["latency", "--decisions", "1"],
}
DIR_COMMANDS = {
    "table": ["table", "--episodes", "1", "--rows", "oracle", "--workers", "1"],
    "sweep": ["sweep", "--episodes", "1", "--workers", "1"],
    "demo": ["demo", "--policy", "oracle", "--seed", "1"],
}


@pytest.mark.parametrize("command", list(FILE_COMMANDS) + list(DIR_COMMANDS))
@pytest.mark.parametrize("where", ["existing-other-kind", "under-a-file", "read-only"])
def test_bad_output_path_is_refused_before_any_episode(command, where, tmp_path, capsys,
                                                       monkeypatch, no_episode):
    """--out in a read-only folder, on an existing folder (file expected) or file (folder
    expected), or under a file: one line naming --out, exit 2, nothing created."""
    argv = (FILE_COMMANDS | DIR_COMMANDS)[command]
    (tmp_path / "a_file").write_text("x")
    (tmp_path / "a_folder").mkdir()
    (tmp_path / "ro").mkdir()
    if where == "existing-other-kind":
        out, word = (tmp_path / ("a_folder" if command in FILE_COMMANDS else "a_file"),
                     "folder" if command in FILE_COMMANDS else "is a file")
    elif where == "under-a-file":
        out, word = tmp_path / "a_file" / "sub" / "out.json", "is a file, not a folder"
    else:
        out, word = tmp_path / "ro" / "out", "not writable"
        real = os.access
        monkeypatch.setattr(outputs.os, "access",
                            lambda p, mode: False if str(p).startswith(str(tmp_path / "ro"))
                            else real(p, mode))
    before = listing(tmp_path)
    monkeypatch.chdir(tmp_path)
    assert main([*argv, "--out", str(out)]) == 2
    line = one_line(capsys)
    assert "--out" in line and word in line, line
    assert listing(tmp_path) == before


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into a read-only folder")
def test_really_read_only_folder_is_refused(tmp_path, capsys, no_episode):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        assert main(["benchmark", "--objects", "1", "--out", str(ro / "b.json")]) == 2
        assert "not writable" in one_line(capsys)
    finally:
        ro.chmod(0o755)


def test_output_checks_accept_what_they_should(tmp_path):
    assert outputs.check_file(tmp_path / "new" / "deeper" / "x.json").endswith("x.json")
    assert outputs.check_dir(tmp_path) == str(tmp_path)
    assert outputs.check_dir(tmp_path / "new" / "folder")
    (tmp_path / "f.json").write_text("{}")
    assert outputs.check_file(tmp_path / "f.json")
    with pytest.raises(ConfigError, match="must name a file"):
        outputs.check_file(str(tmp_path) + os.sep)


def test_failed_demo_leaves_no_output_folder(tmp_path, capsys, monkeypatch):
    """A demo that fails mid-episode removes what it created (no empty folder)."""
    def broken(*args, **kwargs):
        raise ValueError("injected failure mid-episode")

    monkeypatch.setattr(ClutterEnv, "step", broken)
    out = tmp_path / "nested" / "demo"
    assert main(["demo", "--policy", "oracle", "--objects", "1", "--seed", "3",
                 "--out", str(out)]) == 2
    assert "injected" in one_line(capsys)
    assert listing(tmp_path) == []


def test_failed_table_leaves_no_half_written_folder(tmp_path, monkeypatch):
    """table writes md/csv/json/png together: a failure while writing them leaves none."""
    from pushgrasp.eval import table

    row = {"key": "oracle", "label": "Oracle", "policy": "oracle", "policy_kwargs": {},
           "published": None, "available": False, "reason": "stub"}
    monkeypatch.setattr(table, "run_rows", lambda *a, **k: [row])

    def broken_plot(*args, **kwargs):
        raise RuntimeError("disk full while drawing")

    monkeypatch.setattr(table, "plot_table", broken_plot)
    out = tmp_path / "t"
    with pytest.raises(RuntimeError, match="disk full"):
        table.make_table(1, objects=1, out=str(out), progress=False)
    assert listing(tmp_path) == []
    monkeypatch.undo()
    monkeypatch.setattr(table, "run_rows", lambda *a, **k: [row])
    table.make_table(1, objects=1, out=str(out), progress=False)
    assert listing(out) == ["table.csv", "table.json", "table.md", "table.png"]


# --------------------------------------------------------------------------- strict JSON, atomic
def strict_load(path):
    def refuse(token):
        raise ValueError(f"not strict JSON: {token}")

    return json.loads(open(path).read(), parse_constant=refuse)


def test_write_json_is_strict_nan_becomes_null_with_a_reason(tmp_path):
    path = tmp_path / "r.json"
    outputs.write_json(path, {"grasp_success": float("nan"), "ok": 1.5, "rate": np.float32(0.5),
                              "ci": [1.0, float("inf")], "nested": {"x": -math.inf},
                              "arr": np.array([1, 2]), "tup": (1, 2)})
    data = strict_load(path)
    assert data["grasp_success"] is None and "NaN" in data["grasp_success_reason"]
    assert data["ok"] == 1.5 and data["rate"] == 0.5 and "ok_reason" not in data
    assert data["ci"] == [1.0, None] and "ci_reason" in data
    assert data["nested"] == {"x": None, "x_reason": data["nested"]["x_reason"]}
    assert data["arr"] == [1, 2] and data["tup"] == [1, 2]
    assert listing(tmp_path) == ["r.json"]


def test_evaluate_json_is_strict_when_a_metric_is_undefined(tmp_path, monkeypatch):
    """A summary holding NaN (e.g. grasp success over episodes with no grasp) is written as
    valid JSON."""
    import pushgrasp.eval.evaluate as ev

    real = ev.Jobs.summarize
    monkeypatch.setattr(ev.Jobs, "summarize",
                        lambda self, recs, policy="": {**real(self, recs, policy),
                                                       "grasp_success": float("nan")})
    out = tmp_path / "e.json"
    assert main(["evaluate", "--policy", "oracle", "--episodes", "1", "--objects", "1",
                 "--workers", "1", "--out", str(out)]) == 0
    data = strict_load(out)
    assert data["grasp_success"] is None and data["grasp_success_reason"]


def test_atomic_dir_commits_as_a_unit_or_leaves_nothing(tmp_path):
    target = tmp_path / "a" / "b" / "out"
    with pytest.raises(KeyboardInterrupt):
        with outputs.atomic_dir(target) as tmp:
            (tmp / "one.txt").write_text("1")
            raise KeyboardInterrupt
    assert listing(tmp_path) == []
    with outputs.atomic_dir(target) as tmp:
        (tmp / "one.txt").write_text("1")
        (tmp / "two.txt").write_text("2")
    assert listing(target) == ["one.txt", "two.txt"]
    (target / "keep.txt").write_text("k")
    with outputs.atomic_dir(target) as tmp:  # an existing folder: same names replaced
        (tmp / "one.txt").write_text("new")
    assert (target / "one.txt").read_text() == "new" and (target / "keep.txt").is_file()
    assert listing(target.parent) == ["out", "out/keep.txt", "out/one.txt", "out/two.txt"]


# --------------------------------------------------------------------------- config values
CONFIG_CASES = {
    # --sim / --objects / --seed value → words the one line must hold
    "workspace_size=nan": ["sim.workspace_size", "finite"],
    "drop_height=-1": ["sim.drop_height"],
    "settle_time=-1": ["sim.settle_time"],
    "block_friction=-1": ["sim.block_friction"],
    "timestep=nan": ["sim.timestep", "(0, 0.01]"],
    "timestep=1.0": ["sim.timestep", "(0, 0.01]"],
    "gripper.finger_force=-20": ["sim.gripper.finger_force"],
    "block_density=0": ["sim.block_density"],
    "gripper.max_opening=-1": ["sim.gripper.max_opening"],
    "heightmap_size=100000": ["sim.heightmap_size"],
    "camera=kinect": ["sim.camera"],
    "scene_family=heap": ["sim.scene_family"],
    "mixture_weights=1,nan,1,1": ["sim.mixture_weights"],
    "mixture_weights=1,1,1": ["sim.mixture_weights"],
    "finger_friction_range=1.2,0.4": ["sim.finger_friction_range"],
    "num_objects=2.5": ["num_objects", "integer"],
}


@pytest.mark.parametrize("value", list(CONFIG_CASES))
def test_bad_sim_value_is_one_line_exit_2_before_any_episode(value, tmp_path, capsys,
                                                             monkeypatch, no_episode):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "e.json"
    assert main(["evaluate", "--policy", "oracle", "--episodes", "1", "--workers", "1",
                 "--sim", value, "--out", str(out)]) == 2
    line = one_line(capsys)
    for word in CONFIG_CASES[value]:
        assert word in line, line
    assert listing(tmp_path) == []  # no output, no MUJOCO_LOG.TXT


@pytest.mark.parametrize("argv, words", [
    (["evaluate", "--objects", "500"], ["--objects", "100"]),
    (["evaluate", "--seed", "-1"], ["--seed", "≥ 0"]),
    (["demo", "--seed", "-1"], ["--seed"]),
    (["sweep", "--seed", "-1"], ["--seed"]),
    (["latency", "--objects", "500"], ["--objects"]),
    (["benchmark", "--objects", "10,500"], ["--objects"]),
    (["benchmark", "--objects", "2.5"], ["--objects", "integers"]),
    (["render-depth", "--tilt", "nan", "--out-dir", "{tmp}/d"], ["--tilt"]),
])
def test_bad_command_line_values(argv, words, tmp_path, capsys, monkeypatch, no_episode):
    monkeypatch.chdir(tmp_path)
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    assert main(argv) == 2
    line = one_line(capsys)
    for word in words:
        assert word in line, line
    assert listing(tmp_path) == []


# --------------------------------------------------------------------------- training commands
TRAINERS = {"collect": "pushgrasp.train.collect:collect",
            "pretrain": "pushgrasp.train.pretrain:run_pretrain",
            "train grasp": "pushgrasp.train.grasp_rl:run_grasp_rl",
            "train push": "pushgrasp.train.push_rl:run_push_rl",
            "train-vpg": "pushgrasp.baselines.vpg.train:run_vpg_training",
            "pipeline": "pushgrasp.train.pipeline:run_pipeline"}


@pytest.fixture
def no_training(monkeypatch):
    """Fail loudly if a training stage starts (refused input must stop before any work)."""
    import importlib

    for target in TRAINERS.values():
        module, name = target.split(":")

        def refuse(*args, _name=name, **kwargs):
            raise AssertionError(f"{_name} ran: the input was not refused up front")

        monkeypatch.setattr(importlib.import_module(module), name, refuse)


@pytest.mark.parametrize("where", ["under-a-file", "existing-folder"])
def test_train_grasp_out_is_refused_before_training(where, tmp_path, capsys, monkeypatch,
                                                    no_training):
    """`train grasp --out` under a file, or onto an existing folder: one line naming --out,
    exit 2, nothing created (not the default --run-dir either)."""
    (tmp_path / "a_file").write_text("x")
    (tmp_path / "a_folder").mkdir()
    out, word = ((tmp_path / "a_file" / "g.safetensors", "is a file, not a folder")
                 if where == "under-a-file" else (tmp_path / "a_folder", "is a folder"))
    before = listing(tmp_path)
    monkeypatch.chdir(tmp_path)
    assert main(["train", "grasp", "--grasps", "1", "--quiet", "--out", str(out)]) == 2
    line = one_line(capsys)
    assert line.startswith("pushgrasp train: error: --out") and word in line, line
    assert listing(tmp_path) == before


@pytest.mark.parametrize("argv, words", [
    (["collect", "--episodes", "0"], ["--episodes", "positive"]),
    (["collect", "--workers", "0"], ["--workers", "positive"]),
    (["collect", "--seed-start", "-1"], ["--seed-start", "≥ 0"]),
    (["collect", "--out", "{dir}"], ["--out", "is a folder"]),
    (["collect", "--out", "{file}/sub/d.npz"], ["--out", "is a file, not a folder"]),
    (["pretrain", "--epochs", "0"], ["--epochs", "positive"]),
    (["pretrain", "--seed", "-1"], ["--seed", "≥ 0"]),
    (["pretrain", "--lr", "nan"], ["--lr", "positive"]),
    (["pretrain", "--run-dir", "{file}/x"], ["--run-dir", "is a file, not a folder"]),
    (["pretrain", "--out", "{dir}"], ["--out", "is a folder"]),
    (["train", "grasp", "--grasps", "0"], ["--grasps", "positive"]),
    (["train", "grasp", "--grasps", "-5"], ["--grasps", "positive"]),
    (["train", "grasp", "--seed", "-1"], ["--seed", "≥ 0"]),
    (["train", "grasp", "--checkpoint-every", "-1"], ["--checkpoint-every", "≥ 0"]),
    (["train", "grasp", "--objects", "0"], ["--objects", "positive"]),
    (["train", "grasp", "--run-dir", "{file}"], ["--run-dir", "is a file"]),
    (["train", "push", "--pushes", "0"], ["--pushes", "positive"]),
    (["train", "push", "--max-episodes", "0"], ["--max-episodes", "positive"]),
    (["train", "push", "--threshold", "1.5"], ["--threshold", "[0, 1]"]),
    (["train", "push", "--seed", "-3"], ["--seed", "≥ 0"]),
    (["train", "push", "--out", "{file}/p.safetensors"], ["--out", "is a file, not a folder"]),
    (["train-vpg", "--steps", "0"], ["--steps", "positive"]),
    (["vpg-train", "--steps", "0"], ["--steps", "positive"]),
    (["train-vpg", "--seed", "-1"], ["--seed", "≥ 0"]),
    (["train-vpg", "--out", "{dir}"], ["--out", "is a folder"]),
    (["train-vpg", "--run-dir", "{file}"], ["--run-dir", "is a file"]),
    (["pipeline", "--episodes", "0"], ["--episodes", "positive"]),
    (["pipeline", "--epochs", "0"], ["--epochs", "positive"]),
    (["pipeline", "--grasps", "0"], ["--grasps", "positive"]),
    (["pipeline", "--pushes", "-1"], ["--pushes", "≥ 0"]),
    (["pipeline", "--out-dir", "{file}"], ["--out-dir", "is a file"]),
    (["pipeline", "--data", "{file}/d.npz"], ["--data", "is a file, not a folder"]),
])
def test_training_commands_refuse_bad_values_before_any_work(argv, words, tmp_path, capsys,
                                                            monkeypatch, no_training):
    """Budgets, seeds and output paths of collect, pretrain, train grasp|push, train-vpg and
    pipeline: one line on stderr naming the flag, exit 2, nothing created."""
    (tmp_path / "a_file").write_text("x")
    (tmp_path / "a_dir").mkdir()
    argv = [a.replace("{file}", str(tmp_path / "a_file")).replace("{dir}", str(tmp_path / "a_dir"))
            for a in argv]
    before = listing(tmp_path)
    monkeypatch.chdir(tmp_path)  # the default outputs (data/, runs/) would land here
    assert main([*argv, "--quiet"] if argv[0] != "pipeline" else argv) == 2
    line = one_line(capsys)
    for word in words:
        assert word in line, line
    assert listing(tmp_path) == before


def test_training_commands_accept_their_defaults(tmp_path, monkeypatch):
    """The checks refuse only bad input: each command's defaults reach its training stage."""
    import importlib

    reached = []
    for target in TRAINERS.values():
        module, name = target.split(":")
        monkeypatch.setattr(importlib.import_module(module), name,
                            lambda *a, _name=name, **k: reached.append(_name) or 1 / 0)
    monkeypatch.chdir(tmp_path)
    for argv in (["collect"], ["pretrain"], ["train", "grasp"], ["train", "push"],
                 ["train-vpg"], ["pipeline"]):
        with pytest.raises(ZeroDivisionError):
            main(argv)
    assert reached == [t.split(":")[1] for t in TRAINERS.values()]
    assert listing(tmp_path) == []


def _subparsers(parser):
    import argparse

    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return action.choices
    return {}


def test_every_training_option_has_a_help_string():
    from pushgrasp.cli import build_parser

    commands = _subparsers(build_parser())
    parsers = {name: commands[name] for name in ("collect", "pretrain", "pipeline", "train-vpg")}
    parsers.update({f"train {stage}": p for stage, p in _subparsers(commands["train"]).items()})
    assert set(parsers) == {"collect", "pretrain", "pipeline", "train-vpg", "train grasp",
                            "train push", "train push-teacher"}
    for name, parser in parsers.items():
        bare = [a.option_strings[-1] for a in parser._actions if not (a.help or "").strip()]
        assert not bare, f"{name}: {bare} have no help"


def test_process_refuses_nan_workspace_without_mujoco_log(tmp_path):
    """As a user runs it: exit 2, one line, no traceback, nothing in the working folder."""
    r = subprocess.run([sys.executable, "-m", "pushgrasp.cli", "evaluate", "--episodes", "1",
                        "--sim", "workspace_size=nan", "--out", "x.json"], cwd=tmp_path,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "sim.workspace_size" in r.stderr
    assert listing(tmp_path) == []


def test_sim_parses_bools_strings_and_tuples():
    from pushgrasp.cli import _parse_sim
    from pushgrasp.overrides import parse_value

    cfg = _parse_sim(["scene_family=dense", "camera=projected", "mixture_weights=0.1,0.2,0.3,0.4",
                      "gripper.home=0.6,-0.6,0.3", "timestep=0.001"])["sim"]
    assert cfg.scene_family == "dense" and cfg.camera == "projected"
    assert cfg.mixture_weights == (0.1, 0.2, 0.3, 0.4) and cfg.gripper.home == (0.6, -0.6, 0.3)
    assert parse_value("x", False, "True") is True and parse_value("x", True, "off") is False
    with pytest.raises(ConfigError, match="true or false"):
        parse_value("x", False, "maybe")
    with pytest.raises(ConfigError, match="gripper.home"):
        _parse_sim(["gripper.home=0.1,0.1,0.3"])  # inside the workspace: under falling blocks


def test_evaluate_announces_its_defaults(capsys):
    assert main(["evaluate", "--objects", "1", "--episodes", "1", "--workers", "1"]) == 0
    line = [s for s in capsys.readouterr().out.splitlines() if "defaults" in s]
    assert len(line) == 1 and "--policy oracle" in line[0] and "--episodes" not in line[0]
    assert main(["evaluate", "--objects", "1", "--policy", "random", "--workers", "1",
                 "--episodes", "1"]) == 0
    assert "defaults" not in capsys.readouterr().out


def test_help_shows_defaults_policy_names_and_weights_semantics(capsys):
    from pushgrasp.agents.registry import names

    with pytest.raises(SystemExit):
        main(["evaluate", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for name in names():
        assert name in text
    assert "(default: 1000000)" in text or "1000000" in text
    assert "full → the push agent" in text and "announced when not given" in text
    with pytest.raises(SystemExit):
        main(["sweep", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "(default: 100)" in text and "push agent" in text
    with pytest.raises(SystemExit) as e:
        main(["evaluate", "--policy", "nosuch"])
    assert e.value.code == 2 and "invalid choice" in capsys.readouterr().err


# --------------------------------------------------------------------------- config properties
def _numeric_fields(cls):
    return [f.name for f in dataclasses.fields(cls)
            if f.type in ("int", "float") and f.name != "gripper"]


SIM_FIELDS = _numeric_fields(SimConfig)
GRIP_FIELDS = _numeric_fields(GripperConfig)
BAD = st.sampled_from([float("nan"), float("inf"), -float("inf"), -1.0, -1e9, 1e12, True])


@FAST
@given(field=st.sampled_from(SIM_FIELDS + [f"gripper.{g}" for g in GRIP_FIELDS]), value=BAD)
def test_any_non_finite_negative_or_huge_field_is_refused_by_name(field, value):
    grip = field.startswith("gripper.")
    name = field.split(".", 1)[-1]
    # valid-looking fields that accept a huge value: rates and gains with no physical limit
    unlimited = {"drop_damping", "finger_force", "finger_friction", "finger_kp", "finger_damping",
                 "block_friction", "block_density", "settle_speed", "escape_distance"}
    if value == 1e12 and name in unlimited:
        return
    if grip:
        cfg = SimConfig(gripper=dataclasses.replace(GripperConfig(), **{name: value}))
    else:
        cfg = dataclasses.replace(SimConfig(), **{name: value})
    with pytest.raises(ConfigError) as err:
        cfg.validate()
    msg = str(err.value)
    assert name in msg, msg


@FAST
@given(values=st.fixed_dictionaries({
    "timestep": st.floats(allow_nan=True, allow_infinity=True),
    "workspace_size": st.floats(allow_nan=True, allow_infinity=True),
    "drop_height": st.floats(allow_nan=True, allow_infinity=True),
    "num_objects": st.integers(-5, 200),
    "heightmap_size": st.integers(-5, 2000),
}))
def test_config_validation_only_ever_raises_config_error(values):
    """Whatever the numbers, validate either accepts a config whose numbers are all finite and
    in range, or raises ConfigError: never another exception, never a silent NaN."""
    cfg = dataclasses.replace(SimConfig(), **values)
    try:
        cfg.validate()
    except ConfigError:
        return
    assert 0 < cfg.timestep <= 0.01 and math.isfinite(cfg.workspace_size)
    assert 0 <= cfg.drop_height <= 1 and 1 <= cfg.num_objects <= 100
    assert 16 <= cfg.heightmap_size <= 512


# --------------------------------------------------------------------------- scenes
@pytest.fixture(scope="module")
def env():
    e = ClutterEnv(num_objects=1)
    e.reset(seed=0)
    return e


def env_state(e) -> tuple:
    return (e.scene.data.qpos.copy(), json.dumps(e.np_random.bit_generator.state, default=str),
            dict(e._counts), e._done, e.scene.active.copy(), e.heightmap)


def same_state(a, b) -> bool:
    return (np.array_equal(a[0], b[0]) and a[1:4] == b[1:4] and np.array_equal(a[4], b[4])
            and np.array_equal(a[5], b[5]))


ONE = {"half_sizes": [[0.02, 0.02, 0.02]], "poses": [[0.0, 0.0, 0.02, 1, 0, 0, 0]]}
SCENE_CASES = {
    "empty dict": ({}, "half_sizes"),
    "a list": ([ONE], "must be a dict"),
    "missing poses": ({"half_sizes": ONE["half_sizes"]}, "poses"),
    "zero blocks": ({"half_sizes": [], "poses": []}, "non-empty"),
    "wrong rgb count": ({**ONE, "rgb": [[1, 0]]}, "rgb"),
    "rgb for two blocks": ({**ONE, "rgb": [[1, 0, 0], [0, 1, 0]]}, "rgb"),
    "3-number pose": ({**ONE, "poses": [[0, 0, 0.02]]}, "poses[0]"),
    "sizes and poses counts differ": ({**ONE, "poses": ONE["poses"] * 2}, "poses has 2"),
    "NaN pose": ({**ONE, "poses": [[float("nan"), 0, 0.02, 1, 0, 0, 0]]}, "poses[0]"),
    "outside the workspace": ({**ONE, "poses": [[0.4, 0, 0.02, 1, 0, 0, 0]]}, "workspace"),
    "two blocks at one spot": ({"half_sizes": ONE["half_sizes"] * 2, "poses": ONE["poses"] * 2},
                               "overlap"),
    "1 m half-size cube": ({"half_sizes": [[1.0, 1.0, 1.0]],
                            "poses": [[0, 0, 1.0, 1, 0, 0, 0]]}, "gripper can ever hold"),
    "sunk into the table": ({**ONE, "poses": [[0, 0, 0.005, 1, 0, 0, 0]]}, "into the table"),
    "unknown field": ({**ONE, "blocks": []}, "unknown field"),
    "strings": ({"half_sizes": "big", "poses": ONE["poses"]}, "half_sizes"),
}


@pytest.mark.parametrize("case", list(SCENE_CASES))
def test_reset_refuses_a_bad_scene_and_leaves_state_unchanged(case, env):
    spec, word = SCENE_CASES[case]
    before = env_state(env)
    with pytest.raises(ValueError, match=None) as err:
        env.reset(seed=5, options={"scene": spec})
    assert word in str(err.value), str(err.value)
    assert same_state(before, env_state(env))


def test_the_same_validator_refuses_the_same_blocks_in_a_scene_file(tmp_path, capsys,
                                                                      no_episode):
    """--scenes and the suites go through scenes.validate, which shares check_blocks."""
    scene = {"name": "s", "description": "two blocks at one spot",
             "blocks": [{"half_size": [0.02] * 3, "pose": [0, 0, 0.02, 1, 0, 0, 0]}] * 2}
    (tmp_path / "s.json").write_text(json.dumps(scene))
    assert main(["evaluate", "--policy", "oracle", "--episodes", "1", "--workers", "1",
                 "--scenes", str(tmp_path / "s.json")]) == 2
    assert "overlap" in one_line(capsys)
    scene["blocks"] = [{"half_size": [0.02] * 3, "pose": [0, 0, 0.02, 1, 0, 0, 0]}]
    (tmp_path / "s.json").write_text(json.dumps(scene))
    # a gripper too narrow for the block, given on the command line, is caught at load too
    assert main(["evaluate", "--policy", "oracle", "--episodes", "1", "--workers", "1",
                 "--scenes", str(tmp_path / "s.json"), "--sim", "gripper.max_opening=0.03",
                 "--sim", "block_min_side=0.01", "--sim", "block_max_side=0.02",
                 "--sim", "dense_max_side=0.05"]) == 2
    assert "gripper can ever hold" in one_line(capsys)


def test_valid_given_scene_still_runs(env):
    obs, info = env.reset(seed=1, options={"scene": {**ONE, "rgb": [[1, 0, 0]]}})
    assert info["num_objects"] == 1 and obs["heightmap"].max() > 0.03


def junk():
    leaf = st.one_of(st.none(), st.booleans(), st.integers(-3, 3), st.text(max_size=3),
                     st.floats(allow_nan=True, allow_infinity=True))
    return st.recursive(leaf, lambda c: st.lists(c, max_size=8) | st.dictionaries(
        st.sampled_from(["half_size", "pose", "rgb", "name", "x"]), c, max_size=3), max_leaves=12)


@FAST
@given(key=st.sampled_from(["half_size", "pose", "rgb", "name", "description", "blocks", None]),
       value=junk(), index=st.integers(0, 20))
def test_scene_validator_only_ever_raises_value_error(key, value, index):
    """Any corruption of a valid scene: validate() accepts it or raises ValueError (never a
    KeyError, TypeError, IndexError), and agrees with the env-options validator."""
    scene = json.loads(json.dumps(scenes.load("grid_3x3")))
    if key in ("name", "description", "blocks"):
        scene[key] = value
    elif key is not None:
        scene["blocks"][index % len(scene["blocks"])][key] = value
    try:
        scenes.validate(scene)
    except ValueError:
        return
    scenes.validate_options(scenes.scene_options(scene))


@FAST
@given(spec=st.dictionaries(st.sampled_from(["half_sizes", "poses", "rgb"]), junk(), max_size=3))
def test_options_validator_only_ever_raises_value_error(spec):
    try:
        half, poses, rgb = scenes.validate_options(spec)
    except ValueError:
        return
    assert half.shape[1] == 3 and poses.shape == (len(half), 7)


@FAST
@given(n=st.integers(1, 6), seed=st.integers(0, 2**16))
def test_accepted_random_layouts_have_no_overlap_and_fit_the_gripper(n, seed):
    rng = np.random.default_rng(seed)
    half = rng.uniform(0.005, 0.04, (n, 3))
    poses = np.concatenate([rng.uniform(-0.3, 0.3, (n, 2)),
                            half[:, 2:] + rng.uniform(0, 0.05, (n, 1)),
                            np.tile([1.0, 0, 0, 0], (n, 1))], 1)
    try:
        scenes.validate_options({"half_sizes": half.tolist(), "poses": poses.tolist()})
    except ValueError:
        return
    assert np.all(np.abs(poses[:, :2]) <= 0.25) and np.all(2 * half.min(1) < 0.065)
    for i in range(n):  # axis-aligned boxes: overlap iff every axis overlaps
        for j in range(i + 1, n):
            gap = np.abs(poses[i, :3] - poses[j, :3]) - half[i] - half[j]
            assert gap.max() >= -scenes.OVERLAP_TOLERANCE - 1e-9


# --------------------------------------------------------------------------- actions
@pytest.mark.parametrize("primitive", [1.7, True, False, "1", None, 2, -1, [0, 1],
                                       np.bool_(True), np.float64(0.5), np.array([1.0, 0.0])])
def test_step_refuses_a_primitive_that_is_not_exactly_0_or_1(primitive, env):
    env.reset(seed=2)
    before = env_state(env)
    with pytest.raises(ValueError, match="primitive"):
        env.step({"primitive": primitive, "pixel": [50, 50], "angle": [0.0]})
    assert same_state(before, env_state(env))


@pytest.mark.parametrize("primitive", [0, 1, np.int64(1), np.array(0), np.array([1]), 1.0])
def test_integral_primitives_are_accepted(primitive, env):
    from pushgrasp.env import _primitive

    assert _primitive(primitive) == int(np.asarray(primitive).reshape(-1)[0])


@FAST
@given(primitive=st.one_of(st.integers(-5, 5), st.floats(allow_nan=True, allow_infinity=True),
                           st.booleans(), st.text(max_size=3), st.none(),
                           st.lists(st.integers(0, 1), max_size=3)),
       pixel=st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32), max_size=3),
       angle=st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=2))
def test_action_validation_only_ever_raises_value_error(primitive, pixel, angle, env):
    """Random actions: _validate accepts exactly the valid ones and raises ValueError on the
    rest, naming the field; it never coerces (True is not 1, 1.7 is not 1)."""
    action = {"primitive": primitive, "pixel": pixel, "angle": angle}
    valid_prim = (not isinstance(primitive, bool) and isinstance(primitive, (int, float))
                  and primitive in (0, 1))
    valid_pixel = (len(pixel) == 2 and all(math.isfinite(p) and 0 <= p <= 99 for p in pixel))
    valid_angle = len(angle) == 1 and math.isfinite(angle[0])
    try:
        prim, px, ang = env._validate(action)
    except ValueError as err:
        assert not (valid_prim and valid_pixel and valid_angle)
        field = ("primitive" if not valid_prim else "pixel" if not valid_pixel else "angle")
        assert field in str(err)
        return
    assert valid_prim and valid_pixel and valid_angle and prim == primitive
