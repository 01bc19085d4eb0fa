"""A run directory and the two ways its files are written so that a killed process leaves them whole:
:class:`WholeWrites` (appended pieces, one ``os.write`` each) and :func:`replace_durably` (a whole
document renamed over the previous one)."""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["LogError", "RunDirExistsError", "WholeWrites", "prepare_run_dir", "replace_durably"]


class LogError(ValueError):
    """A log was used wrongly (closed, bad vehicle index)."""


class RunDirExistsError(LogError):
    """The run directory exists and is not empty; it is never overwritten silently."""


def prepare_run_dir(path: Path | str) -> Path:
    """Create ``path`` (parents too); refuse an existing non-empty one."""
    p = Path(path)
    if p.exists():
        if not p.is_dir():
            raise RunDirExistsError(f"{p}: exists and is not a directory; choose another --out")
        if any(p.iterdir()):
            raise RunDirExistsError(f"{p}: exists and is not empty; it is never overwritten — "
                                    f"choose another --out or remove it")
    p.mkdir(parents=True, exist_ok=True)
    return p


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:  # a regular file takes it in one call; a short write (disk full …) goes on
        view = view[os.write(fd, view):]


class WholeWrites:
    """A new file written with one ``os.write`` per :meth:`write` and no user-space buffer: what a
    killed process leaves on disk is exactly the pieces whose ``write`` returned (the kernel's page
    cache survives the process), so pieces that are whole rows, lines or frames stay whole."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._fd: int | None = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)

    @property
    def closed(self) -> bool:
        return self._fd is None

    def write(self, data: bytes) -> None:
        if self._fd is None:
            raise LogError(f"{self.path.name}: written after close")
        _write_all(self._fd, data)

    def close(self) -> None:
        if self._fd is not None:
            fd, self._fd = self._fd, None
            os.close(fd)


def replace_durably(path: Path, data: bytes) -> None:
    """Write ``path`` durably: a temporary file beside it, fsynced, renamed over the old one (never a
    half-written file, even if the process is killed), and the directory fsynced."""
    tmp = path.with_name(path.name + ".tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)
    try:
        _write_all(fd, data)
        os.fsync(fd)
    finally:
        os.close(fd)
    os.replace(tmp, path)
    _fsync_dir(path.parent)


def _fsync_dir(path: Path) -> None:
    """Make a rename in ``path`` durable (where directories can be opened: not on Windows)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass  # some file systems refuse fsync on a directory; the rename itself is still atomic
    finally:
        os.close(fd)
