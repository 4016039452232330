"""Scene suites on the command line: table --suite, evaluate/sweep --family/--layout/--scenes,
demo/explain --scene/--family, and bad scene files refused before any episode runs."""

import json

import numpy as np
import pytest

from pushgrasp import scenes
from pushgrasp.cli import main
from pushgrasp.eval import evaluate
from pushgrasp.eval.evaluate import evaluation_jobs

TIMING = ("seconds", "decision_ms")


def block(x, y, side=0.04):
    h = side / 2
    return {"half_size": [h, h, h], "pose": [x, y, h, 1.0, 0.0, 0.0, 0.0]}


def write_scene(path, name, blocks):
    path.write_text(json.dumps({"name": name, "description": f"{len(blocks)} cube(s)",
                                "blocks": blocks}))
    return path


@pytest.fixture
def two_scenes(tmp_path):
    """A folder of two small arrangements: 'one' (1 block) sorts before 'two' (2 blocks),
    though 'two' is written first."""
    folder = tmp_path / "suite"
    folder.mkdir()
    write_scene(folder / "b_two.json", "two", [block(-0.1, 0.0), block(0.1, 0.0)])
    write_scene(folder / "a_one.json", "one", [block(0.0, 0.05)])
    return folder


def no_timing(records):
    return [{k: v for k, v in r.items() if k not in TIMING} for r in records]


def one_line_error(capsys, argv) -> str:
    """Run the CLI expecting exit 2 and exactly one line on stderr; return that line."""
    try:
        rc = main(argv)
    except SystemExit as exit_:  # a usage error, from argparse
        rc = exit_.code
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


# --------------------------------------------------------------------------- bad scene files
def _mutated(good: dict, change) -> dict:
    scene = json.loads(json.dumps(good))
    change(scene)
    return scene


GOOD = {"name": "g", "description": "two cubes", "blocks": [block(-0.1, 0), block(0.1, 0)]}
BAD_SCENES = {  # file name → (file text, words the error must contain)
    "missing.json": (json.dumps(_mutated(GOOD, lambda s: s.pop("blocks"))), ["'blocks'"]),
    "no_pose.json": (json.dumps(_mutated(GOOD, lambda s: s["blocks"][1].pop("pose"))),
                     ["blocks[1].pose"]),
    "shape.json": (json.dumps(_mutated(GOOD, lambda s: s["blocks"][0].update(
        half_size=[0.02, 0.02]))), ["blocks[0].half_size", "3"]),
    "nan.json": (json.dumps(_mutated(GOOD, lambda s: s["blocks"][1]["pose"].__setitem__(
        2, float("nan")))), ["blocks[1].pose", "finite"]),
    "outside.json": (json.dumps(_mutated(GOOD, lambda s: s["blocks"][1]["pose"].__setitem__(
        0, 0.26))), ["blocks[1].pose", "workspace"]),
    "quaternion.json": (json.dumps(_mutated(GOOD, lambda s: s["blocks"][0]["pose"].__setitem__(
        3, 2.0))), ["blocks[0].pose", "quaternion"]),
    "not_json.json": ("{'name': oops", ["not valid JSON"]),
    "list.json": ("[1, 2, 3]", ["JSON object"]),
}


@pytest.mark.parametrize("name", sorted(BAD_SCENES))
def test_scenes_refuses_a_malformed_file_before_any_episode(name, tmp_path, capsys, monkeypatch):
    text, words = BAD_SCENES[name]
    (tmp_path / name).write_text(text)
    monkeypatch.setattr(evaluate, "evaluate", lambda *a, **k: pytest.fail("an episode ran"))
    out = tmp_path / "out.json"
    line = one_line_error(capsys, ["evaluate", "--policy", "oracle", "--scenes",
                                   str(tmp_path / name), "--episodes", "1", "--workers", "1",
                                   "--out", str(out)])
    assert line.startswith("pushgrasp evaluate: error: ") and name in line
    for w in words:
        assert w in line, line
    assert not out.exists()


def test_a_bad_file_in_a_folder_is_named_and_stops_the_table(two_scenes, tmp_path, capsys):
    (two_scenes / "c_bad.json").write_text(json.dumps(_mutated(
        GOOD, lambda s: s["blocks"][0].update(rgb=[0.5, 2.0, 0.5]))))
    out = tmp_path / "t"
    line = one_line_error(capsys, ["table", "--suite", str(two_scenes), "--episodes", "1",
                                   "--rows", "oracle", "--workers", "1", "--out", str(out)])
    assert "c_bad.json" in line and "blocks[0].rgb" in line
    assert not out.exists()


