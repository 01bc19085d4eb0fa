"""A study file: a base mission and the axes whose Cartesian product are the cells, each checked by the
mission's own reader before anything runs.

Layout (``docs/sweeps.md``)::

    [study]   name (required), description, base (required: a bundled mission name or a path, flight
              or kinematic), kind ("flight" | "kinematic"; default: told from the base), repeat
    [axes]    KEY = [VALUE, ...] per axis; KEY is any key of the mission, dotted ("guidance.kc",
              "faults.loss", "phase[0].v"), or one of the aliases "field" and "seed"

An axis value replaces the key in the base mission's parsed TOML tables (:func:`set_key`), and the
result is read by the mission's own reader (:func:`missions.config.flight.parse_flight` or
:func:`missions.config.kinematic.parse_mission`), so a value is checked exactly as it would be in the
file, and an axis that names an unknown key is refused by the same "unknown key" check. A cell runs one
field: a kinematic mission's ``mission.fields`` become an implicit ``field`` axis when the study has
none. Run ``r`` of a cell (``repeat`` > 1) is the cell with its seed increased by ``r``: each run is a
mission of its own, with its own identity (:attr:`Cell.id`, a hash of its resolved tables).

Errors are :class:`StudyConfigError` (a :class:`~missions.config.toml.ConfigError`): ``file: key:
reason``, the key being the study's (``axes.guidance.kc``), the reason quoting the mission's message.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import re
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import Any

from missions.config.flight import FlightMission, parse_flight, resolve_mission
from missions.config.kinematic import MissionConfig, parse_mission
from missions.config.toml import ConfigError, Table, load_toml, type_name

__all__ = [
    "ALIASES",
    "Axis",
    "Cell",
    "MissionKind",
    "Study",
    "StudyConfigError",
    "canonical_json",
    "load_study",
    "parse_study",
    "resolve_tables",
    "set_key",
]


class StudyConfigError(ConfigError):
    """A study file is malformed, or one of its cells is refused by the mission; ``file: key: reason``."""


class MissionKind(Enum):
    """What a cell runs: a headless flight (``dngvf run``) or the kinematic runner (``dngvf kinematic``)."""

    FLIGHT = "flight"
    KINEMATIC = "kinematic"


#: the short axis names, per kind, and the mission key each stands for
ALIASES: dict[MissionKind, dict[str, str]] = {
    MissionKind.FLIGHT: {"field": "guidance.field", "seed": "sim.seed"},
    # a kinematic file lists its fields; a cell runs one of them
    MissionKind.KINEMATIC: {"field": "mission.fields", "seed": "initial.seed"},
}

_SEGMENT = re.compile(r"^([A-Za-z0-9_-]+)(?:\[(\d+)\])?$")


def canonical_json(obj: object) -> str:
    """One text per value (sorted keys, no spaces): what identities are hashed from."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=True, default=str)


def _digest(obj: object) -> str:
    return hashlib.sha256(canonical_json(obj).encode()).hexdigest()


def set_key(tables: Mapping[str, Any], key: str, value: object) -> dict[str, Any]:
    """A copy of the TOML ``tables`` with the dotted ``key`` set to ``value``; missing tables on the way
    are created (``faults.loss`` without [faults]), ``name[i]`` steps into an array of tables. Raises
    :class:`ValueError` naming the step that is no table."""
    out = copy.deepcopy(dict(tables))
    node: Any = out
    parts = key.split(".")
    walked: list[str] = []
    for n, part in enumerate(parts):
        m = _SEGMENT.match(part)
        if m is None:
            raise ValueError(f"{part!r} is not a key (letters, digits, '_' or '-', optionally [index])")
        name, index = m.group(1), m.group(2)
        walked.append(part)
        last = n == len(parts) - 1
        if index is not None:
            arr = node.get(name)
            i = int(index)
            if not isinstance(arr, list) or not i < len(arr) or not isinstance(arr[i], dict):
                have = "none" if not isinstance(arr, list) else f"{len(arr)}"
                raise ValueError(f"{'.'.join(walked)}: the mission has no such table ([[{name}]] tables: "
                                 f"{have})")
            if last:
                raise ValueError(f"{'.'.join(walked)}: names a whole table; name one of its keys")
            node = arr[i]
            continue
        if last:
            node[name] = copy.deepcopy(value)
            break
        nxt = node.setdefault(name, {})
        if not isinstance(nxt, dict):
            raise ValueError(f"{'.'.join(walked)} is a {type_name(nxt)}, not a table")
        node = nxt
    return out


