"""The one TOML reader of the mission schemas: typed getters that name ``file: key: reason`` on error.

:class:`Table` wraps one parsed TOML table with the file it came from and its key path; each getter
checks one value and records the key as read, so that :meth:`Table.done` can refuse the keys nobody
read (a typo fails loudly instead of being ignored). :func:`load_toml` reads a file into the tables
the schemas walk. What counts as a number is :mod:`autopilot.validation`'s (bools do not), the one
check of ``sim`` and ``missions``.
"""

from __future__ import annotations

import tomllib
from collections.abc import Iterable
from enum import Enum
from pathlib import Path
from typing import Any, Literal, TypeVar, overload

from autopilot.validation import is_finite_number, is_number

__all__ = [
    "REQUIRED",
    "ConfigError",
    "Table",
    "load_toml",
    "type_name",
]

#: the default of a getter whose key must be present (``...``: a missing key is an error)
REQUIRED: Any = ...

E = TypeVar("E", bound=Enum)


class ConfigError(ValueError):
    """A configuration file is malformed; the message is ``file: key: reason``."""

    def __init__(self, path: Path | str, key: str, reason: str) -> None:
        self.path, self.key, self.reason = str(path), key, reason
        super().__init__(f"{path}: {key}: {reason}")


def type_name(val: object) -> str:
    """The TOML name of a value's type ("string", "integer", "table", ...), for messages."""
    return {str: "string", bool: "boolean", int: "integer", float: "number", list: "list",
            dict: "table"}.get(type(val), type(val).__name__)


