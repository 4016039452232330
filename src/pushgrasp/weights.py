"""Weights in safetensors (no code runs on load) and a JSON model card beside each file.

Loading is strict: a missing or extra key, a shape or dtype mismatch, a file that is not
safetensors (a pickle, a truncated download) — each is a ValueError with a one-line message.

Every card :func:`save_weights` writes carries, besides what its trainer puts in it, the
fields of :data:`CARD_FIELDS`: ``license`` (the package's, MIT), ``intended_use``,
``limitations`` (derived from the card's ``sim_config`` where it has one) and
``weights_sha256`` (of the safetensors file beside it; :func:`verify_card` checks it).
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import torch
from torch import nn

from pushgrasp.config import BOX_FAMILIES

SHIPPED_DIR = Path(__file__).resolve().parent / "weights"


def shipped(name: str) -> Path:
    """Path of a shipped weights file, e.g. shipped("grasp") → .../weights/grasp.safetensors."""
    return SHIPPED_DIR / f"{name}.safetensors"


def card_path(weights_path) -> Path:
    return Path(weights_path).with_suffix(".json")


LICENSE = "MIT"
"""Licence of the shipped weights: the package's (LICENSE at the repository root)."""

INTENDED_USE = (
    "Research and teaching: reproducing and comparing push-grasp policies for clearing a table "
    "of blocks in pushgrasp's MuJoCo simulator (ClutterEnv), from top-down heightmaps. Not for "
    "controlling a real robot.")

CARD_FIELDS = ("license", "intended_use", "limitations", "weights_sha256")
"""Fields every model card written by save_weights carries."""


def sha256_file(path) -> str:
    """Hex sha256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def card_limitations(card: dict) -> list[str]:
    """What a card's weights were not trained or tested for, from its ``sim_config`` (or its
    source card's) where it has one."""
    sim = card.get("sim_config") or (card.get("source_card") or {}).get("sim_config") or {}
    out = ["Simulation only: trained and tested in pushgrasp's MuJoCo simulator (a floating "
           "parallel-jaw gripper, rigid boxes); not validated on a real robot or camera."]
    if sim.get("heightmap_size") and sim.get("workspace_size"):
        n, ws = int(sim["heightmap_size"]), float(sim["workspace_size"])
        out.append(f"Fixed input grid: {n}x{n} heightmaps over a {ws:g} m workspace "
                   f"({1000 * ws / n:g} mm/pixel); another heightmap_size or workspace_size "
                   f"needs resampling or retraining.")
    if sim.get("block_min_side") and sim.get("block_max_side"):
        data = card.get("data")  # a dict of label sources for a fit of several families
        sources = (data.get("sources") if isinstance(data, dict) else None) or []
        families = list(dict.fromkeys(s["family"] for s in sources)) or [
            sim.get("scene_family") or "pile"]
        family = "', '".join(families)
        top = sim["block_max_side"]
        if {"dense", "mixture"} & set(families) and sim.get("dense_max_side"):
            top = max(top, sim["dense_max_side"])
        mixes = [s.get("mixture_weights") for s in sources] or [sim.get("mixture_weights")]
        boxes_only = set(families) <= {*BOX_FAMILIES, "mixture"} and not any(
            m and any(m[len(BOX_FAMILIES):]) for m in mixes)  # no weight on shapes or novel
        kind = "boxes" if boxes_only else "objects"
        out.append(f"Trained on '{family}' scenes of {sim.get('num_objects', '?')} {kind} with "
                   f"sides {100 * sim['block_min_side']:g}-{100 * top:g} cm "
                   f"(camera '{sim.get('camera', 'exact')}'); other shapes, sizes and cameras "
                   f"are untested unless metrics.test names them.")
    out.append("Test metrics are estimates over the fixed test seeds their entries name; "
               "read them with their intervals.")
    return out


def add_card_fields(card: dict, weights_path) -> dict:
    """Fill card's CARD_FIELDS in place (licence, intended use and limitations only where the
    card has none; weights_sha256 always, from the file at weights_path); return the card."""
    card.setdefault("license", LICENSE)
    card.setdefault("intended_use", INTENDED_USE)
    card.setdefault("limitations", card_limitations(card))
    card["weights_sha256"] = sha256_file(weights_path)
    return card


def verify_card(weights_path) -> dict:
    """The card beside weights_path, after checking it has CARD_FIELDS and that its sha256 is
    the file's; ValueError naming the first problem."""
    card = load_card(weights_path)
    if not card:
        raise ValueError(f"weights file {str(weights_path)!r} has no model card beside it")
    missing = [k for k in CARD_FIELDS if not card.get(k)]
    if missing:
        raise ValueError(f"model card {str(card_path(weights_path))!r} lacks "
                         f"{', '.join(missing)}")
    actual = sha256_file(weights_path)
    if card["weights_sha256"] != actual:
        raise ValueError(f"model card {str(card_path(weights_path))!r} names sha256 "
                         f"{card['weights_sha256'][:12]}…, the weights file has {actual[:12]}…")
    return card


def save_weights(model: nn.Module, path, card: dict | None = None,
                 metadata: dict | None = None) -> None:
    """Write model's state dict (and, if given, its model card as JSON beside it) atomically.
    The card is completed in place with :data:`CARD_FIELDS` (see :func:`add_card_fields`)."""
    from safetensors.torch import save_file

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tensors = {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}
    meta = {"architecture": type(model).__name__,
            **{k: str(v) for k, v in (metadata or {}).items()}}
    tmp = path.with_name(path.name + ".tmp")
    save_file(tensors, str(tmp), metadata=meta)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # safetensors creates 0600 files; ship them world-readable
    os.replace(tmp, path)
    if card is not None:
        save_card(add_card_fields(card, path), card_path(path))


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