def _flatten(prefix: str, data: Mapping[str, Any]) -> Iterator[tuple[str, Any]]:
    """[axes] as (dotted key, values): an unquoted dotted key (``guidance.kc = ...``) is a nested table
    to TOML, the quoted one (``"guidance.kc" = ...``) a single key; both mean the same axis."""
    for k, v in data.items():
        key = f"{prefix}.{k}" if prefix else str(k)
        if isinstance(v, dict):
            yield from _flatten(key, v)
        else:
            yield key, v


@dataclass(frozen=True)
class Axis:
    """One axis: the key as the study names it, the mission key it sets, and its values."""

    key: str
    mission_key: str
    values: tuple[Any, ...]


@dataclass(frozen=True)
class Cell:
    """One run of the study: the resolved mission tables (what travels to the worker) and where it sits
    in the study (its axis values, its repeat, the field and seed it runs)."""

    id: str  # hash of the kind and the resolved tables: the same mission is the same cell
    index: int  # position in the study (the table's row order)
    values: tuple[tuple[str, Any], ...]  # (axis key, value), the study's axes in order
    repeat: int
    field: str
    seed: int
    tables: dict[str, Any]

    @property
    def label(self) -> str:
        """The cell's axis values, e.g. ``field=gvf seed=1``."""
        parts = [f"{k}={json.dumps(v)}" for k, v in self.values]
        if self.repeat:
            parts.append(f"repeat={self.repeat}")
        return " ".join(parts) or "(base)"


@dataclass(frozen=True)
class Study:
    """A validated study: its base mission, axes and cells (in product order, repeats innermost)."""

    path: Path
    name: str
    description: str
    kind: MissionKind
    base: Path  # where the base mission was read (on the submitting machine only)
    base_tables: dict[str, Any]
    repeat: int
    axes: tuple[Axis, ...]
    cells: tuple[Cell, ...]

    @property
    def columns(self) -> tuple[str, ...]:
        """The axis columns of the results table: the axes in file order, then ``field`` and ``seed``
        when they are not axes."""
        keys = [a.key for a in self.axes]
        return tuple(keys + [k for k in ("field", "seed") if k not in keys])

    @property
    def digest(self) -> str:
        """The study's identity: its name, kind and cells; a directory holding another is refused."""
        return _digest({"name": self.name, "kind": self.kind.value, "cells": [c.id for c in self.cells]})


def _mission_key(kind: MissionKind, key: str) -> str:
    return ALIASES[kind].get(key, key)


def _axis_value(kind: MissionKind, key: str, value: object) -> object:
    """The value set in the tables: a kinematic ``field`` is a one-entry ``mission.fields``."""
    if kind is MissionKind.KINEMATIC and key == "field":
        return [value]
    return value


def resolve_tables(kind: MissionKind, tables: Mapping[str, Any],
                   path: Path | str) -> FlightMission | MissionConfig:
    """The mission of ``kind`` read from ``tables`` by its own reader (``path`` names it in messages)."""
    if kind is MissionKind.FLIGHT:
        return parse_flight(dict(tables), path)
    return parse_mission(dict(tables), path)


def _detect_kind(tables: Mapping[str, Any]) -> MissionKind:
    # a kinematic file has [[phase]]es; a flight file has a [team] of vehicles and no phases
    return MissionKind.KINEMATIC if "phase" in tables else MissionKind.FLIGHT


def _resolve_base(study_path: Path, base: str) -> Path:
    """A path relative to the study file when it is there, else as ``dngvf run`` finds it (a path from
    here, or a bundled name)."""
    p = Path(base)
    if not p.is_absolute() and (study_path.parent / p).is_file():
        return study_path.parent / p
    return resolve_mission(base)


def load_study(path: str | Path) -> Study:
    """Read and validate the study at ``path`` and every cell's mission; raises :class:`StudyConfigError`
    (or the base mission's own error when the base file itself is bad)."""
    p = Path(path)
    return parse_study(load_toml(p, StudyConfigError), p)


