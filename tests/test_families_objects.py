"""The object families (shapes, novel, novel-heldout) and their suites: deterministic per seed,
objects on the table and in the heightmap, the held-out objects out of training's reach, VPG's
cases as a suite, and the box families exactly as before."""

import hashlib

import gymnasium as gym
import numpy as np
import pytest

import pushgrasp  # noqa: F401  (registers the Gymnasium ids)
from pushgrasp.config import ConfigError, SimConfig, replace
from pushgrasp.env import ClutterEnv, make_family_env
from pushgrasp.sim import novel
from pushgrasp.sim.families import OBJECT_FAMILIES, object_specs

N = 6
"""Objects per test scene: small drops keep the tests fast."""


def _state(env: ClutterEnv) -> tuple:
    sc = env.scene
    return (sc.family, [o.name for o in sc.objects], np.round(sc.block_positions(), 9).tobytes())


@pytest.mark.parametrize("family", OBJECT_FAMILIES)
def test_object_families_are_deterministic_per_seed(family):
    a, b = make_family_env(family, num_objects=N), make_family_env(family, num_objects=N)
    a.reset(seed=1_000_003)
    b.reset(seed=1_000_003)
    assert _state(a) == _state(b)
    assert np.array_equal(a.heightmap, b.heightmap)
    a.reset(seed=1_000_004)
    assert _state(a) != _state(b)


@pytest.mark.parametrize("family", OBJECT_FAMILIES)
def test_object_family_scenes_lie_in_the_workspace_and_show_in_the_heightmap(family):
    env = make_family_env(family, num_objects=N)
    _, info = env.reset(seed=1_000_000)
    sc = env.scene
    assert not sc.boxes_only and sc.family == family and len(sc.objects) == N
    assert sc.active.sum() >= N - 1 and sc.in_workspace()[sc.active].all()
    assert info["num_objects"] == sc.active.sum()
    seen = set(np.unique(info["blocks"]["top_view"]).tolist()) - {-1}
    assert seen == set(info["blocks"]["ids"].tolist())  # every object on the table is seen
    assert (env.heightmap > 0).sum() > 40 * N  # each covers well over a block's few pixels


def test_family_defaults_and_gym_ids():
    for gid, family in (("Shapes", "shapes"), ("Novel", "novel"),
                        ("NovelHeldout", "novel-heldout")):
        env = gym.make(f"pushgrasp/{gid}-v1").unwrapped
        assert env.sim_cfg.scene_family == family and env.sim_cfg.num_objects == 12
    assert make_family_env("shapes", num_objects=7).sim_cfg.num_objects == 7  # override
    assert make_family_env("pile").sim_cfg.num_objects == 25


def test_novel_never_draws_a_heldout_object():
    held, train = set(novel.heldout_objects()), set(novel.train_objects())
    assert held and all(k.endswith("0") for k in held)
    assert train and not any(k.endswith("0") for k in train)
    cfg = SimConfig(num_objects=100)
    names = [o.name for seed in range(5)
             for o in object_specs("novel", cfg, np.random.default_rng(seed))]
    vendored = [n.split()[-1] for n in names if n.startswith("random_urdfs")]
    assert len(vendored) > 150 and len(vendored) < len(names)  # generated ones too
    assert not any(k.endswith("0") or k in held for k in vendored)


def test_training_refuses_the_heldout_family():
    from pushgrasp.baselines.vpg.train import VPGTrainConfig
    from pushgrasp.train.collect import CollectConfig
    from pushgrasp.train.grasp_rl import GraspRLConfig
    from pushgrasp.train.pipeline import run_pipeline
    from pushgrasp.train.push_rl import PushRLConfig

    for config in (CollectConfig, GraspRLConfig, PushRLConfig, VPGTrainConfig):
        config(scene_family="novel").validate()  # the training objects are fine
        with pytest.raises(ConfigError, match="held-out") as err:
            config(scene_family="novel-heldout").validate()
        assert "\n" not in str(err.value)
    with pytest.raises(ConfigError, match="held-out"):
        run_pipeline("/nonexistent/out", "/nonexistent/data", 1, 1, 1, 1, family="novel-heldout")
    with pytest.raises(ConfigError, match="mixture_weights"):  # no seventh weight to give it
        SimConfig(mixture_weights=(1, 1, 1, 1, 1, 1, 1)).validate()


