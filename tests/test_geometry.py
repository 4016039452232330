import numpy as np
import pytest

from pushgrasp.config import SimConfig
from pushgrasp.geometry import (
    crop_patch,
    decode_grasp_angle,
    decode_push_angle,
    encode_grasp_angle,
    encode_push_angle,
    pixel_to_world,
    world_to_pixel,
    world_to_pixel_index,
)

CFG = SimConfig()


def test_pixel_world_round_trip_both_ways():
    rng = np.random.default_rng(0)
    pixels = rng.integers(0, 100, size=(50, 2))
    assert np.allclose(world_to_pixel(pixel_to_world(pixels, CFG), CFG), pixels)
    xy = rng.uniform(-0.25, 0.25, size=(50, 2))
    assert np.allclose(pixel_to_world(world_to_pixel(xy, CFG), CFG), xy)


def test_pixel_axes_follow_the_documented_convention():
    # top-left pixel is at -x, +y; moving one column is +5 mm in x, one row -5 mm in y
    assert np.allclose(pixel_to_world([0, 0], CFG), [-0.2475, 0.2475])
    assert np.allclose(pixel_to_world([0, 1], CFG) - pixel_to_world([0, 0], CFG), [0.005, 0])
    assert np.allclose(pixel_to_world([1, 0], CFG) - pixel_to_world([0, 0], CFG), [0, -0.005])
    assert tuple(world_to_pixel_index([0.3, -0.3], CFG)) == (99, 99)


@pytest.mark.parametrize("theta", np.linspace(-1.5, 1.5, 7))
def test_grasp_angle_round_trip_and_pi_symmetry(theta):
    assert np.isclose(decode_grasp_angle(encode_grasp_angle(theta)), theta)
    assert np.allclose(encode_grasp_angle(theta), encode_grasp_angle(theta + np.pi))
    assert np.isclose(decode_grasp_angle(encode_grasp_angle(theta + np.pi)), theta)


def test_push_angle_keeps_full_turn():
    for phi in (-3.0, -1.0, 0.5, 3.0):
        assert np.isclose(decode_push_angle(encode_push_angle(phi)), phi)
    assert not np.allclose(encode_push_angle(0.5), encode_push_angle(0.5 + np.pi))


def test_crop_patch_centres_pixel_and_pads_with_table():
    hm = np.zeros((100, 100), dtype=np.float32)
    hm[10, 20] = 1.0
    patch = crop_patch(hm, (10, 20), 24)
    assert patch.shape == (24, 24) and patch[12, 12] == 1.0 and patch.sum() == 1.0
    corner = crop_patch(hm, (0, 0), 24)
    assert corner.shape == (24, 24) and corner[:12].sum() == 0
