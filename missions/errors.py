"""Errors of the command line that are not about a file: an option out of range or two that conflict.

The mission files' readers raise :class:`missions.config.toml.ConfigError` (one subclass per schema);
the CLI prints either as one ``dngvf CMD: error: …`` line (see :data:`missions.cli.main.USER_ERRORS`).
"""

from __future__ import annotations

__all__ = ["CommandLineError"]


class CommandLineError(ValueError):
    """A command-line option is out of range, or options conflict; the message names the option."""
