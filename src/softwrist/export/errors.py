"""The export's runtime error (a missing compiler, a file that does not compile: exit
status 1 on the CLI)."""

from __future__ import annotations

from softwrist.errors import SoftWristError

__all__ = ["ExportError"]


class ExportError(SoftWristError):
    """The library could not be generated, fetched, compiled or loaded."""
