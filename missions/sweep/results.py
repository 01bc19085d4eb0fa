"""The study directory: what it holds, written so that an interrupted study leaves it consistent.

::

    DIR/study.json              the study's manifest (its identity: name, kind, cells, digest)
    DIR/cells/<cell>/           one directory per finished cell: result.json and the run's logs
                                (a flight: vehicle<i>.tlog, log.csv, events.log, summary.json as
                                ``dngvf run`` writes them; a kinematic cell: summary.json)
    DIR/results.csv             one row per finished cell (:func:`table_rows`), rewritten whole
    DIR/results.parquet         the same, when pyarrow is installed

A cell's directory is written beside its place (``cells/.<cell>.tmp``) and renamed into it, so a
cell is either there with its result.json or not at all; the tables are written to a temporary file
and renamed over the old ones. A cell whose directory is there is finished: a re-run skips it. A
directory that holds another study (another digest) is refused.

This module reads and writes files only (no simulator, no Ray): :mod:`missions.compare` uses it.
"""

from __future__ import annotations

import csv
import io
import json
import os
import shutil
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from missions.logs.files import replace_durably

__all__ = [
    "MANIFEST",
    "StudyDir",
    "StudyDirError",
    "StudyRecord",
    "column_value",
    "is_study_dir",
    "load_study_dir",
    "write_tables",
]

MANIFEST = "study.json"
FORMAT = 1  # the manifest's layout version
_BASE_COLUMNS = ("cell", "repeat")
_RESULT_COLUMNS = ("status", "error", "sim_time_s", "wall_time_s")


class StudyDirError(ValueError):
    """A directory is not the study's: another study's, not a study directory, or unreadable."""


def is_study_dir(path: Path | str) -> bool:
    return (Path(path) / MANIFEST).is_file()


def column_value(value: object) -> object:
    """An axis value as a table cell: a number, string or boolean as it is, a list or table as its
    JSON text (``[0.02, 0.01]``), which is also the value's group in ``dngvf compare``."""
    if isinstance(value, list | dict | tuple):
        return json.dumps(value)
    return value


def _read_json(p: Path) -> Any:
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise StudyDirError(f"{p}: cannot read: {exc.strerror or exc}") from exc
    except json.JSONDecodeError as exc:
        raise StudyDirError(f"{p}: not JSON: {exc}") from exc


@dataclass(frozen=True)
class StudyRecord:
    """A study directory as read back: its manifest and the finished cells' results (by cell id)."""

    dir: Path
    manifest: dict[str, Any]
    results: dict[str, dict[str, Any]]

    @property
    def name(self) -> str:
        return str(self.manifest.get("name", "?"))

    @property
    def columns(self) -> list[str]:
        """The axis columns (the axes, then field and seed)."""
        return list(self.manifest.get("columns", []))

    @property
    def axes(self) -> list[str]:
        return [a["key"] for a in self.manifest.get("axes", [])]

    @property
    def metrics(self) -> list[str]:
        return list(self.manifest.get("metrics", []))

    def rows(self) -> list[dict[str, Any]]:
        """The results table: one row per finished cell, in the study's order."""
        return table_rows(self.manifest, self.results)


def table_rows(manifest: Mapping[str, Any], results: Mapping[str, Mapping[str, Any]]) -> list[dict[str, Any]]:
    """One row per finished cell, in the study's order: ``cell``, ``repeat``, every axis value (and
    ``field``, ``seed``), ``status``, ``error``, ``sim_time_s``, ``wall_time_s``, the metrics."""
    columns = list(manifest.get("columns", []))
    metrics = list(manifest.get("metrics", []))
    rows = []
    for c in manifest.get("cells", []):
        r = results.get(c["id"])
        if r is None:
            continue
        values = dict(c["values"])
        # field and seed as run: a repeat's seed is the cell's plus the repeat
        values["field"], values["seed"] = c["field"], c["seed"]
        m = r.get("metrics") or {}
        rows.append({"cell": c["id"], "repeat": c["repeat"],
                     **{k: column_value(values.get(k)) for k in columns},
                     "status": r.get("status"), "error": r.get("error") or "",
                     "sim_time_s": r.get("sim_time_s"), "wall_time_s": r.get("wall_time_s"),
                     **{k: m.get(k) for k in metrics}})
    return rows


