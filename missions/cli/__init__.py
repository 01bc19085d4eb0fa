"""The ``dngvf`` command line: :mod:`missions.cli.main` dispatches, one module per command."""

from missions.cli.main import main

__all__ = ["main"]
