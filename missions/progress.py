"""Progress bars for long work (flights, kinematic runs, ablations, plans): tqdm on stderr, drawn only on
a terminal and never with ``quiet``, so logs and pipes stay clean."""

from __future__ import annotations

import sys

from tqdm import tqdm

__all__ = ["FractionBar", "bar"]


def bar(label: str, total: float | None, *, unit: str = "%", quiet: bool = False,
        position: int | None = None) -> tqdm:
    """A tqdm bar on stderr of ``total`` units (a counter when None); off with ``quiet``, off when
    stderr is no terminal."""
    fmt = None if total is None else "{desc} {percentage:3.0f}%|{bar}| {elapsed}<{remaining}{postfix}"
    return tqdm(total=total, desc=label, unit=unit, file=sys.stderr, disable=True if quiet else None,
                position=position, leave=True, dynamic_ncols=True, bar_format=fmt)


class FractionBar:
    """A ``progress(fraction)`` callback (as :func:`guidance.kinematic.run` calls it, 0 to 1) that moves
    a bar labelled ``label``; it closes the bar at 1."""

    def __init__(self, label: str, *, quiet: bool = False, position: int | None = None) -> None:
        self._bar = bar(label, 100.0, quiet=quiet, position=position)

    def __call__(self, fraction: float) -> None:
        self._bar.update(100.0 * min(max(fraction, 0.0), 1.0) - self._bar.n)
        if fraction >= 1.0:
            self._bar.close()