def parse_study(data: dict[str, Any], path: Path | str = "<study>") -> Study:
    """Validate an already parsed study document (``path``: for messages, and where a relative base is
    looked for first)."""
    p = Path(path)
    top = Table(p, "", data, StudyConfigError)
    st = top.table("study")
    name = st.string("name")
    if not name.strip():
        raise st.error("name", "must not be empty")
    description = st.string("description", "")
    base_name = st.string("base")
    base = _resolve_base(p, base_name)
    if not base.is_file():
        raise st.error("base", f"no mission {base_name!r}: neither a file ({base}) nor a bundled name")
    base_tables = load_toml(base, StudyConfigError)
    kind = st.choice("kind", MissionKind, _detect_kind(base_tables))
    repeat = st.integer("repeat", 1, minimum=1)
    st.done()
    ax = top.table("axes", {})
    ax.ignore(*ax.data)
    top.done()
    resolve_tables(kind, base_tables, base)  # a bad base is refused as its own file, before any axis

    axes: list[Axis] = []
    for key, values in _flatten("", ax.data):
        akey = f"axes.{key}"
        if not isinstance(values, list) or not values:
            raise StudyConfigError(p, akey, f"expected a non-empty list of values, got {type_name(values)} "
                                   f"{values!r}")
        if key in {a.key for a in axes}:
            raise StudyConfigError(p, akey, "given twice")
        mkey = _mission_key(kind, key)
        if mkey in {a.mission_key for a in axes}:
            raise StudyConfigError(p, akey, f"sets {mkey}, as another axis does")
        try:
            set_key(base_tables, mkey, None)  # the key's path is walkable in this mission
        except ValueError as exc:
            raise StudyConfigError(p, akey, f"not a key of the {kind.value} mission {base}: {exc}") from None
        axes.append(Axis(key, mkey, tuple(values)))
    cells = _cells(p, kind, base, base_tables, tuple(axes), repeat)
    return Study(path=p, name=name, description=description, kind=kind, base=base,
                 base_tables=base_tables, repeat=repeat, axes=tuple(axes), cells=cells)


def _field_seed(kind: MissionKind, m: FlightMission | MissionConfig) -> tuple[list[str], int]:
    if isinstance(m, FlightMission):
        return [m.field.value], m.seed
    return [f.value for f in m.fields], m.initial.seed


def _refused(p: Path, kind: MissionKind, base: Path, axes: tuple[Axis, ...],
             values: tuple[tuple[str, Any], ...], exc: ConfigError) -> StudyConfigError:
    """The study's error for a cell the mission refused: named after the axis whose key the mission
    names (an unknown key, or a bad value), else after the cell."""
    for axis, (_, value) in zip(axes, values, strict=False):
        mk = axis.mission_key
        if exc.key == mk or exc.key.startswith((mk + ".", mk + "[")) or mk.startswith(exc.key + "."):
            if exc.reason.startswith("unknown key"):
                return StudyConfigError(p, f"axes.{axis.key}",
                                        f"not a key of the {kind.value} mission: {exc}")
            return StudyConfigError(p, f"axes.{axis.key}", f"value {json.dumps(value)} refused by the "
                                    f"mission: {exc}")
    cell = ", ".join(f"{k} = {json.dumps(v)}" for k, v in values) or "the base"
    return StudyConfigError(p, "axes", f"the cell {cell} is refused by the mission: {exc}")


def _cells(p: Path, kind: MissionKind, base: Path, base_tables: dict[str, Any], axes: tuple[Axis, ...],
           repeat: int) -> tuple[Cell, ...]:
    keys = {a.key for a in axes}
    implicit_fields = "field" not in keys and kind is MissionKind.KINEMATIC
    cells: list[Cell] = []
    seen: dict[str, Cell] = {}
    for combo in itertools.product(*(a.values for a in axes)):
        values = tuple((a.key, v) for a, v in zip(axes, combo, strict=True))
        tables = base_tables
        for a, v in zip(axes, combo, strict=True):
            tables = set_key(tables, a.mission_key, _axis_value(kind, a.key, v))
        try:
            fields, seed = _field_seed(kind, resolve_tables(kind, tables, base))
        except ConfigError as exc:
            raise _refused(p, kind, base, axes, values, exc) from None
        for fld in fields if implicit_fields else fields[:1]:
            per_field = set_key(tables, "mission.fields", [fld]) if implicit_fields else tables
            for r in range(repeat):
                run_tables = per_field
                if r:
                    run_tables = set_key(per_field, _mission_key(kind, "seed"), seed + r)
                    try:
                        resolve_tables(kind, run_tables, base)
                    except ConfigError as exc:
                        raise _refused(p, kind, base, axes, values, exc) from None
                cell = Cell(id=_digest({"kind": kind.value, "mission": run_tables})[:12], index=len(cells),
                            values=values, repeat=r, field=fld, seed=seed + r, tables=run_tables)
                if cell.id in seen:
                    raise StudyConfigError(p, "axes", f"the cells {seen[cell.id].label} and {cell.label} "
                                           f"are the same mission; give each value once")
                seen[cell.id] = cell
                cells.append(cell)
    return tuple(cells)