def test_vpg_cases_suite_has_eleven_cases_three_episodes_each():
    from pushgrasp import scenes
    from pushgrasp.eval.table import boxes_only, suite_jobs

    assert len(scenes.case_names()) == 11
    jobs = suite_jobs("vpg-cases", 33)
    assert jobs.suite == "vpg-cases" and len(jobs.files) == 11 and jobs.seeds[0] == 1_000_000
    counts = {}
    for seed in jobs.seeds:
        counts[jobs.scenes[seed]["name"]] = counts.get(jobs.scenes[seed]["name"], 0) + 1
    assert len(counts) == 11 and min(counts.values()) >= 3
    assert not boxes_only(jobs) and boxes_only(suite_jobs("challenging", 2))
    assert scenes.load("vpg_case_00")["name"]  # --scene NAME finds a case


def test_the_antipodal_oracle_row_runs_on_objects():
    from pushgrasp.eval.table import run_rows

    (row,) = run_rows(1, "shapes", rows=["oracle-free"], progress=False, objects=3)
    assert row["available"] and row["mean_actions"] > 0 and row["sim_errors"] == 0


# Fingerprints of a few box scenes, computed on main before the object families were added:
# (family the episode drew, blocks on the table, hash of sizes, colours and settled positions).
BOX_FINGERPRINTS = {
    "pile/1000000": ("pile", 8, "36fc7ae1806e"), "pile/7": ("pile", 8, "238b54cf0d86"),
    "dense/1000000": ("dense", 8, "a7bc6f5bc5f2"), "packed/1000001": ("packed", 8, "64ed6b90725d"),
    "tight/1000002": ("tight", 7, "33918188163f"), "mixture/0": ("packed", 8, "fbd36fb9f1ce"),
    "mixture/1": ("packed", 8, "286cd4d27f53"), "mixture/2": ("dense", 8, "854ef2de263c"),
    "mixture/3": ("pile", 8, "26e4b3145b3a"), "mixture/4": ("tight", 8, "7436ddcd6a81"),
    "mixture/5": ("tight", 6, "41b8ef0df821"),
}


@pytest.mark.parametrize("weights", [None, (0.15, 0.25, 0.3, 0.3)])
def test_box_families_are_unchanged(weights):
    got = {}
    for key in BOX_FINGERPRINTS:
        family, seed = key.split("/")
        if weights is not None and family != "mixture":
            continue
        sim = SimConfig(scene_family=family)
        env = ClutterEnv(num_objects=8, sim=sim if weights is None
                         else replace(sim, mixture_weights=weights))
        env.reset(seed=int(seed))
        sc = env.scene
        arr = np.concatenate([sc.blocks.half_sizes.ravel(), sc.blocks.rgb.ravel(),
                              np.round(sc.block_positions()[sc.active], 5).ravel()])
        got[key] = (sc.family, int(sc.active.sum()),
                    hashlib.sha1(np.round(arr, 5).tobytes()).hexdigest()[:12])
    assert got == {k: v for k, v in BOX_FINGERPRINTS.items() if k in got}


def test_mixture_draws_the_object_families_when_weighted():
    from pushgrasp.sim.families import choose_family

    cfg = SimConfig(scene_family="mixture", mixture_weights=(0, 0, 0, 0, 1, 1))
    seen = {choose_family(cfg, np.random.default_rng(s)) for s in range(12)}
    assert seen == {"shapes", "novel"}


def test_the_shipped_full_policy_grasps_on_a_shapes_scene():
    from pushgrasp.agents import make_policy

    env = make_family_env("shapes", num_objects=4)
    obs, info = env.reset(seed=1_000_000)
    policy = make_policy("full", threshold=0.7, sim=env.sim_cfg)
    policy.reset(1_000_000)
    for _ in range(3):  # up to three decisions: at least one of them a grasp
        action = policy.act(obs, info)
        obs, _, terminated, truncated, info = env.step(action)
        if int(action["primitive"]) == 0 or terminated or truncated:
            break
    assert info["grasps"] >= 1 and np.isfinite(env.heightmap).all()


def test_training_mixtures_take_weights_and_cap_object_scenes(tmp_path, capsys):
    import numpy as np

    from pushgrasp.cli import main
    from pushgrasp.config import OBJECT_FAMILY_OBJECTS
    from pushgrasp.sim.scene import Scene
    from pushgrasp.train.collect import CollectConfig

    cfg = CollectConfig(episodes=1, mixture_weights=(0, 0, 0, 0, 1, 0)).sim()
    assert cfg.mixture_weights == (0, 0, 0, 0, 1, 0) and cfg.num_objects == 25
    scene = Scene(cfg)
    scene.reset(np.random.default_rng(0))
    # a mixture's 25 is the block piles' count: its shapes scenes hold the family's own
    assert scene.family == "shapes" and len(scene.active) == OBJECT_FAMILY_OBJECTS
    assert main(["pipeline", "--mixture", "1,x", "--out-dir", str(tmp_path / "p"),
                 "--data", str(tmp_path / "d.npz")]) == 2
    assert "--mixture must be comma-separated numbers, got '1,x'" in capsys.readouterr().err
