"""The one TOML reader (missions/config/toml.py): typed getters naming file, key and reason."""

import math
import subprocess
import sys
from enum import Enum
from pathlib import Path

import pytest

from missions.config.flight import FlightConfigError
from missions.config.kinematic import MissionConfigError
from missions.config.plan import PlanConfigError
from missions.config.toml import ConfigError, Table, load_toml

ROOT = Path(__file__).resolve().parents[1]


class Colour(Enum):
    RED = "red"
    BLUE = "blue"


def _err(fn):
    with pytest.raises(ConfigError) as info:
        fn()
    return info.value


def test_every_schema_error_is_one_config_error_with_file_key_reason():
    for cls in (MissionConfigError, FlightConfigError, PlanConfigError):
        e = cls(Path("m.toml"), "team.robots", "must be >= 1")
        assert isinstance(e, ConfigError) and isinstance(e, ValueError)
        assert str(e) == "m.toml: team.robots: must be >= 1"
        assert (e.path, e.key, e.reason) == ("m.toml", "team.robots", "must be >= 1")


def test_getters_check_types_and_ranges_and_name_the_key():
    t = Table("f.toml", "team", {"n": 3, "x": 2.5, "b": True, "s": "red", "v": [1, 2.0], "bad": math.nan})
    assert t.integer("n", minimum=1) == 3 and t.number("x", positive=True) == 2.5
    assert t.boolean("b") is True and t.choice("s", Colour) is Colour.RED
    assert t.vector("v", length=2) == (1.0, 2.0) and t.number("missing", 7.0) == 7.0
    e = _err(lambda: t.number("b"))
    assert e.key == "team.b" and e.reason == "expected a number, got boolean True"  # a bool is no number
    assert "must be finite" in _err(lambda: t.number("bad")).reason
    assert _err(lambda: t.integer("x")).reason.startswith("expected an integer, got number")
    assert _err(lambda: t.vector("v", length=3)).reason == "expected 3 numbers, got 2"
    assert _err(lambda: t.choice("n", Colour)).reason == "unknown value 3; expected one of 'red', 'blue'"
    assert _err(lambda: t.string("absent")).reason == "missing required key"
    assert _err(lambda: t.table("absent")).reason == "missing required table"
    assert Table("f.toml", "", {"x": 2}).vector("x", length=3, fill=True) == (2.0, 2.0, 2.0)
    scalar = Table("f", "", {"x": 2})
    assert "expected a list of 3 numbers" in _err(lambda: scalar.vector("x", length=3)).reason  # no fill


def test_unknown_keys_are_refused_by_done_and_check_keys():
    t = Table("f.toml", "gains", {"k": 1.0, "kk": 2.0})
    t.number("k")
    e = _err(t.done)
    assert e.key == "gains.kk" and e.reason == "unknown key (allowed here: k)"
    t.ignore("kk")
    t.done()
    assert _err(lambda: Table("f", "p", {"a": 1, "z": 2}).check_keys({"a"})).key == "p.z"


def test_arrays_of_tables_and_the_error_class_carry_through():
    top = Table("f.toml", "", {"phase": [{"start": 0.0}, 3]}, MissionConfigError)
    with pytest.raises(MissionConfigError, match=r"f\.toml: phase\[1\]: must be a table, got integer"):
        top.tables("phase")
    assert "expected one or more [[obstacle]] tables" in _err(
        lambda: Table("f", "", {"obstacle": []}).tables("obstacle", nonempty=True)).reason
    assert "array of tables" in _err(lambda: Table("f", "", {"obstacle": {}}).tables("obstacle")).reason


def test_load_toml_names_unreadable_files_and_bad_syntax(tmp_path):
    with pytest.raises(PlanConfigError, match=r"\(file\): cannot read"):
        load_toml(tmp_path / "nope.toml", PlanConfigError)
    bad = tmp_path / "bad.toml"
    bad.write_text("[a\n")
    assert _err(lambda: load_toml(bad)).key == "(syntax)"
    good = tmp_path / "good.toml"
    good.write_text("[a]\nb = 1\n")
    assert load_toml(good) == {"a": {"b": 1}}


def test_an_integer_too_large_for_a_float_is_not_finite():
    t = Table("f.toml", "team", {"x": 10**400, "v": [1, 10**400]})
    assert "x: must be finite" in str(_err(lambda: t.number("x")))
    assert "v: entries must be finite" in str(_err(lambda: t.vector("v")))


def test_no_module_state_is_changed_by_importing_the_figures():
    # the figure modules use matplotlib.figure.Figure: importing them picks no backend, loads no pyplot
    code = ("import sys, matplotlib; "
            "import missions.plots.kinematic, missions.plots.planning, missions.plots.flight; "
            "print('matplotlib.pyplot' in sys.modules, matplotlib.rcParams._get_backend_or_none())")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         check=True, env={"PATH": "", "MPLBACKEND": ""}).stdout.split()
    assert out == ["False", "None"]
