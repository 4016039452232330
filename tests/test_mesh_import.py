"""`pushgrasp import-mesh`: a user's mesh split into convex parts that stay hollow."""

import json

import numpy as np
import pytest

pytest.importorskip("coacd")
trimesh = pytest.importorskip("trimesh")

from pushgrasp import scenes  # noqa: E402
from pushgrasp.cli import main  # noqa: E402
from pushgrasp.env import ClutterEnv  # noqa: E402
from pushgrasp.sim.mesh_import import import_mesh  # noqa: E402

RIM, WALL, HEIGHT, FLOOR = 0.025, 0.005, 0.06, 0.006
"""A cup: 5 cm across, 6 cm tall, 5 mm walls on a 6 mm floor (m)."""


@pytest.fixture(scope="module")
def cup(tmp_path_factory):
    """An OBJ of the cup (a revolved profile), and its import (coarse, for speed)."""
    d = tmp_path_factory.mktemp("cup")
    profile = [[0, 0], [RIM, 0], [RIM, HEIGHT], [RIM - WALL, HEIGHT], [RIM - WALL, FLOOR],
               [0, FLOOR]]
    mesh = trimesh.creation.revolve(np.array(profile), sections=16)
    assert mesh.is_watertight
    mesh.export(d / "cup.obj")
    return d / "cup.obj", import_mesh(d / "cup.obj", d / "out", threshold=0.2, max_parts=6)


def test_a_cup_becomes_several_convex_parts_written_beside_its_scene(cup):
    _, r = cup
    assert len(r.part_files) >= 3  # a floor and pieces of wall: one hull would fill it
    assert all(f.is_file() and f.parent.name == "meshes" for f in r.part_files)
    assert r.extent == pytest.approx((2 * RIM, 2 * RIM, HEIGHT), abs=2e-3)
    scene = json.loads(r.scene_file.read_text())
    assert scene["format"] == 2 and len(scene["objects"][0]["parts"]) == len(r.part_files)


def test_the_cup_loads_settles_and_stays_hollow_in_the_heightmap(cup):
    _, r = cup
    kwargs, options = scenes.episode_setup(scenes.load(r.scene_file), {})
    obs, info = ClutterEnv(**kwargs).reset(seed=0, options=options)
    hm = obs["heightmap"]
    assert hm.max() == pytest.approx(HEIGHT, abs=3e-3)  # the rim, standing upright
    inside = hm[48:52, 48:52]  # the workspace centre, where the cup was placed
    # the camera sees the floor inside, not a lid (the coarse split thickens it by a few mm)
    assert inside.max() < FLOOR + 0.01 < HEIGHT / 3


def test_a_mesh_too_wide_for_the_gripper_is_refused_in_one_line(cup, tmp_path):
    path, _ = cup
    with pytest.raises(ValueError) as err:
        import_mesh(path, tmp_path / "big", scale=2.0, threshold=0.2, max_parts=6)
    assert "\n" not in str(err.value) and "opening" in str(err.value)
    assert not (tmp_path / "big" / "cup.json").exists()  # nothing half written


def test_fit_width_scales_to_the_narrowest_width(cup, tmp_path):
    path, _ = cup
    r = import_mesh(path, tmp_path / "fit", fit_width=0.04, threshold=0.2, max_parts=6)
    assert min(r.extent[:2]) == pytest.approx(0.04, abs=1e-3)
    assert r.scale == pytest.approx(0.8, rel=0.02)


def test_the_command_names_a_missing_file(tmp_path, capsys):
    assert main(["import-mesh", str(tmp_path / "none.obj"), "--out", str(tmp_path)]) == 2
    assert "none.obj: no such mesh file" in capsys.readouterr().err
