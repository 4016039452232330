import json
import subprocess
import sys

import numpy as np

from pushgrasp.cli import main


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "pushgrasp.cli", *args],
                          capture_output=True, text=True)


def test_evaluate_writes_json(tmp_path, capsys):
    out = tmp_path / "oracle.json"
    assert main(["evaluate", "--policy", "oracle", "--episodes", "1", "--objects", "2",
                 "--workers", "1", "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["episodes"] == 1 and data["per_episode"][0]["seed"] == 1_000_000
    assert "completion" in capsys.readouterr().out


def test_evaluate_records_its_metrics_in_a_model_card(tmp_path):
    card = tmp_path / "oracle.json"
    card.write_text(json.dumps({"name": "oracle", "metrics": {"training": {"steps": 3}}}))
    assert main(["evaluate", "--policy", "oracle", "--episodes", "2", "--objects", "1",
                 "--workers", "1", "--card", str(card)]) == 0
    data = json.loads(card.read_text())
    test = data["metrics"]["test"]["oracle"]
    assert test["episodes"] == 2 and "per_episode" not in test
    assert test["command"].startswith("pushgrasp evaluate --policy oracle")
    assert data["metrics"]["training"] == {"steps": 3} and data["name"] == "oracle"
    assert main(["evaluate", "--episodes", "1", "--card", str(tmp_path / "none.json")]) == 2


def open_gif(path):
    """(frames as RGB arrays, per-frame delays in ms) of an animated GIF."""
    from PIL import Image, ImageSequence

    with Image.open(path) as gif:
        frames = [np.asarray(f.convert("RGB")) for f in ImageSequence.Iterator(gif)]
        delays = [f.info.get("duration") for f in ImageSequence.Iterator(gif)]
    return frames, delays


def test_demo_writes_one_frame_per_action_at_the_set_delay_and_a_summary(tmp_path):
    from PIL import Image

    from pushgrasp.eval.viz import ANIMATION_FPS, gif_frame_ms

    assert main(["demo", "--policy", "oracle", "--objects", "2", "--seed", "4",
                 "--out", str(tmp_path)]) == 0
    actions = json.loads((tmp_path / "episode.json").read_text())["per_episode"][0]["actions"]
    frames, delays = open_gif(tmp_path / "episode.gif")
    assert len(frames) == actions >= 2
    assert delays == [gif_frame_ms(ANIMATION_FPS)] * actions == [500] * actions
    assert len({f.shape for f in frames}) == 1 and frames[0].shape[1] > frames[0].shape[0]
    assert any(np.abs(a.astype(int) - b).sum() > 0 for a, b in zip(frames, frames[1:]))
    with Image.open(tmp_path / "summary.png") as summary:
        picture = np.asarray(summary.convert("RGB"))
    assert picture.shape[0] >= 200 and picture.shape[1] >= 400 and picture.std() > 10


def test_bad_input_is_one_line_error_without_traceback():
    for args in (["evaluate", "--objects", "0", "--episodes", "1"],
                 ["evaluate", "--policy", "nosuch", "--episodes", "1", "--workers", "1"],
                 ["evaluate", "--threshold", "1.5", "--episodes", "1"]):
        result = run_cli(*args)
        assert result.returncode == 2, args
        assert "Traceback" not in result.stderr and len(result.stderr.strip().splitlines()) == 1


def test_demo_runs_full_system_from_shipped_weights_on_tiny_scene(tmp_path, capsys):
    assert main(["demo", "--objects", "2", "--seed", "7", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "policy=full" in out and "τ=0.70" in out
    data = json.loads((tmp_path / "episode.json").read_text())
    assert data["episodes"] == 1 and data["per_episode"][0]["actions"] >= 1
    frames, _ = open_gif(tmp_path / "episode.gif")
    assert len(frames) == data["per_episode"][0]["actions"]
