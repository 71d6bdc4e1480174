"""The ``softwrist`` command: one subcommand per module of this package.

Each subcommand module has ``register(subparsers)``, which adds its parser and sets
``func`` to a ``run(args) -> int`` function. Every :class:`~softwrist.errors.SoftWristError`
(and bad input found by argparse) ends the program with a one-line message on stderr and exit
status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence
from typing import NoReturn

from softwrist.errors import SoftWristError

__all__ = ["build_parser", "main"]

#: Subcommand modules, in the order ``--help`` lists them.
SUBCOMMANDS = ("model", "simulate", "reproduce", "identify", "track", "render", "run", "campaign")


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line on stderr and exit status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    """The top-level argument parser with every subcommand registered."""
    parser = _Parser(
        prog="softwrist",
        description=(
            "Model, control, simulate and run tendon-driven soft continuum wrists. "
            "Units are SI (m, kg, s, rad, N) unless an option says otherwise."
        ),
    )
    sub = parser.add_subparsers(
        dest="command", metavar="COMMAND", required=True, parser_class=_Parser
    )
    for name in SUBCOMMANDS:
        importlib.import_module(f"softwrist.cli.{name}").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status (0 success, 2 bad input or failure)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except SoftWristError as exc:
        print(f"softwrist {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # the reader of stdout went away (e.g. `| head`)
        sys.stdout = open(os.devnull, "w")
        return 0
    except KeyboardInterrupt:
        print(f"softwrist {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
