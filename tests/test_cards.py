"""Model cards: licence, intended use, limitations and the sha256 of the weights beside them."""

import json
import re
import tomllib
from pathlib import Path

import pytest
import torch

from pushgrasp.weights import (
    CARD_FIELDS,
    LICENSE,
    SHIPPED_DIR,
    card_path,
    save_weights,
    sha256_file,
    verify_card,
)

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted(SHIPPED_DIR.glob("*.safetensors"))


def test_every_shipped_weights_file_is_shipped_with_a_card():
    assert SHIPPED and all(card_path(w).is_file() for w in SHIPPED)


@pytest.mark.parametrize("weights", SHIPPED, ids=lambda p: p.stem)
def test_shipped_card_carries_the_fields_and_its_files_sha256(weights):
    card = verify_card(weights)  # raises on a missing field or a wrong hash
    assert card["weights_sha256"] == sha256_file(weights)
    assert re.fullmatch(r"[0-9a-f]{64}", card["weights_sha256"])
    assert card["license"] == LICENSE
    assert "simulat" in card["intended_use"] and "real robot" in card["intended_use"]
    assert isinstance(card["limitations"], list) and len(card["limitations"]) >= 3
    assert any("100x100" in line for line in card["limitations"])


def test_the_cards_licence_is_the_packages():
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert meta["license"] == LICENSE == "MIT"
    assert "MIT License" in (ROOT / "LICENSE").read_text()


def test_save_weights_completes_the_card_and_verify_catches_a_changed_file(tmp_path):
    path = tmp_path / "m.safetensors"
    card = {"name": "m", "sim_config": {"heightmap_size": 64, "workspace_size": 0.32,
                                        "block_min_side": 0.02, "block_max_side": 0.05,
                                        "num_objects": 3, "scene_family": "pile"}}
    save_weights(torch.nn.Linear(2, 2), path, card=card)
    written = json.loads(card_path(path).read_text())
    assert set(CARD_FIELDS) <= set(written) and written == card  # completed in place too
    assert written["weights_sha256"] == sha256_file(path)
    assert any("64x64" in s and "5 mm/pixel" in s for s in written["limitations"])
    verify_card(path)

    save_weights(torch.nn.Linear(2, 2), path)  # new weights, card left behind
    with pytest.raises(ValueError, match="names sha256"):
        verify_card(path)


def test_a_card_keeps_its_own_licence_and_limitations(tmp_path):
    path = tmp_path / "m.safetensors"
    save_weights(torch.nn.Linear(2, 2), path,
                 card={"license": "CC-BY-4.0", "limitations": ["toy"]})
    card = verify_card(path)
    assert card["license"] == "CC-BY-4.0" and card["limitations"] == ["toy"]
