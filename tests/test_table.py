"""Table 1: runs end to end, reports missing weights as unavailable, writes every file."""

import csv
import json

import pytest

from pushgrasp import scenes
from pushgrasp.cli import main
from pushgrasp.eval import table
from pushgrasp.eval.evaluate import evaluate


def test_table_command_end_to_end_one_episode_per_row(tmp_path, capsys):
    out = tmp_path / "t"
    rc = main(["table", "--episodes", "1", "--objects", "2", "--workers", "1", "--out", str(out),
               "--quiet"])
    assert rc == 0
    for ext in ("md", "csv", "json", "png"):
        assert (out / f"table.{ext}").is_file()
    data = json.loads((out / "table.json").read_text())
    labels = [r["label"] for r in data["rows"]]
    assert labels == [r.label for r in table.ROWS]
    assert [r["policy"] for r in data["rows"]] == [r.policy for r in table.ROWS]
    for r in data["rows"]:
        if r["available"]:
            assert r["episodes"] == 1 and 0 <= r["completion"] <= 1
        else:
            assert r["reason"]
    assert {r["label"]: r["available"] for r in data["rows"]}["Oracle"] is True
    md = (out / "table.md").read_text()
    assert "81.5" in md and "VPG paper" in md  # published figures, labelled
    rows = list(csv.DictReader(open(out / "table.csv")))
    assert len(rows) == len(table.ROWS)


def test_missing_weights_are_reported_not_available(tmp_path, monkeypatch):
    rows = (table.Row("oracle", "Oracle", "oracle"),
            table.Row("vpg", "VPG", "vpg", {"weights": str(tmp_path / "absent.safetensors")},
                      published=table.Published(table.VPG_PAPER, 1.0, 0.677, 0.609)))
    monkeypatch.setattr(table, "ROWS", rows)
    result = table.make_table(1, objects=1, workers=1, out=str(tmp_path / "o"), progress=False)
    vpg_row = result["rows"][1]
    assert vpg_row["available"] is False and "does not exist" in vpg_row["reason"]
    assert "not available" in result["markdown"]
    assert result["rows"][0]["available"] and result["rows"][0]["completion"] == 1.0


def test_challenging_suite_row_runs(tmp_path):
    jobs = table.challenging_jobs(2)
    recs = evaluate("oracle", [seed for seed, _ in jobs], workers=1, progress=False,
                    scenes=dict(jobs))
    assert [r.objects for r in recs] == [len(scene["blocks"]) for _, scene in jobs]
    rows = table.run_rows(1, suite="challenging", workers=1, rows=["oracle"], progress=False)
    (name, d), = rows[0]["per_scene"].items()
    assert d["episodes"] == 1 and name in scenes.names()


def test_bad_table_input(tmp_path):
    with pytest.raises(ValueError, match="unknown table row"):
        table.run_rows(1, rows=["nope"])
    assert main(["table", "--episodes", "0", "--out", str(tmp_path)]) == 2


def test_latency_benchmark_reports_a_ratio():
    r = table.latency_benchmark(decisions=2, objects=3)
    assert r["vpg_ms"] > 0 and r["full_ms"] > 0 and r["full_torch_ms"] > 0
    assert r["same_decisions"] == 2  # ONNX Runtime and PyTorch decide alike
    assert r["ratio_vpg_over_ours"] == pytest.approx(r["vpg_ms"] / r["full_ms"])
    assert r["compared_with"] == "full" and r["note"]


def test_table_rows_are_recorded_in_the_model_cards_of_their_weights(tmp_path):
    import shutil

    from pushgrasp.weights import shipped

    weights = tmp_path / "grasp.safetensors"
    shutil.copy(shipped("grasp"), weights)
    shutil.copy(shipped("grasp").with_suffix(".json"), tmp_path / "grasp.json")
    rows = [{"available": True, "policy": "grasp", "policy_kwargs": {"weights": str(weights)},
             "label": "Grasp agent only", "completion": 0.5, "per_episode": [{"seed": 1}]},
            {"available": True, "policy": "oracle", "policy_kwargs": {}, "label": "Oracle"},
            {"available": False, "policy": "vpg", "policy_kwargs": {}, "label": "VPG"}]
    written = table.record_in_cards(rows, "random", "pushgrasp table --episodes 2")
    assert written == [str(tmp_path / "grasp.json")]
    card = json.loads((tmp_path / "grasp.json").read_text())
    entry = card["metrics"]["test"]["table random: Grasp agent only"]
    assert entry["completion"] == 0.5 and "per_episode" not in entry
    assert entry["command"] == "pushgrasp table --episodes 2"


def test_paired_difference_matches_a_hand_count():
    from pushgrasp.eval.table import paired_difference

    def ep(seed, s, g, a):
        return {"seed": seed, "successes": s, "grasps": g, "actions": a}

    ours = {"per_episode": [ep(1, 4, 4, 5), ep(2, 3, 4, 4), ep(3, 2, 2, 2)]}
    ref = {"per_episode": [ep(1, 4, 5, 5), ep(2, 3, 3, 3), ep(4, 1, 1, 1)]}  # seed 4 unshared
    mean, lo, hi, n = paired_difference(ours, ref, "action_efficiency")
    assert n == 2 and abs(mean - ((0.8 - 0.8) + (0.75 - 1.0)) / 2) < 1e-12
    # two pairs (0 and −0.25): the bootstrap means are 0, −0.125 or −0.25
    assert lo == -0.25 and hi == 0.0
    mean, _, _, _ = paired_difference(ours, ref, "grasp_success")
    assert abs(mean - ((1.0 - 0.8) + (0.75 - 1.0)) / 2) < 1e-12
    # a row equal to its reference differs by exactly 0, interval included
    assert paired_difference(ref, ref, "grasp_success")[:3] == (0.0, 0.0, 0.0)


def test_a_proportion_is_never_printed_as_plus_minus_zero():
    from pushgrasp.eval.table import to_markdown, wilson_interval

    eps = [{"seed": s, "successes": 5, "grasps": 5, "actions": 5, "end_reason": "cleared"}
           for s in range(4)]
    row = {"key": "grasp", "label": "Grasp agent only", "available": True, "published": None,
           "episodes": 4, "completion": 1.0, "completion_paper": 1.0, "grasp_success": 1.0,
           "grasp_success_ci95": 0.0, "action_efficiency": 1.0, "action_efficiency_ci95": 0.0,
           "vpg_grasp_success": 1.0, "vpg_action_efficiency": 1.0, "mean_actions": 5.0,
           "mean_pushes": 0.0, "mean_lost": 0.0, "decision_ms": 1.0, "per_episode": eps}
    text = to_markdown([row], "pile", 4, 25)
    lo, _ = wilson_interval(20, 20)
    assert "± 0.0" not in text and f"100.0 [{100 * lo:.1f}, 100.0]" in text
