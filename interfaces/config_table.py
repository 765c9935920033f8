"""The check every device config's ``from_mapping`` starts with, and the nearest-key hint."""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Mapping
from dataclasses import fields
from typing import Any

__all__ = ["check_table_keys", "did_you_mean", "nearest_key"]


def nearest_key(key: str, names: Iterable[str]) -> str | None:
    """The valid name closest to a mistyped ``key`` (``difflib`` ratio >= 0.6), or None."""
    matches = difflib.get_close_matches(str(key), list(names), n=1, cutoff=0.6)
    return matches[0] if matches else None


def did_you_mean(key: str, names: Iterable[str]) -> str:
    """``" (did you mean 'x'?)"`` for the nearest valid name, or ``""`` when none is close."""
    best = nearest_key(key, names)
    return f" (did you mean {best!r}?)" if best is not None else ""


def check_table_keys(d: Any, config_type: type, what: str) -> None:
    """Refuse a protocol table that is not a mapping or has unknown keys.

    Parameters
    ----------
    d : object
        The table read from the protocol file (e.g. ``[conditions.joystick]``).
    config_type : dataclass type
        The config whose field names are the allowed keys.
    what : str
        How the message names the table (``"joystick config"``).

    Raises
    ------
    ValueError
        Naming the bad value or the unknown key, the nearest valid key, and the
        keys expected.
    """
    if not isinstance(d, Mapping):
        raise ValueError(f"{what} must be a table, got {d!r}")
    names = [f.name for f in fields(config_type)]
    unknown = sorted(set(d) - set(names))
    if unknown:
        raise ValueError(
            f"unknown key {unknown[0]!r} in the {what}{did_you_mean(unknown[0], names)}; expected keys from {names}"
        )
