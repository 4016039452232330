import numpy as np
import pytest

from pushgrasp.config import SimConfig
from pushgrasp.sim.camera import HeightmapCamera
from pushgrasp.sim.scene import BlockSet, Scene


def yaw_quat(yaw: float) -> list[float]:
    return [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]


@pytest.fixture
def lone_block():
    """A scene holding one 3 × 7 × 4 cm block, and a function returning its heightmap."""
    cfg = SimConfig(num_objects=1)
    scene = Scene(cfg)
    camera = HeightmapCamera(cfg)
    blocks = BlockSet(half_sizes=np.array([[0.015, 0.035, 0.02]]), rgb=np.ones((1, 3)))

    def place(x=0.0, y=0.0, yaw=0.0):
        scene.reset(np.random.default_rng(0), blocks=blocks,
                    poses=np.array([[x, y, 0.02, *yaw_quat(yaw)]]))
        pos, rot, half, _ = scene.active_boxes()
        return camera.heightmap(pos, rot, half)

    return scene, place


@pytest.fixture
def grasp_init(tmp_path):
    """Freshly initialised GraspNets weights (seed 0) to start a tiny training run from."""
    import torch

    from pushgrasp.models import GraspNets
    from pushgrasp.weights import save_weights

    torch.manual_seed(0)
    path = tmp_path / "init.safetensors"
    save_weights(GraspNets(), path)
    return path


@pytest.fixture(autouse=True, scope="session")
def _onnx_cache(tmp_path_factory):
    """Exported ONNX graphs go to a folder of this test run, not the user's cache (subprocesses
    inherit it)."""
    import os

    os.environ["PUSHGRASP_CACHE"] = str(tmp_path_factory.mktemp("cache"))
