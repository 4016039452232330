"""Every field of a config dataclass settable from the command line, by one generic mapping.

``--set KEY=VALUE`` (repeatable) replaces a field of the stage's config; nested dataclasses are
reached with dots (``--set td3.actor_lr=3e-4``). The value is parsed as the type of the field's
current value (int, float, bool, str, or a comma-separated tuple of numbers), so no flag is
retyped by hand and a new config field is settable the day it is added. A key that is not a
field, or a value of the wrong type, is one ``ConfigError`` naming it; the config's own
``validate()`` then checks ranges.
"""

from __future__ import annotations

import dataclasses

from pushgrasp.config import ConfigError


def settable(obj, prefix: str = "") -> dict[str, object]:
    """{dotted field name: current value} of every leaf field of a dataclass instance."""
    out = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            out.update(settable(value, f"{prefix}{f.name}."))
        else:
            out[prefix + f.name] = value
    return out


def parse_value(key: str, current, text: str, flag: str = "--set"):
    """text as a value of current's type (or ConfigError naming the key)."""
    text = text.strip()
    if isinstance(current, bool):
        low = text.strip().lower()
        if low in ("1", "true", "yes", "on"):
            return True
        if low in ("0", "false", "no", "off"):
            return False
        raise ConfigError(f"{flag} {key} must be true or false, got {text!r}")
    if isinstance(current, int):
        try:
            return int(text)
        except ValueError:
            raise ConfigError(f"{flag} {key} must be an integer, got {text!r}") from None
    if isinstance(current, float):
        try:
            return float(text)
        except ValueError:
            raise ConfigError(f"{flag} {key} must be a number, got {text!r}") from None
    if isinstance(current, tuple):
        try:
            return tuple(float(x) for x in text.split(","))
        except ValueError:
            raise ConfigError(f"{flag} {key} must be comma-separated numbers, "
                              f"got {text!r}") from None
    if isinstance(current, str) or current is None:
        return text
    raise ConfigError(f"{flag} {key} cannot be set from the command line")


def apply(obj, items, flag: str = "--set"):
    """A copy of dataclass instance obj with each "KEY=VALUE" of items applied."""
    fields = settable(obj)
    for item in items or ():
        key, sep, text = str(item).partition("=")
        key = key.strip()
        if not sep or not key:
            raise ConfigError(f"{flag} expects KEY=VALUE, got {item!r}")
        if key not in fields:
            raise ConfigError(f"{flag} {key}: no such field of {type(obj).__name__} "
                              f"(fields: {', '.join(sorted(fields))})")
        obj = _replace(obj, key.split("."), parse_value(key, fields[key], text, flag))
        fields = settable(obj)
    return obj


def _replace(obj, path: list[str], value):
    if len(path) == 1:
        return dataclasses.replace(obj, **{path[0]: value})
    return dataclasses.replace(obj, **{path[0]: _replace(getattr(obj, path[0]), path[1:], value)})


def help_text(obj) -> str:
    """The --set help: every settable field with its default."""
    return ("set any field of the stage's config, KEY=VALUE, repeatable (nested: td3.actor_lr=…); "
            "fields and defaults: " + ", ".join(f"{k}={v}" for k, v in settable(obj).items()))
