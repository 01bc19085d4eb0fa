"""The flight path knows no simulator: the client, the MAVLink link, logs and compare import with
``sim`` and ``jsbsim`` blocked, and ``import missions.link`` loads neither (InProcessLink comes lazily)."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

SIM_FREE = ("missions.client", "missions.link", "missions.link.base", "missions.link.mavlink",
            "missions.logs", "missions.compare")

_BLOCKED = textwrap.dedent("""
    import importlib, sys

    class Block:
        '''A meta-path finder that refuses ``sim`` and ``jsbsim`` (and their submodules).'''

        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in ("sim", "jsbsim"):
                raise ImportError(f"{name} is blocked in this test")
            return None

    sys.meta_path.insert(0, Block())
    for name in sys.argv[1:]:
        importlib.import_module(name)
    loaded = sorted(m for m in sys.modules if m.split(".")[0] in ("sim", "jsbsim"))
    assert not loaded, loaded
    print("ok")
""")


def _run(code: str, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=120,
                          check=False)


@pytest.mark.parametrize("module", SIM_FREE)
def test_imports_with_sim_and_jsbsim_blocked(module: str) -> None:
    r = _run(_BLOCKED, module)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "ok"


def test_the_blocker_does_block() -> None:
    """The finder above really refuses ``sim``: importing the in-process link through it fails."""
    r = _run(_BLOCKED, "missions.link.inprocess", "sim.world")
    assert r.returncode != 0
    assert "ImportError: sim is blocked in this test" in r.stderr


def test_in_process_link_is_reexported_lazily() -> None:
    code = textwrap.dedent("""
        import sys
        import missions.link as link
        assert "sim" not in sys.modules and "jsbsim" not in sys.modules
        from missions.link import InProcessLink
        from missions.link.inprocess import InProcessLink as direct
        assert InProcessLink is direct and link.InProcessLink is direct
        try:
            link.NoSuchName
        except AttributeError as e:
            assert "NoSuchName" in str(e)
        else:
            raise AssertionError("no AttributeError")
        print("ok")
    """)
    r = _run(code)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "ok"
