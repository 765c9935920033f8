"""The check every device config's ``from_mapping`` starts with."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import fields
from typing import Any

__all__ = ["check_table_keys"]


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
        Naming the bad value or key and the keys expected.
    """
    if not isinstance(d, Mapping):
        raise ValueError(f"{what} must be a table, got {d!r}")
    names = [f.name for f in fields(config_type)]
    unknown = sorted(set(d) - set(names))
    if unknown:
        raise ValueError(f"unknown key {unknown[0]!r} in the {what}; expected keys from {names}")
