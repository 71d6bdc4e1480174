"""File-system steps the export shares: a cross-process lock, atomic writes, no symlinks.

* :func:`exclusive_lock` serialises processes that fill one cache entry (``fcntl.flock`` on
  POSIX; on Windows ``msvcrt.locking`` of the lock file's first byte, retried until granted).
  The lock file is never deleted: removing it would let a late process lock a new file while
  another still holds the old one.
* :func:`write_text_atomic` and :func:`replace_dir` put a file or a fully written folder in
  place with ``os.replace``, so a reader sees the old or the new content, never a part.
* :func:`refuse_symlinks` raises before anything is written through a symbolic link.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import sys
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path

from softwrist.errors import ConfigError

__all__ = ["cache_root", "exclusive_lock", "refuse_symlinks", "replace_dir", "write_text_atomic"]


def cache_root() -> Path:
    """``$XDG_CACHE_HOME/softwrist`` (default ``~/.cache/softwrist``)."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "softwrist"


@contextlib.contextmanager
def exclusive_lock(path: Path) -> Iterator[None]:
    """Hold an exclusive lock on the file ``path`` (created if absent) for the ``with`` block.

    Blocks until no other process holds it. The lock is released when the block ends or the
    process dies (the kernel drops it with the file descriptor).
    """
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        _lock(fd)
        try:
            yield
        finally:
            _unlock(fd)
    finally:
        os.close(fd)


if sys.platform == "win32":  # pragma: no cover - exercised on Windows only
    import msvcrt
    import time

    def _lock(fd: int) -> None:
        while True:  # LK_LOCK itself gives up after 10 s; wait as flock does
            try:
                msvcrt.locking(fd, msvcrt.LK_LOCK, 1)
                return
            except OSError:
                time.sleep(0.1)

    def _unlock(fd: int) -> None:
        os.lseek(fd, 0, os.SEEK_SET)
        msvcrt.locking(fd, msvcrt.LK_UNLCK, 1)

else:
    import fcntl

    def _lock(fd: int) -> None:
        fcntl.flock(fd, fcntl.LOCK_EX)

    def _unlock(fd: int) -> None:
        fcntl.flock(fd, fcntl.LOCK_UN)


def refuse_symlinks(root: Path, names: Iterable[str]) -> None:
    """Raise ConfigError if a path of ``names`` below ``root`` (or a folder leading to it),
    or anything inside such a folder, is a symbolic link; ``root`` itself may be one.

    Raises
    ------
    ConfigError
        Naming the first link found.
    """
    for name in names:
        path = root
        for part in Path(name).parts:
            path = path / part
            _refuse_link(path)
        if path.is_dir():
            for top, dirs, files in os.walk(path):
                for entry in (*dirs, *files):
                    _refuse_link(Path(top) / entry)


def _refuse_link(path: Path) -> None:
    if path.is_symlink():
        raise ConfigError(
            f"{path} is a symbolic link: nothing is written through a link "
            "(remove it or choose another --out)"
        )


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in its folder and ``os.replace``
    (a link at ``path`` is replaced, never followed); the temporary file is removed on failure.

    A regular file that already holds exactly ``text`` is left as it is, its modification
    time included, so that a build tool (the generated Makefile, ``firmware/Makefile``)
    rebuilds only what a new export changed."""
    if not path.is_symlink() and path.is_file():
        with contextlib.suppress(OSError, UnicodeDecodeError):
            if path.read_text(encoding="utf-8") == text:
                return
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def replace_dir(new: Path, dest: Path) -> None:
    """Move the complete folder ``new`` to ``dest`` (same file system), replacing a folder
    there: the old one is renamed aside first, then removed, so ``dest`` is never half
    written."""
    if not dest.exists() and not dest.is_symlink():
        try:
            os.replace(new, dest)
            return
        except OSError:  # created meanwhile: fall through and swap
            pass
    old = Path(tempfile.mkdtemp(prefix=f".{dest.name}.", suffix=".stale", dir=dest.parent))
    os.replace(dest, old / "x")
    os.replace(new, dest)
    shutil.rmtree(old, ignore_errors=True)
