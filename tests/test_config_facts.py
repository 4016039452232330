"""Each shared fact is written once, in config.py: the occupied height, the change height, the
default τ, the workspace bounds and the seed ranges. A test fails if one of their literals
reappears elsewhere in src/ (as a number in the code, not in prose)."""

import ast
from pathlib import Path

import pytest

from pushgrasp import config

SRC = Path(__file__).resolve().parents[1] / "src" / "pushgrasp"

FACTS = {
    0.005: "OCCUPIED_HEIGHT",
    0.01: "CHANGE_HEIGHT",
    0.7: "DEFAULT_THRESHOLD",
    0.25: "WORKSPACE_BOUNDS",
    900_000: "VALIDATION_SEED_START",
    999_999: "VALIDATION_SEED_START",
    1_000_000: "TEST_SEED_START",
    100_000: "VALIDATION_SEED_START (TEST_SEED_START - 100_000)",
}
"""Literal → the config name it must be written as."""

ALLOWED = {
    # The same numbers meaning something else, each named where it is written.
    ("train/td3.py", 0.005): "TD3's soft target-update rate (TD3Config.tau)",
    ("train/td3.py", 0.25): "TD3's target-noise clip (TD3Config.noise_clip)",
    ("sim/primitives.py", 0.005): "the push start's 5 mm back-off behind the fingers",
    ("sim/primitives.py", 0.01): "the finger setpoint 1 cm past closed",
    ("sim/scene.py", 0.005): "the drop's clearance above the blocks below",
    ("sim/scene.py", 0.01): "the palm's offset above the fingers in the MJCF",
    ("sim/rgbd_camera.py", 0.01): "DepthNoise.edge_jump",
    ("sim/families.py", 0.01): "TIGHT_HEIGHT_SPREAD",
    ("agents/system.py", 0.01): "SAME_SURFACE (a block top's height spread)",
    ("rewards.py", 0.01): "D_MIN_UNIT",
    ("train/pretrain.py", 0.25): "augmentation probabilities",
    ("env.py", 0.25): "the push arrow's head length (a quarter of the push)",
    ("eval/drawing.py", 0.25): "the push arrow's head length (a quarter of the push)",
    ("sim/drawing.py", 0.25): "the push arrow's head length (a quarter of the push)",
    ("agents/face_align.py", 0.7): "MIN_RECTANGULARITY (how much of its bounding rectangle a "
                                   "block top fills)",
    ("sim/novel.py", 0.7): "a random sphere's largest radius (arbitrary units, before scaling)",
    ("sim/part_points.py", 0.25): "the ¼ of the rotation-matrix-to-quaternion formula",
    ("sim/shapes.py", 0.005): "FIT_MARGIN (a shape's width below the opening)",
    ("sim/shape_clusters.py", 0.25): "ACROSS_SHARE (a quarter of the shapes lie across their row)",
    ("sim/shape_clusters.py", 0.01): "ROW_OFFSET (a shape 1 cm off its row's line)",
}
"""(module, literal) → what it is there; the module path relative to pushgrasp/."""


def _literals(tree: ast.AST):
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and type(node.value) in (int, float):
            yield node.value, node.lineno  # -0.25 is USub(0.25): the walk reaches the 0.25


def test_each_shared_fact_has_one_home():
    found = []
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC).as_posix()
        if rel == "config.py":
            continue
        for value, line in _literals(ast.parse(path.read_text())):
            if value in FACTS and (rel, value) not in ALLOWED:
                found.append(f"{rel}:{line}: {value!r} — use config.{FACTS[value]}")
    assert not found, "\n".join(found)


NAMES = ("OCCUPIED_HEIGHT", "CHANGE_HEIGHT", "DEFAULT_THRESHOLD", "WORKSPACE_SIZE",
         "WORKSPACE_BOUNDS", "TRAIN_SEED_START", "VALIDATION_SEED_START", "TEST_SEED_START")


def test_no_module_but_config_defines_a_fact_name():
    """A module may import these names (or give them a local alias), never assign one a value."""
    found = []
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC).as_posix()
        if rel == "config.py":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Assign):
                names = [t.id for t in node.targets if isinstance(t, ast.Name)]
                if any(n in NAMES for n in names) and not isinstance(node.value, ast.Name):
                    found.append(f"{rel}:{node.lineno}: {', '.join(names)}")
    assert not found, "\n".join(found)


def test_the_facts_are_in_config():
    assert config.OCCUPIED_HEIGHT == 0.005 and config.CHANGE_HEIGHT == 0.01
    assert config.DEFAULT_THRESHOLD == 0.7
    assert config.WORKSPACE_BOUNDS == (-0.25, 0.25, -0.25, 0.25)
    assert config.SimConfig().workspace_size == config.WORKSPACE_SIZE
    assert (config.TRAIN_SEED_START, config.VALIDATION_SEED_START,
            config.TEST_SEED_START) == (0, 900_000, 1_000_000)


def test_replay_and_perception_defaults_come_from_config():
    import inspect

    from pushgrasp import perception
    from pushgrasp.train import replay

    assert replay.grasp_fields()["heightmap"][0] == (config.SimConfig().heightmap_size,) * 2
    assert replay.grasp_fields()["patch"][0] == (config.PATCH_SIZE,) * 2
    assert replay.push_fields()["patch"][0] == (config.PATCH_SIZE,) * 2
    sig = inspect.signature(perception.heightmap_from_depth)
    assert sig.parameters["workspace"].default == config.WORKSPACE_BOUNDS
    assert sig.parameters["size"].default == config.SimConfig().heightmap_size


@pytest.mark.parametrize("first, count", [(0, 1), (899_999, 1), (0, 900_000), (500_000, 2500)])
def test_training_seeds_below_the_validation_start_pass(first, count):
    config.check_training_seeds(first, count)


@pytest.mark.parametrize("first, count", [(-1, 1), (900_000, 1), (899_999, 2), (999_999, 1),
                                          (1_000_000, 1), (899_000, 2500)])
def test_training_seeds_at_or_above_the_validation_start_are_refused(first, count):
    with pytest.raises(config.ConfigError, match="training range"):
        config.check_training_seeds(first, count)


def test_every_trainer_and_collector_refuses_validation_seeds():
    from pushgrasp.baselines.vpg.train import VPGTrainConfig
    from pushgrasp.train.collect import CollectConfig
    from pushgrasp.train.grasp_rl import GraspRLConfig
    from pushgrasp.train.push_rl import PushRLConfig

    for make in (lambda s: CollectConfig(episodes=10, seed_start=s),
                 lambda s: GraspRLConfig(grasps=10, seed_start=s),
                 lambda s: PushRLConfig(max_episodes=10, seed_start=s),
                 lambda s: VPGTrainConfig(steps=10, seed_start=s)):
        make(899_990).validate()
        for seed in (899_995, 900_000, 999_999):
            with pytest.raises(config.ConfigError, match="training range"):
                make(seed).validate()
