"""Errors that the CLI reports as one line (what is wrong and what to do)."""

from __future__ import annotations


class DoughError(Exception):
    """Base of every error the framework reports to the user without a traceback."""


class ConfigError(DoughError):
    """A configuration value, plugin name or parameter is wrong."""


class PluginError(DoughError):
    """A plugin could not be loaded or registered."""


class PerceptionError(DoughError):
    """A frame could not be interpreted (no target, no dough, bad depth, ...)."""


class HardwareError(DoughError):
    """A device, SDK or link is missing or failed; the arm has been stopped."""


class RecordingError(DoughError):
    """A recording file is unreadable, foreign, corrupt or from a newer format."""


def os_error_line(exc: OSError) -> str:
    """What an ``OSError`` says in one line: the path and the reason (a file or folder
    the command cannot read or write), or the reason alone (a refused connection)."""
    if exc.filename:
        return f"{exc.filename}: {exc.strerror}; check the path and its permissions"
    return str(exc.strerror or exc)
