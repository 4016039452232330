"""GIFs play at the frame rate they were written for (GIF delays are whole centiseconds)."""

from pathlib import Path

import numpy as np
import pytest
from PIL import Image, ImageSequence

from pushgrasp.eval import viz

SHIPPED_GIF = Path(__file__).resolve().parents[1] / "docs" / "demo" / "episode.gif"


def delays_ms(path) -> list[int]:
    with Image.open(path) as gif:
        return [frame.info.get("duration", 0) for frame in ImageSequence.Iterator(gif)]


@pytest.mark.parametrize("fps", [2.0, 5.0, 10.0])
def test_saved_gif_reads_back_one_over_fps(tmp_path, fps):
    frames = [np.full((8, 12, 3), 40 * i, dtype=np.uint8) for i in range(4)]
    path = viz.save_animation(frames, str(tmp_path / "a.gif"), fps=fps)
    delays = delays_ms(path)
    assert len(delays) == 4
    assert delays == pytest.approx([1000.0 / fps] * 4, abs=5)  # centisecond resolution
    with Image.open(path) as gif:
        assert gif.info["loop"] == 0


def test_frame_delay_rounds_to_centiseconds_and_refuses_bad_fps():
    assert viz.gif_frame_ms(2.0) == 500
    assert viz.gif_frame_ms(30.0) == 30  # 33.3 ms is not representable; nearest is 30
    assert viz.gif_frame_ms(1000.0) == 10  # never 0 ms, which viewers play at any speed
    with pytest.raises(ValueError, match="fps must be positive"):
        viz.gif_frame_ms(0)


def test_retime_keeps_the_frames(tmp_path):
    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 4, (6, 6, 3), dtype=np.uint8) * 60 for _ in range(3)]
    path = viz.save_animation(frames, str(tmp_path / "a.gif"), fps=10.0)
    viz.retime_gif(path, fps=4.0)
    assert delays_ms(path) == [250, 250, 250]
    with Image.open(path) as gif:
        back = [np.asarray(f.convert("RGB")) for f in ImageSequence.Iterator(gif)]
    assert all(np.array_equal(a, b) for a, b in zip(frames, back))


def test_shipped_demo_gif_plays_at_the_demo_fps():
    delays = delays_ms(SHIPPED_GIF)
    assert len(delays) > 1
    assert delays == [viz.gif_frame_ms(viz.ANIMATION_FPS)] * len(delays)
    assert delays[0] == pytest.approx(1000.0 / viz.ANIMATION_FPS, abs=5)


def test_demo_fps_is_the_envs_render_fps():
    from pushgrasp.env import ClutterEnv

    assert viz.ANIMATION_FPS == ClutterEnv.metadata["render_fps"]


def test_scalar_export_reads_back_what_tensorboard_holds(tmp_path):
    from torch.utils.tensorboard import SummaryWriter

    from pushgrasp.eval import viz

    writer = SummaryWriter(str(tmp_path / "run"))
    for step, value in ((1, 0.25), (2, 0.5), (5, 0.75)):
        writer.add_scalar("charts/grasp_success_100", value, step)
    writer.close()
    path = viz.export_scalars(str(tmp_path / "run"), ["charts/grasp_success_100"],
                              str(tmp_path / "scalars.json"))
    steps, values = viz.read_scalars(path, "charts/grasp_success_100")
    assert steps.tolist() == [1, 2, 5] and values.tolist() == [0.25, 0.5, 0.75]
    with pytest.raises(ValueError, match="no scalar 'nope'"):
        viz.read_scalars(path, "nope")


def test_curves_draw_from_the_shipped_training_logs_on_a_fresh_clone(tmp_path):
    from pathlib import Path

    from pushgrasp.cli import main

    root = Path(__file__).resolve().parents[1]
    rows = root / "results" / "table-pile" / "rows"
    assert main(["curves", "--eval", f"grasp={rows / 'grasp.json'}",
                 "--run", str(root / "results/training/grasp_rl_v8.json"),
                 "--push-run", str(root / "results/training/push_rl_v8_history.json"),
                 "--out", str(tmp_path / "ab.png"), "--push-out", str(tmp_path / "c.png")]) == 0
    assert (tmp_path / "ab.png").stat().st_size > 10_000 and (tmp_path / "c.png").is_file()
