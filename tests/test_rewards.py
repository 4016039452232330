"""Branch rewards (paper Eq. 1–3) against hand-built heightmaps."""

import numpy as np
import pytest

from pushgrasp.config import SimConfig
from pushgrasp.geometry import pixel_to_world
from pushgrasp.rewards import (
    angle_reward,
    grasp_line,
    line_occlusion,
    nearest_centre_distance,
    patch_density,
    position_reward,
    push_reward,
)

CFG = SimConfig()
N = CFG.heightmap_size


def block(hm, r0, r1, c0, c1, h):
    hm[r0:r1, c0:c1] = np.maximum(hm[r0:r1, c0:c1], h)
    return hm


def test_success_is_one():
    hm = np.zeros((N, N), np.float32)
    assert position_reward(True, hm, (50, 50), np.zeros((0, 2))) == 1.0
    assert angle_reward(True, hm, (50, 50), 0.3) == 1.0


def test_position_reward_isolated_block_vs_crowded_patch():
    # isolated 3 cm block (6 px) centred on pixel (50, 50): grasp at its centre, failed
    iso = block(np.zeros((N, N), np.float32), 47, 53, 47, 53, 0.03)
    xy = pixel_to_world(np.array([[50, 50]]), CFG)
    d_iso = patch_density(iso, (50, 50))
    assert d_iso == pytest.approx(36 / 576)
    r_iso = position_reward(False, iso, (50, 50), xy)
    assert r_iso == pytest.approx(0.5 * 1.0 + 0.3 * (1 - 36 / 576))
    # the same block in a crowd filling the whole patch
    crowd = block(iso.copy(), 30, 70, 30, 70, 0.02)
    assert patch_density(crowd, (50, 50)) == 1.0
    r_crowd = position_reward(False, crowd, (50, 50), xy)
    assert r_crowd == pytest.approx(0.5)
    assert r_iso > r_crowd
    # far from every centre the distance term vanishes
    r_far = position_reward(False, iso, (10, 10), xy)
    assert r_far == pytest.approx(0.3, abs=1e-3)


def test_distance_term_spans_its_range_in_centimetres():
    xy = np.array([[0.0, 0.0]])
    centre = np.rint(np.asarray([[N / 2 - 0.5, N / 2 - 0.5]])).astype(int)[0]
    values = []
    for dc in range(12):  # 0 … 5.5 cm along +x
        d = nearest_centre_distance((centre[0], centre[1] + dc), xy, CFG)
        values.append(np.exp(-d))
    values = np.array(values)
    assert values[0] > 0.7          # within a pixel of the centre
    assert 0.3 < np.exp(-1.0) < 0.4  # one centimetre away: e^{-1}
    assert values[-1] < 0.01         # beyond half the largest block side
    assert np.all(np.diff(values) < 0)  # strictly decreasing
    # and the distance is measured in centimetres
    p = (10, 10)
    d_m = np.linalg.norm(pixel_to_world(np.array(p), CFG) - xy[0])
    assert nearest_centre_distance(p, xy, CFG) == pytest.approx(100 * d_m)


def test_grasp_line_is_one_opening_long_and_excludes_centre():
    pts = grasp_line((50, 50), 0.0, CFG)
    assert not np.any(np.all(pts == [50, 50], axis=1))
    length_px = CFG.gripper.max_opening / CFG.pixel_size  # 13 px
    assert np.all(pts[:, 0] == 50)  # θ = 0 closes along world x = columns
    assert pts[:, 1].max() - pts[:, 1].min() == pytest.approx(length_px, abs=1)
    vert = grasp_line((50, 50), np.pi / 2, CFG)
    assert np.all(vert[:, 1] == 50)


def test_angle_reward_occluded_vs_clear_line():
    # a 2 cm × 4 cm block (4 × 8 px) standing alone, 3 cm high; tall neighbours left and right
    hm = block(np.zeros((N, N), np.float32), 46, 54, 48, 52, 0.03)
    hm = block(hm, 40, 60, 52, 60, 0.05)   # right neighbour, taller
    hm = block(hm, 40, 60, 40, 48, 0.05)   # left neighbour, taller
    # closing along columns (θ = 0) runs into both neighbours: everything occluded
    assert line_occlusion(hm, (50, 50), 0.0, CFG) == 1.0
    assert angle_reward(False, hm, (50, 50), 0.0) == pytest.approx(0.0)
    # closing along rows (θ = π/2): only the block's own top (z_p = z_c) occludes
    occ = line_occlusion(hm, (50, 50), np.pi / 2, CFG)
    pts = grasp_line((50, 50), np.pi / 2, CFG)
    own = np.sum((pts[:, 0] >= 46) & (pts[:, 0] < 54))
    assert occ == pytest.approx(own / len(pts))
    assert angle_reward(False, hm, (50, 50), np.pi / 2) == pytest.approx(0.2 * (1 - occ))
    assert angle_reward(False, hm, (50, 50), np.pi / 2) > angle_reward(False, hm, (50, 50), 0.0)
    # π symmetry of the line
    assert line_occlusion(hm, (50, 50), np.pi / 2 + np.pi, CFG) == pytest.approx(occ)


def test_failure_rewards_stay_below_success():
    rng = np.random.default_rng(0)
    for _ in range(20):
        hm = rng.uniform(0, 0.1, (N, N)).astype(np.float32)
        px = rng.integers(0, N, 2)
        xy = rng.uniform(-0.25, 0.25, (5, 2))
        assert 0.0 <= position_reward(False, hm, px, xy) <= 0.8
        assert 0.0 <= angle_reward(False, hm, px, rng.uniform(-3, 3)) <= 0.2


def test_push_reward_window():
    assert push_reward([True, False, True]) == pytest.approx(2 / 3)
    assert push_reward([True, True, True, False]) == 1.0
    assert push_reward([True], cleared=True) == 1.0
    assert push_reward([True], cleared=False) == pytest.approx(1 / 3)
