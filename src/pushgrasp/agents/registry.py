"""Name → policy constructor, so the CLI and evaluation can build any policy from a string.

Builders are named as "module:function" and imported on first use, so a policy's
dependencies load only when it is asked for.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

_BUILTIN: dict[str, tuple[str, dict]] = {
    "oracle": ("pushgrasp.agents.oracle:OraclePolicy", {}),
    "oracle-free": ("pushgrasp.agents.oracle:FreeSideOraclePolicy", {}),
    "random": ("pushgrasp.agents.random_policy:RandomPolicy", {}),
    "pretrained": ("pushgrasp.agents.grasp:build", {"name": "pretrained"}),
    "grasp": ("pushgrasp.agents.grasp:build", {"name": "grasp"}),
    "grasp-paper": ("pushgrasp.agents.grasp:build_paper", {}),
    "full": ("pushgrasp.agents.system:build", {}),
    "vpg": ("pushgrasp.agents.vpg:build", {"name": "vpg"}),
    "vpg-grasp-only": ("pushgrasp.agents.vpg:build", {"name": "vpg-grasp-only"}),
}
_EXTRA: dict[str, Callable] = {}


def register(name: str, builder: Callable) -> None:
    """Add a policy from outside the package (e.g. a user's own agent)."""
    _EXTRA[name] = builder


def names() -> list[str]:
    return sorted({*_BUILTIN, *_EXTRA})


def build(name: str, **kwargs):
    if name in _EXTRA:
        return _EXTRA[name](**kwargs)
    if name not in _BUILTIN:
        raise ValueError(f"unknown policy {name!r}; choose from {', '.join(names())}")
    target, fixed = _BUILTIN[name]
    module, attr = target.split(":")
    try:
        builder = getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError):
        raise ValueError(f"policy {name!r} is not available in this version") from None
    if attr in ("OraclePolicy", "RandomPolicy", "FreeSideOraclePolicy"):
        unused = sorted(set(kwargs) - {"threshold"})
        if unused:
            raise ValueError(f"policy {name!r} takes no {', '.join(unused)}")
        return builder()
    return builder(**fixed, **kwargs)
