"""Weights in safetensors (no code runs on load) and a JSON model card beside each file.

Loading is strict: a missing or extra key, a shape or dtype mismatch, a file that is not
safetensors (a pickle, a truncated download) — each is a ValueError with a one-line message.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import torch
from torch import nn

SHIPPED_DIR = Path(__file__).resolve().parent / "weights"


def shipped(name: str) -> Path:
    """Path of a shipped weights file, e.g. shipped("grasp") → .../weights/grasp.safetensors."""
    return SHIPPED_DIR / f"{name}.safetensors"


def card_path(weights_path) -> Path:
    return Path(weights_path).with_suffix(".json")


def save_weights(model: nn.Module, path, card: dict | None = None,
                 metadata: dict | None = None) -> None:
    """Write model's state dict (and, if given, its model card as JSON beside it) atomically."""
    from safetensors.torch import save_file

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tensors = {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}
    meta = {"architecture": type(model).__name__, **{k: str(v) for k, v in (metadata or {}).items()}}
    tmp = path.with_name(path.name + ".tmp")
    save_file(tensors, str(tmp), metadata=meta)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # safetensors creates 0600 files; ship them world-readable
    os.replace(tmp, path)
    if card is not None:
        save_card(card, card_path(path))


def save_card(card: dict, path) -> None:
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w") as f:
        json.dump(card, f, indent=1, default=str)
    os.replace(tmp, path)


RECORD_LEFT_OUT = ("per_episode", "failed", "per_scene")
"""Summary keys too bulky for a model card (the results JSON keeps them)."""


def record_test_metrics(card_file, key: str, summary: dict, command: str) -> None:
    """Put an evaluation's metrics (without per-episode records) and the command that measured
    them into a model card, under metrics.test[key]; ValueError if the card does not exist."""
    path = Path(card_file)
    if path.suffix != ".json" or not path.is_file():
        raise ValueError(f"model card {str(card_file)!r} is not an existing .json file")
    with open(path) as f:
        card = json.load(f)
    metrics = {k: v for k, v in summary.items() if k not in RECORD_LEFT_OUT}
    card.setdefault("metrics", {}).setdefault("test", {})[key] = {**metrics, "command": command}
    save_card(card, path)


def read_tensors(path) -> dict[str, torch.Tensor]:
    """Read every tensor of a safetensors file; ValueError if absent, corrupt or not safetensors."""
    from safetensors.torch import load_file

    path = Path(path)
    if not path.is_file():
        raise ValueError(f"weights file {str(path)!r} does not exist")
    try:
        return load_file(str(path), device="cpu")
    except Exception as err:  # SafetensorError, OSError, ...
        msg = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise ValueError(f"weights file {str(path)!r} is not a valid safetensors file "
                         f"(corrupt, truncated or another format): {msg}") from None


def load_weights(model: nn.Module, path) -> nn.Module:
    """Load path into model strictly; returns the model. ValueError names the first problem."""
    tensors = read_tensors(path)
    expected = model.state_dict()
    missing = sorted(set(expected) - set(tensors))
    extra = sorted(set(tensors) - set(expected))
    if missing or extra:
        parts = []
        if missing:
            parts.append(f"missing {len(missing)} key(s) e.g. {missing[0]!r}")
        if extra:
            parts.append(f"unexpected {len(extra)} key(s) e.g. {extra[0]!r}")
        raise ValueError(f"weights file {str(path)!r} does not match {type(model).__name__}: "
                         + "; ".join(parts))
    for k, v in expected.items():
        t = tensors[k]
        if t.shape != v.shape or t.dtype != v.dtype:
            raise ValueError(f"weights file {str(path)!r} does not match {type(model).__name__}: "
                             f"{k!r} is {tuple(t.shape)} {t.dtype}, expected "
                             f"{tuple(v.shape)} {v.dtype}")
        if t.is_floating_point() and not torch.isfinite(t).all():
            raise ValueError(f"weights file {str(path)!r}: tensor {k!r} contains NaN or inf")
    model.load_state_dict(tensors, strict=True)
    return model


def load_card(weights_path) -> dict:
    p = card_path(weights_path)
    if not p.is_file():
        return {}
    try:
        with open(p) as f:
            return json.load(f)
    except (OSError, json.JSONDecodeError) as err:
        raise ValueError(f"model card {str(p)!r} is not valid JSON: {err}") from None
