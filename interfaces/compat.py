"""What the package uses from Python 3.11's standard library, with its 3.10 stand-ins.

The package targets Python 3.10+ (the Stretch 3's Ubuntu 22.04 ships 3.10).
Import these names from here, never straight from ``tomllib``, ``enum`` or
``typing``:

- ``tomllib``: the standard library's TOML reader, or ``tomli`` (the same
  code, a dependency on 3.10 only);
- ``Self``: ``typing.Self``, or ``typing_extensions.Self`` on 3.10;
- ``StrEnum``: ``enum.StrEnum``, or on 3.10 a ``str`` enum whose ``str()``
  and ``format()`` give the value, as 3.11's does.
"""

from __future__ import annotations

import enum
import sys

__all__ = ["Self", "StrEnum", "tomllib"]

if sys.version_info >= (3, 11):
    from enum import StrEnum
    from typing import Self

    import tomllib
else:  # pragma: no cover - exercised by the Python 3.10 run of the suite
    import tomli as tomllib
    from typing_extensions import Self

    class StrEnum(str, enum.Enum):
        """Python 3.11's ``enum.StrEnum``: members are strings, ``str(member)`` is the value."""

        def __str__(self) -> str:
            return str(self.value)

        def __format__(self, format_spec: str) -> str:
            return format(str(self.value), format_spec)