@pytest.mark.parametrize("argv, words", [
    (["evaluate", "--scenes", "{tmp}/empty"], ["empty", "no *.json"]),
    (["evaluate", "--scenes", "{tmp}/absent"], ["absent", "does not exist"]),
    (["evaluate", "--layout", "no_such_layout"], ["no_such_layout", "grid_3x3"]),
    (["evaluate", "--layout", "grid_3x3", "--objects", "3"], ["--objects"]),
    (["evaluate", "--family", "dense", "--layout", "grid_3x3"], ["not allowed"]),
    (["evaluate", "--family", "sparse"], ["invalid choice"]),
    (["table", "--suite", "{tmp}/absent", "--out", "{tmp}/t"], ["suite", "absent"]),
    (["demo", "--scene", "{tmp}/absent.json", "--out", "{tmp}/d"], ["absent.json"]),
    (["explain", "--scene", "{tmp}", "--out", "{tmp}/x.png"], ["folder"]),
])
def test_bad_scene_sources_are_one_line_errors(argv, words, tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    line = one_line_error(capsys, argv + ["--episodes", "1"] * (argv[0] in ("evaluate", "table")))
    for w in words:
        assert w in line, line


def test_folder_names_must_be_unique(two_scenes):
    write_scene(two_scenes / "c_again.json", "one", [block(0, 0)])
    with pytest.raises(ValueError, match="c_again.json: 'name' 'one'"):
        scenes.load_path(two_scenes)


# --------------------------------------------------------------------------- evaluate
def test_a_folder_of_two_scenes_cycles_in_sorted_order(two_scenes, tmp_path):
    out = tmp_path / "e.json"
    assert main(["evaluate", "--policy", "oracle", "--scenes", str(two_scenes), "--episodes", "3",
                 "--workers", "1", "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    # episode i uses file i mod 2: a_one (1 block), b_two (2 blocks), a_one
    assert [e["objects"] for e in data["per_episode"]] == [1, 2, 1]
    assert [e["seed"] for e in data["per_episode"]] == [1_000_000, 1_000_001, 1_000_002]
    assert data["scene_files"] == [str(two_scenes / "a_one.json"), str(two_scenes / "b_two.json")]
    assert data["suite"] == str(two_scenes)
    assert {k: v["episodes"] for k, v in data["per_scene"].items()} == {"one": 2, "two": 1}
    assert data["per_scene"]["two"]["grasps"] == data["per_episode"][1]["grasps"]


def test_evaluate_layout_runs_every_episode_on_that_arrangement(tmp_path, capsys):
    out = tmp_path / "grid.json"
    assert main(["evaluate", "--policy", "oracle", "--layout", "grid_3x3", "--episodes", "1",
                 "--workers", "1", "--out", str(out)]) == 0
    assert "scenes: layout grid_3x3" in capsys.readouterr().out
    data = json.loads(out.read_text())
    (episode,) = data["per_episode"]
    assert episode["objects"] == len(scenes.load("grid_3x3")["blocks"]) == 9
    assert episode["family"] == "given"  # placed, not generated
    assert data["suite"] == "layout grid_3x3" and list(data["per_scene"]) == ["grid_3x3"]


@pytest.mark.parametrize("family", ["dense", "packed"])
def test_evaluate_family_builds_that_family_on_the_workers(family, tmp_path):
    runs = {}
    for executor, workers in (("inprocess", "1"), ("processes", "2")):
        out = tmp_path / f"{executor}.json"
        assert main(["evaluate", "--policy", "oracle", "--family", family, "--objects", "3",
                     "--episodes", "2", "--workers", workers, "--executor", executor,
                     "--out", str(out)]) == 0
        runs[executor] = data = json.loads(out.read_text())
        assert [e["family"] for e in data["per_episode"]] == [family, family]
        assert data["suite"] == family and "per_scene" not in data
    inprocess, processes = (no_timing(runs[e]["per_episode"]) for e in ("inprocess", "processes"))
    assert inprocess == processes


def test_jobs_helper_refuses_two_sources_and_keeps_sim_overrides(two_scenes):
    from pushgrasp.config import ConfigError, SimConfig

    with pytest.raises(ConfigError, match="at most one"):
        evaluation_jobs(1, family="dense", scenes=two_scenes)
    jobs = evaluation_jobs(2, family="packed", env_kwargs={"sim": SimConfig(drop_height=0.2)})
    assert jobs.env_kwargs["sim"].scene_family == "packed"
    assert jobs.env_kwargs["sim"].drop_height == 0.2 and not jobs.scenes
    assert evaluation_jobs(1).suite == "pile"


def test_sweep_takes_scene_files(two_scenes, tmp_path):
    out = tmp_path / "sweep"
    assert main(["sweep", "--thresholds", "0.7", "--episodes", "2", "--workers", "1",
                 "--scenes", str(two_scenes), "--out", str(out)]) == 0
    data = json.loads((out / "sweep.json").read_text())
    assert data["suite"] == str(two_scenes)
    (row,) = data["rows"]
    assert row["threshold"] == 0.7
    assert {k: v["episodes"] for k, v in row["per_scene"].items()} == {"one": 1, "two": 1}


# --------------------------------------------------------------------------- demo / explain
def test_demo_places_the_given_scene_and_explain_draws_a_family(two_scenes, tmp_path, capsys):
    assert main(["demo", "--policy", "oracle", "--scene", str(two_scenes / "b_two.json"),
                 "--seed", "5", "--out", str(tmp_path / "d")]) == 0
    assert "objects=2" in capsys.readouterr().out
    data = json.loads((tmp_path / "d" / "episode.json").read_text())
    assert data["per_episode"][0]["objects"] == 2 and data["per_scene"]["two"]["episodes"] == 1
    assert main(["explain", "--policy", "oracle", "--family", "packed", "--objects", "3",
                 "--steps", "1", "--out", str(tmp_path / "x.png")]) == 0
    from PIL import Image

    with Image.open(tmp_path / "x.png") as picture:  # colour view, position branch, heightmap
        image = np.asarray(picture.convert("RGB"))
    assert image.shape[1] > 2 * image.shape[0] and image.std() > 10
    assert main(["explain", "--policy", "oracle", "--scene", "stack_2", "--steps", "1",
                 "--out", str(tmp_path / "y.png")]) == 0
    assert "steps 1" in capsys.readouterr().out


# --------------------------------------------------------------------------- table
@pytest.mark.parametrize("suite, name", [("pile", "pile"), ("random", "pile"), ("dense", "dense"),
                                         ("packed", "packed"), ("challenging", "challenging"),
                                         ("FOLDER", None)])
def test_table_suite_runs_end_to_end(suite, name, two_scenes, tmp_path):
    arrangements = suite in ("challenging", "FOLDER")
    suite = str(two_scenes) if suite == "FOLDER" else suite
    name = name or suite
    out = tmp_path / "t"
    argv = ["table", "--suite", suite, "--episodes", "1", "--rows", "oracle", "--workers", "1",
            "--out", str(out), "--quiet"]
    assert main(argv + ([] if arrangements else ["--objects", "3"])) == 0
    data = json.loads((out / "table.json").read_text())
    assert data["suite"] == name
    assert f"suite `{name}`" in (out / "table.md").read_text()
    (row,) = data["rows"]
    assert row["label"] == "Oracle" and row["episodes"] == 1 and row["suite"] == name
    (episode,) = row["per_episode"]
    assert episode["seed"] == 1_000_000
    if arrangements:
        first = sorted(scenes.names())[0] if suite == "challenging" else "one"
        assert list(row["per_scene"]) == [first] and episode["family"] == "given"
        assert episode["objects"] == (len(scenes.load(first)["blocks"])
                                      if suite == "challenging" else 1)
    else:
        assert episode["family"] == name and episode["objects"] <= 3
        assert "per_scene" not in row


def test_random_is_the_pile_suite(tmp_path):
    rows = {}
    for suite in ("random", "pile"):
        argv = ["table", "--suite", suite, "--episodes", "2", "--objects", "2", "--rows",
                "oracle", "--workers", "1", "--out", str(tmp_path / suite), "--quiet"]
        assert main(argv) == 0
        rows[suite] = json.loads((tmp_path / suite / "table.json").read_text())["rows"][0]
    assert no_timing(rows["random"]["per_episode"]) == no_timing(rows["pile"]["per_episode"])


@pytest.mark.parametrize("suite", ["pile", "dense", "packed", "challenging"])
def test_every_table_row_runs_on_every_suite(suite, tmp_path):
    """Table 1 end to end: one episode per row and suite (2 blocks for generated scenes)."""
    from pushgrasp.eval.table import ROWS

    out = tmp_path / suite
    argv = ["table", "--suite", suite, "--episodes", "1", "--workers", "1", "--quiet",
            "--out", str(out)]
    assert main(argv + ([] if suite == "challenging" else ["--objects", "2"])) == 0
    rows = json.loads((out / "table.json").read_text())["rows"]
    assert [r["key"] for r in rows] == [r.key for r in ROWS]
    for r in rows:
        assert r["available"], r
        (episode,) = r["per_episode"]
        assert episode["actions"] == episode["grasps"] + episode["pushes"] > 0
    assert sorted(p.stem for p in (out / "rows").glob("*.json")) == sorted(r.key for r in ROWS)
