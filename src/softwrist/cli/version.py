"""``softwrist --version``: the package version and, from a git checkout, the revision."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import Any

from softwrist.provenance import version_string

__all__ = ["VersionAction"]


class VersionAction(argparse.Action):
    """``--version``: print :func:`version_string` and exit 0 (git runs only when asked)."""

    def __init__(self, option_strings: Sequence[str], dest: str, **kwargs: Any) -> None:
        kwargs.setdefault("help", "print the version (and the git revision) and exit")
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kwargs)

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: str | Sequence[Any] | None,
        option_string: str | None = None,
    ) -> None:
        print(version_string())
        parser.exit(0)
