"""The ``dough`` command line.

``dough run [hydra overrides] [-m]`` hands everything after ``run`` to Hydra; the other
subcommands are argparse commands, one module each under ``dough_framework/commands``.
Any :class:`DoughError` becomes one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
import warnings
from collections.abc import Sequence
from types import FrameType

from dough_framework import __version__
from dough_framework.errors import DoughError, os_error_line

#: Subcommand modules under dough_framework.commands, each with ``add_parser(sub)``.
COMMANDS: tuple[str, ...] = (
    "plugins",
    "perceive",
    "calibrate",
    "calibrate_rig",
    "replay",
    "import_original",
    "report",
    "sweep_status",
    "tactile",
)


def _sigterm(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt


def _format_warning(message: Warning | str, *args: object, **kwargs: object) -> str:
    return f"warning: {message}\n"


def build_parser(commands: Sequence[str] = COMMANDS) -> argparse.ArgumentParser:
    """The ``dough`` parser with the subcommands of ``commands`` (modules imported here)."""
    parser = argparse.ArgumentParser(
        prog="dough", description="Robotic dough shaping: capture, evaluate, plan, roll."
    )
    parser.add_argument("--version", action="version", version=f"dough_framework {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.add_parser(
        "run",
        help="run the loop (Hydra overrides follow, e.g. start_point=dcd; -m sweeps)",
        add_help=False,
    )
    for name in commands:
        module = importlib.import_module(f"dough_framework.commands.{name}")
        module.add_parser(sub)
    return parser


def _commands_for(args: Sequence[str]) -> Sequence[str]:
    """The command modules a command line needs: the named subcommand's alone,
    none for ``--version``, all of them otherwise (help, a typo)."""
    first = args[0] if args else ""
    module = first.replace("-", "_")
    if module in COMMANDS and first == module.replace("_", "-"):
        return (module,)
    return () if first == "--version" else COMMANDS


def main(argv: Sequence[str] | None = None) -> int:
    args_list = list(sys.argv[1:] if argv is None else argv)
    signal.signal(signal.SIGTERM, _sigterm)
    warnings.simplefilter("default")
    warnings.formatwarning = _format_warning
    try:
        if args_list and args_list[0] == "run":
            from dough_framework.app import main as run_main

            return run_main(args_list[1:])
        if args_list[:1] in (["-sc"], ["--shell-completion"]):  # the installed completion
            from dough_framework.app import shell_completion

            names = ["run", *(c.replace("_", "-") for c in COMMANDS)]
            return shell_completion(args_list, names)
        parser = build_parser(_commands_for(args_list))
        args = parser.parse_args(args_list)
        if not getattr(args, "func", None):
            parser.print_help()
            return 0
        result: int = args.func(args)
        return result
    except DoughError as exc:
        print(f"dough: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # a path the command cannot read or write, a refused connection
        print(f"dough: error: {os_error_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("dough: interrupted; everything recorded so far is kept", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
