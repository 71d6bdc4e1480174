"""The ``softwrist`` command: one subcommand per module of this package.

Each subcommand module has ``register(subparsers)``, which adds its parser and sets
``func`` to a ``run(args) -> int`` function. Every failure ends with a one-line message on
stderr, never a traceback (:data:`EXIT_STATUSES`): bad usage or bad input (argparse, a
:class:`~softwrist.errors.ConfigError`) exits 2 before any work starts; a runtime failure (a
device, a solver, the file system, or a bug) exits 1; Ctrl-C exits 130.
"""

from __future__ import annotations

import argparse
import atexit
import contextlib
import copy
import importlib
import os
import re
import signal
import sys
import warnings
from collections.abc import Callable, Iterator, Sequence
from typing import Any, NoReturn

from softwrist.cli.extras import check_extras
from softwrist.cli.version import VersionAction
from softwrist.errors import ConfigError, MismatchWarning, SoftWristError

__all__ = ["EXIT_STATUSES", "build_parser", "main", "subcommand_parsers"]

#: Subcommand modules, in the order ``--help`` lists them.
SUBCOMMANDS = (
    "model",
    "simulate",
    "reproduce",
    "identify",
    "track",
    "render",
    "calibrate",
    "run",
    "export",
    "campaign",
    "tac",
    "twin",
    "rerun",
)

#: The exit statuses of every subcommand (printed by ``softwrist --help``).
EXIT_STATUSES = (
    "exit status: 0 success; 1 runtime failure (device, solver, file system; on the rig after "
    "the safe stop); 2 bad usage or bad input, found before any work starts; 130 Ctrl-C. "
    "Every failure is one line on stderr."
)


_ROLE = re.compile(r":(?:class|func|meth|mod|data|attr):`~?(?:[\w.]*\.)?([\w]+)`")


def plain(text: str | None) -> str | None:
    """A docstring as a user reads it: Sphinx roles to their names, no double backticks."""
    if text is None:
        return None
    return _ROLE.sub(r"\1", text).replace("``", "")


class _ShowDefaults(argparse.HelpFormatter):
    """Help that ends with the default of every option whose text does not already say it, and
    names a deprecated spelling (:func:`~softwrist.cli.options.deprecated_alias`) only there."""

    def _format_action_invocation(self, action: argparse.Action) -> str:
        old = getattr(action, "deprecated_strings", ())
        if old:
            action = copy.copy(action)
            action.option_strings = [s for s in action.option_strings if s not in old]
        return super()._format_action_invocation(action)

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        old = getattr(action, "deprecated_strings", ())
        if old:
            text += f" ({', '.join(old)}: the deprecated spelling)"
        default = action.default
        if (
            action.option_strings
            and "default" not in text
            and default is not None
            and default is not False
            and default is not argparse.SUPPRESS
            and default != []
        ):
            text += " (default: %(default)s)"
        return text


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line on stderr and exit status 2, whose
    descriptions read as plain text and whose options show their defaults."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs["description"] = plain(kwargs.get("description"))
        base = kwargs.get("formatter_class", argparse.HelpFormatter)
        kwargs["formatter_class"] = type("Formatter", (_ShowDefaults, base), {})
        super().__init__(*args, **kwargs)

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
        epilog=EXIT_STATUSES,
    )
    parser.add_argument("--version", action=VersionAction)
    sub = parser.add_subparsers(
        dest="command", metavar="COMMAND", required=True, parser_class=_Parser
    )
    for name in SUBCOMMANDS:
        importlib.import_module(f"softwrist.cli.{name}").register(sub)
    return parser


def subcommand_parsers(
    parser: argparse.ArgumentParser, path: str = ""
) -> Iterator[tuple[str, argparse.ArgumentParser]]:
    """``("command [subcommand ...]", parser)`` of every subcommand of ``parser`` at every depth
    (``calibrate board``, ``twin export`` ...), walked from the parsers themselves."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                full = f"{path} {name}".strip()
                yield full, sub
                yield from subcommand_parsers(sub, full)


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _warning_printer(name: str, default: Callable[..., None]) -> Callable[..., None]:
    """``warnings.showwarning`` that prints a :class:`MismatchWarning` (data that do not fit
    their settings, with what to set) as one ``softwrist CMD: warning: ...`` line."""

    def show(message: Warning | str, category: type[Warning], *rest: Any, **kw: Any) -> None:
        if issubclass(category, MismatchWarning):
            print(f"{name}: warning: {_one_line(str(message))}", file=sys.stderr)
        else:
            default(message, category, *rest, **kw)

    return show


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status (:data:`EXIT_STATUSES`).

    As the program (``argv`` None: the ``softwrist`` script, ``python -m``), the process ends
    with that status right after the interpreter's exit handlers (:mod:`atexit`), without the
    second of module teardown in which a Ctrl-C used to kill it (Python puts SIGINT back to its
    default action for that); a Ctrl-C after the command has returned exits 130. stdout and
    stderr are flushed first, so nothing the command wrote is lost.
    """
    if argv is None:
        atexit.register(_end_process)  # registered first: runs after every library's handler
    status = _main(argv)
    if argv is None:
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        except KeyboardInterrupt:
            status = 130
        finally:
            signal.signal(signal.SIGINT, _exit_interrupted)
            _STATUS.append(status)
    return status


#: The program's exit status, once :func:`main` has it (for :func:`_end_process`).
_STATUS: list[int] = []


def _exit_interrupted(signum: int, frame: object) -> None:
    os._exit(128 + signum)  # everything was written and flushed; only the shutdown is left


def _end_process() -> None:
    if not _STATUS:  # main did not return (a usage error, --help): the usual shutdown
        return
    with contextlib.suppress(OSError, ValueError):
        sys.stdout.flush()
        sys.stderr.flush()
    os._exit(_STATUS[-1])


def _main(argv: Sequence[str] | None) -> int:
    try:
        parser = build_parser()  # imports every subcommand (numpy, scipy, OpenCV): seconds
    except KeyboardInterrupt:
        print("softwrist: interrupted while starting", file=sys.stderr)
        return 130
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # for the sidecars (cli.record)
    name = f"softwrist {args.command}"
    try:
        check_extras(args)  # every extra the command line asks for, before any work starts
        with warnings.catch_warnings():
            warnings.showwarning = _warning_printer(name, warnings.showwarning)
            return int(args.func(args))
    except ConfigError as exc:
        print(f"{name}: error: {_one_line(str(exc))}", file=sys.stderr)
        return 2
    except SoftWristError as exc:
        print(f"{name}: error: {_one_line(str(exc))}", file=sys.stderr)
        return 1
    except BrokenPipeError:  # the reader of stdout went away (e.g. `| head`)
        sys.stdout = open(os.devnull, "w")
        return 0
    except KeyboardInterrupt:
        print(f"{name}: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:  # the file system failed under a running command (disk full ...)
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"{name}: error: {where}{exc.strerror or _one_line(str(exc))}", file=sys.stderr)
        return 1
    except MemoryError:
        print(f"{name}: error: out of memory", file=sys.stderr)
        return 1
    except Exception as exc:  # a bug: still one line, with what to report
        print(f"{name}: internal error: {type(exc).__name__}: {_one_line(str(exc))[:300]} "
              "(please report it with the command line)", file=sys.stderr)  # fmt: skip
        return 1


if __name__ == "__main__":
    sys.exit(main())
