"""Progress bars (missions/progress.py, `dngvf run`'s FlightBar): drawn on a terminal only, never with
--quiet, and the work's own output is unchanged."""

import io
import sys

import pytest

from missions.cli.run import FlightBar
from missions.client import Stage
from missions.progress import FractionBar, bar
from missions.runner import Progress


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.mark.parametrize(("stream", "quiet", "drawn"), [
    (_Terminal(), False, True), (_Terminal(), True, False), (io.StringIO(), False, False),
])
def test_bars_are_drawn_on_a_terminal_unless_quiet(monkeypatch, stream, quiet, drawn):
    monkeypatch.setattr(sys, "stderr", stream)
    fb = FractionBar("gvf", quiet=quiet)
    for f in (0.0, 0.5, 1.0):
        fb(f)
    flight = FlightBar("dngvf", quiet=quiet)
    flight(Progress(Stage.GUIDANCE, 12.5, 0.5))
    flight(Progress(Stage.DONE, 30.0, 1.0))
    flight.close()  # closing twice (DONE, then the command's finally) is harmless
    with bar("plan", None, unit=" iterations", quiet=quiet) as b:
        b.update(3)
    text = stream.getvalue()
    if drawn:
        assert "gvf 100%" in text and "dngvf 100%" in text and "done t = 30.0 s" in text
        assert "plan: 3 iterations" in text
    else:
        assert text == ""
