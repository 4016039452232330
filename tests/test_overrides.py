"""--set KEY=VALUE: every config field settable from the command line, recorded in the card."""

import json

import pytest

from pushgrasp import overrides
from pushgrasp.config import ConfigError
from pushgrasp.train.grasp_rl import GraspRLConfig
from pushgrasp.train.push_rl import PushRLConfig


def test_set_reaches_nested_fields_with_their_types():
    cfg = overrides.apply(GraspRLConfig(), ["td3.actor_lr=3e-4", "explore_clearance=false",
                                            "grasps=12", "camera=projected-noisy"])
    assert cfg.td3.actor_lr == 3e-4 and cfg.explore_clearance is False and cfg.grasps == 12
    assert cfg.camera == "projected-noisy" and cfg.sim().camera == "projected-noisy"
    assert GraspRLConfig().td3.actor_lr == 1e-4  # the default is left alone
    assert set(overrides.settable(PushRLConfig())) >= {"td3.critic_lr", "push_noise", "camera"}


@pytest.mark.parametrize("item, message", [
    ("nosuch=1", "no such field of GraspRLConfig"),
    ("grasps=many", "grasps must be an integer"),
    ("td3.tau=fast", "td3.tau must be a number"),
    ("explore_clearance=maybe", "explore_clearance must be true or false"),
    ("grasps", "expects KEY=VALUE"),
])
def test_bad_keys_and_values_name_themselves(item, message):
    with pytest.raises(ConfigError, match=message):
        overrides.apply(GraspRLConfig(), [item])


def test_train_grasp_takes_set_and_records_the_resolved_config_in_the_card(tmp_path, capsys,
                                                                          grasp_init):
    from pushgrasp.cli import main

    init = grasp_init
    out = tmp_path / "g.safetensors"
    args = ["train", "grasp", "--init", str(init), "--bc-weight", "0", "--objects", "2",
            "--grasps", "4", "--quiet", "--run-dir", str(tmp_path / "run"), "--out", str(out),
            "--set", "warmup=3", "--set", "batch_size=4", "--set", "position_batch=2",
            "--set", "replay_capacity=32", "--set", "td3.actor_lr=0.002"]
    assert main(args) == 0
    card = json.loads(out.with_suffix(".json").read_text())
    assert card["grasp_rl_config"]["td3"]["actor_lr"] == 0.002
    assert card["grasp_rl_config"]["warmup"] == 3 and card["sim_config"]["num_objects"] == 2
    capsys.readouterr()
    assert main(args[:-1] + ["td3.actor_lr=fast"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "td3.actor_lr must be a number" in err
