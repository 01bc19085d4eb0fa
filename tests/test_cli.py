import re

from missions.cli import main


def test_demo_prints_one_row_per_field(capsys):
    assert main(["demo", "--duration", "3", "--robots", "3"]) == 0
    out = capsys.readouterr().out
    rows = [line.split() for line in out.splitlines() if re.match(r"^(gvf|dgvf|ngvf|dngvf)\s", line)]
    assert [r[0] for r in rows] == ["gvf", "dgvf", "ngvf", "dngvf"]
    assert all(float(x) >= 0 for r in rows for x in r[1:])


def test_bad_argument_is_one_clear_line(capsys):
    assert main(["demo", "--robots", "1"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["dngvf demo: error: --robots must be >= 2, got 1"]


def test_no_command_shows_help(capsys):
    assert main([]) == 2
    assert "COMMAND" in capsys.readouterr().err
