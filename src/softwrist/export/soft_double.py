"""Software double-precision helpers referenced by object files (single-precision builds).

On a Cortex-M4F (single-precision FPU only) every double operation becomes a call into the
compiler's runtime: ``__aeabi_dadd``, ``__aeabi_f2d``, ``__muldf3`` … :func:`soft_double_calls`
lists those an object or archive leaves undefined (``nm -u``); :func:`check_no_soft_double`
raises when there is any, naming them.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from collections.abc import Sequence
from pathlib import Path

from softwrist.export.errors import ExportError

__all__ = ["SOFT_DOUBLE", "check_no_soft_double", "soft_double_calls"]

#: The EABI and libgcc names of the software double operations and conversions.
SOFT_DOUBLE = re.compile(
    r"^(__aeabi_(d[a-z0-9]+|[filu]+2d|d2[a-z0-9]+|cdcmp\w*|cdrcmp\w*)"
    r"|__(add|sub|mul|div|neg)df3|__(eq|ne|lt|le|gt|ge|un)df2"
    r"|__extendsfdf2|__truncdfsf2|__fix(uns)?df[sd]i|__float(un)?[sd]idf)$"
)


def soft_double_calls(objects: Sequence[Path], nm: str = "arm-none-eabi-nm") -> list[str]:
    """The soft-double helpers the ``objects`` reference, sorted (empty: none).

    Raises
    ------
    ExportError
        If ``nm`` is not found or fails on a file.
    """
    tool = shutil.which(nm)
    if tool is None:
        raise ExportError(f"{nm} not found (install the arm-none-eabi binutils)")
    found: set[str] = set()
    for obj in objects:
        run = subprocess.run([tool, "-u", str(obj)], capture_output=True, text=True, check=False)
        if run.returncode != 0:
            raise ExportError(f"{nm} -u {obj} failed: {run.stderr.strip()}")
        for line in run.stdout.splitlines():
            parts = line.split()
            if parts and SOFT_DOUBLE.match(parts[-1]):
                found.add(parts[-1])
    return sorted(found)


def check_no_soft_double(objects: Sequence[Path], nm: str = "arm-none-eabi-nm") -> None:
    """Raise :class:`ExportError` if an object references a software double helper."""
    calls = soft_double_calls(objects, nm)
    if calls:
        raise ExportError(f"double-precision arithmetic in a single build: {', '.join(calls)}")