def load_toml(path: str | Path, error: type[ConfigError] = ConfigError) -> dict[str, Any]:
    """The tables of the TOML file at ``path``; an unreadable file or bad syntax raises ``error``
    with key ``(file)`` or ``(syntax)``."""
    p = Path(path)
    try:
        with p.open("rb") as fh:
            return tomllib.load(fh)
    except OSError as exc:
        raise error(p, "(file)", f"cannot read: {exc.strerror or exc}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise error(p, "(syntax)", str(exc)) from exc


class Table:
    """One TOML table being read: typed getters whose errors (of class ``error``) name the file and
    the key path; :meth:`done` refuses the keys no getter read."""

    def __init__(self, path: Path | str, prefix: str, data: object,
                 error: type[ConfigError] = ConfigError) -> None:
        self.path, self.prefix, self.error_class = Path(path), prefix, error
        if not isinstance(data, dict):
            raise error(self.path, prefix, f"must be a table, got {type_name(data)}")
        self.data: dict[str, Any] = data
        self.seen: set[str] = set()

    def key(self, name: str) -> str:
        """The full key path of ``name`` in this table (``team.robots``)."""
        return f"{self.prefix}.{name}" if self.prefix else name

    def error(self, name: str, reason: str) -> ConfigError:
        """The error to raise about key ``name`` of this table."""
        return self.error_class(self.path, self.key(name), reason)

    def has(self, name: str) -> bool:
        return name in self.data

    def ignore(self, *names: str) -> None:
        """Mark ``names`` as read (another reader, or no one, reads them) for :meth:`done`."""
        self.seen.update(names)

    def raw(self, name: str, default: object = REQUIRED) -> object:
        """The value of ``name`` unchecked, ``default`` when absent (required when ``REQUIRED``)."""
        self.seen.add(name)
        if name not in self.data:
            if default is REQUIRED:
                raise self.error(name, "missing required key")
            return default
        return self.data[name]

    def number(self, name: str, default: object = REQUIRED, *, positive: bool = False,
               nonneg: bool = False) -> float:
        """A finite number (an integer reads as a float), > 0 with ``positive``, >= 0 with ``nonneg``."""
        val = self.raw(name, default)
        if not is_number(val):
            raise self.error(name, f"expected a number, got {type_name(val)} {val!r}")
        if not is_finite_number(val):
            raise self.error(name, f"must be finite, got {val!r}")
        x = float(val)
        if positive and not x > 0:
            raise self.error(name, f"must be > 0, got {val!r}")
        if nonneg and x < 0:
            raise self.error(name, f"must be >= 0, got {val!r}")
        return x

    def positive(self, name: str, default: object = REQUIRED) -> float:
        """A finite number > 0."""
        return self.number(name, default, positive=True)

    def integer(self, name: str, default: object = REQUIRED, *, minimum: int | None = None) -> int:
        """An integer (not a bool, not a float), at least ``minimum`` when given."""
        val = self.raw(name, default)
        if isinstance(val, bool) or not isinstance(val, int):
            raise self.error(name, f"expected an integer, got {type_name(val)} {val!r}")
        if minimum is not None and val < minimum:
            raise self.error(name, f"must be >= {minimum}, got {val}")
        return int(val)

    def string(self, name: str, default: object = REQUIRED) -> str:
        val = self.raw(name, default)
        if not isinstance(val, str):
            raise self.error(name, f"expected a string, got {type_name(val)} {val!r}")
        return val

    def boolean(self, name: str, default: object = REQUIRED) -> bool:
        val = self.raw(name, default)
        if not isinstance(val, bool):
            raise self.error(name, f"expected true or false, got {type_name(val)} {val!r}")
        return val

    def choice(self, name: str, cls: type[E], default: object = REQUIRED) -> E:
        """The member of enum ``cls`` whose value is the string given (a member as ``default``)."""
        val = self.raw(name, default)
        if isinstance(val, cls):
            return val
        for member in cls:
            if val == member.value:
                return member
        allowed = ", ".join(repr(m.value) for m in cls)
        raise self.error(name, f"unknown value {val!r}; expected one of {allowed}")

    @overload
    def vector(self, name: str, default: object = REQUIRED, *, length: Literal[2],
               positive: bool = False, fill: bool = False) -> tuple[float, float]: ...
    @overload
    def vector(self, name: str, default: object = REQUIRED, *, length: Literal[3],
               positive: bool = False, fill: bool = False) -> tuple[float, float, float]: ...
    @overload
    def vector(self, name: str, default: object = REQUIRED, *, length: int | None = None,
               positive: bool = False, fill: bool = False) -> tuple[float, ...]: ...
    def vector(self, name: str, default: object = REQUIRED, *, length: int | None = None,
               positive: bool = False, fill: bool = False) -> tuple[float, ...]:
        """A list of finite numbers, ``length`` of them when given (the overloads' tuples hold);
        with ``fill`` a single number stands for every entry."""
        val = self.raw(name, default)
        if fill and is_number(val) and length is not None:
            val = [val] * length
        if not isinstance(val, list) or not all(is_number(x) for x in val):
            what = "numbers" if length is None else f"{length} numbers"
            raise self.error(name, f"expected a list of {what}, got {type_name(val)} {val!r}")
        if length is not None and len(val) != length:
            raise self.error(name, f"expected {length} numbers, got {len(val)}")
        if not all(is_finite_number(x) for x in val):
            raise self.error(name, f"entries must be finite, got {val!r}")
        out = tuple(float(x) for x in val)
        if positive and not all(x > 0 for x in out):
            raise self.error(name, f"entries must be > 0, got {val!r}")
        return out

    def table(self, name: str, default: object = REQUIRED) -> Table:
        """The sub-table ``name`` (``default``, e.g. ``{}``, when absent; required when ``REQUIRED``)."""
        if default is REQUIRED and name not in self.data:
            self.seen.add(name)
            raise self.error(name, "missing required table")
        return Table(self.path, self.key(name), self.raw(name, default), self.error_class)

    def tables(self, name: str, default: object = REQUIRED, *, nonempty: bool = False) -> list[Table]:
        """The array of tables ``[[name]]``, one :class:`Table` per entry (keys ``name[i]``)."""
        val = self.raw(name, default)
        if not isinstance(val, list):
            raise self.error(name, f"expected an array of tables [[{name}]], got {type_name(val)}")
        if nonempty and not val:
            raise self.error(name, f"expected one or more [[{name}]] tables")
        return [Table(self.path, self.key(f"{name}[{i}]"), item, self.error_class)
                for i, item in enumerate(val)]

    def check_keys(self, allowed: Iterable[str]) -> None:
        """Refuse any key of this table outside ``allowed``, naming the first and the allowed ones."""
        allowed = set(allowed)
        extra = sorted(set(self.data) - allowed)
        if extra:
            raise self.error(extra[0], f"unknown key (allowed here: {', '.join(sorted(allowed))})")

    def done(self) -> None:
        """Refuse the keys no getter read (see :meth:`check_keys`)."""
        self.check_keys(self.seen)