def _csv_text(rows: Sequence[Mapping[str, Any]], header: Sequence[str]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for r in rows:
        # None is an empty field; a float is written as repr (exact: read back it is the same number)
        w.writerow(["" if r.get(k) is None else r.get(k) for k in header])
    return buf.getvalue()


def write_tables(dir: Path, manifest: Mapping[str, Any],
                 results: Mapping[str, Mapping[str, Any]]) -> list[Path]:
    """Rewrite ``results.csv`` (and ``results.parquet`` with pyarrow) from the finished cells, each
    renamed over the old one whole."""
    rows = table_rows(manifest, results)
    header = [*_BASE_COLUMNS, *manifest.get("columns", []), *_RESULT_COLUMNS, *manifest.get("metrics", [])]
    csv_path = dir / "results.csv"
    replace_durably(csv_path, _csv_text(rows, header).encode("utf-8"))
    out = [csv_path]
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:  # optional: the CSV holds the same
        return out
    cols: dict[str, list[Any]] = {k: [r.get(k) for r in rows] for k in header}
    arrays = {}
    for k, vals in cols.items():
        try:
            arrays[k] = pa.array(vals)
        except (pa.ArrowInvalid, pa.ArrowTypeError):  # mixed types in one axis: its values as text
            arrays[k] = pa.array([None if v is None else str(v) for v in vals], type=pa.string())
    pq_path = dir / "results.parquet"
    tmp = pq_path.with_name(pq_path.name + ".tmp")
    pq.write_table(pa.table(arrays), tmp)
    os.replace(tmp, pq_path)
    out.append(pq_path)
    return out


def load_study_dir(path: Path | str) -> StudyRecord:
    """Read a study directory back (what ``dngvf compare DIR`` does)."""
    d = Path(path)
    manifest = _read_json(d / MANIFEST)
    if not isinstance(manifest, dict) or "cells" not in manifest:
        raise StudyDirError(f"{d / MANIFEST}: not a study manifest (no cells)")
    results = {}
    for c in manifest["cells"]:
        p = d / "cells" / c["id"] / "result.json"
        if p.is_file():
            results[c["id"]] = _read_json(p)
    return StudyRecord(d, manifest, results)


def _describe(manifest: Mapping[str, Any]) -> str:
    return (f"{manifest.get('name', '?')!r}, {len(manifest.get('cells', []))} cells, digest "
            f"{str(manifest.get('digest', '?'))[:12]}")


class StudyDir:
    """The directory of one study being run: :meth:`open` creates it or checks it holds this study
    (``manifest["digest"]``), :meth:`write_cell` adds a finished cell atomically, :meth:`write_tables`
    rewrites the tables."""

    def __init__(self, path: Path, manifest: dict[str, Any], results: dict[str, dict[str, Any]]) -> None:
        self.path, self.manifest, self.results = path, manifest, results

    @property
    def cells_dir(self) -> Path:
        return self.path / "cells"

    @classmethod
    def open(cls, path: Path | str, manifest: dict[str, Any]) -> StudyDir:
        """The study directory at ``path`` for the study of ``manifest`` (created when absent or empty;
        refused when it holds another study or anything else)."""
        d = Path(path)
        if d.exists() and not d.is_dir():
            raise StudyDirError(f"{d}: exists and is not a directory; choose another --out")
        if d.is_dir() and any(d.iterdir()):
            if not is_study_dir(d):
                raise StudyDirError(f"{d}: exists, is not empty and holds no study ({MANIFEST}); it is never "
                                    f"overwritten — choose another --out or remove it")
            there = _read_json(d / MANIFEST)
            if not isinstance(there, dict):
                raise StudyDirError(f"{d / MANIFEST}: not a study manifest")
            if there.get("digest") != manifest["digest"]:
                raise StudyDirError(
                    f"{d}: holds another study ({_describe(there)}); this one is {_describe(manifest)}: "
                    f"choose another --out or remove it")
        d.mkdir(parents=True, exist_ok=True)
        (d / "cells").mkdir(exist_ok=True)
        for left in (d / "cells").glob(".*.tmp"):  # a cell being written when the study was killed
            shutil.rmtree(left, ignore_errors=True)
        replace_durably(d / MANIFEST, (json.dumps(manifest, indent=2, default=str) + "\n").encode())
        rec = load_study_dir(d)
        return cls(d, manifest, dict(rec.results))

    def finished(self, cell_id: str) -> bool:
        return cell_id in self.results

    def write_cell(self, cell_id: str, result: dict[str, Any], files: Sequence[tuple[str, bytes]]) -> Path:
        """Write a finished cell: its files and result.json into ``cells/.<cell>.tmp``, renamed into
        ``cells/<cell>`` (an earlier result of the cell, a failed one retried, is replaced)."""
        final = self.cells_dir / cell_id
        tmp = self.cells_dir / f".{cell_id}.tmp"
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir()
        for name, data in files:
            if Path(name).name != name or name in ("", ".", "..", "result.json"):
                raise StudyDirError(f"cell {cell_id}: a log file named {name!r} is not a file name")
            (tmp / name).write_bytes(data)
        (tmp / "result.json").write_text(json.dumps(result, indent=2, default=str) + "\n", encoding="utf-8")
        if final.exists():
            old = self.cells_dir / f".{cell_id}.old.tmp"
            shutil.rmtree(old, ignore_errors=True)
            os.replace(final, old)
            os.replace(tmp, final)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, final)
        self.results[cell_id] = result
        return final

    def write_tables(self) -> list[Path]:
        return write_tables(self.path, self.manifest, self.results)
