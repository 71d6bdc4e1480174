"""DAQP's C sources, from its source archive, verified against a pinned sha256 and cached.

The version is the installed Python ``daqp``'s, so the exported solver is the one the Python
controller uses; :data:`DAQP_SDIST_SHA256` pins the sha256 of that version's
``daqp-<version>.tar.gz``. The archive is read from a given file (``--daqp-sdist``) or
downloaded as a file from the indexes pip is configured with
(:mod:`~softwrist.export.package_index`: nothing is built, not DAQP nor its build
requirements). Either way its hash must be the pinned one (or the one the caller passes for
a patched DAQP, ``--daqp-sha256``).

Cache layout (``$XDG_CACHE_HOME/softwrist``, default ``~/.cache/softwrist``), keyed by the
archive's hash so a patched DAQP never stands in for the pinned one:

* ``daqp-<version>-<sha16>.tar.gz``: the verified archive (a rebuild needs no network);
* ``daqp-<version>-<sha16>/``: its ``csrc`` tree and ``LICENSE`` with ``MANIFEST.json`` (the
  size and sha256 of every file); an entry whose files differ from it (truncated, edited,
  missing) is rebuilt from the archive;
* ``.daqp-<version>.lock``: processes fill an entry one at a time under this file lock
  (:func:`~softwrist.export.safe_files.exclusive_lock`); the archive and the folder are
  written under temporary names and moved in place with ``os.replace``, so a reader sees a
  complete entry or none, and the temporary names of a killed process are removed by the
  next lock holder.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.metadata
import json
import os
import re
import shutil
import tarfile
import tempfile
from pathlib import Path

from softwrist.errors import ConfigError
from softwrist.export.errors import ExportError
from softwrist.export.package_index import fetch_file, pip_sources, sha256_file
from softwrist.export.safe_files import exclusive_lock, replace_dir

__all__ = [
    "DAQP_SDIST_SHA256",
    "cache_root",
    "check_daqp_sdist",
    "daqp_csrc",
    "daqp_version",
    "expected_sha256",
]

#: sha256 of DAQP's source archive ``daqp-<version>.tar.gz``, by version (the version of the
#: ``daqp`` wheel in requirements/*.txt).
DAQP_SDIST_SHA256 = {
    "0.11.0": "2f27baf18d2acca14186498e651b34e0bed455627e777d3fd8ba655e7e40f920",
}
_MANIFEST = "MANIFEST.json"
_HEX64 = re.compile(r"[0-9a-f]{64}")


def daqp_version() -> str:
    """Version of the installed Python ``daqp``."""
    return importlib.metadata.version("daqp")


def cache_root() -> Path:
    """``$XDG_CACHE_HOME/softwrist`` (default ``~/.cache/softwrist``)."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "softwrist"


def expected_sha256(sha256: str | None = None) -> str:
    """The sha256 DAQP's archive must have: ``sha256`` if given (a patched DAQP), else the
    pinned one of the installed version.

    Raises
    ------
    ConfigError
        For a malformed ``sha256`` or a version with no pin.
    """
    ver = daqp_version()
    if sha256 is not None:
        if not _HEX64.fullmatch(sha256.lower()):
            raise ConfigError(f"--daqp-sha256 {sha256!r}: expected 64 hexadecimal digits")
        return sha256.lower()
    if ver not in DAQP_SDIST_SHA256:
        pinned = ", ".join(DAQP_SDIST_SHA256)
        raise ConfigError(
            f"no pinned sha256 for DAQP {ver}'s source archive (softwrist pins {pinned}); "
            f"give daqp-{ver}.tar.gz's with --daqp-sha256"
        )
    return DAQP_SDIST_SHA256[ver]


def check_daqp_sdist(sdist: str | Path, sha256: str | None = None) -> Path:
    """The archive ``sdist`` if it is a readable file with the expected sha256.

    Raises
    ------
    ConfigError
        A missing or unreadable file, or another hash (both hashes named).
    """
    path, want = Path(sdist), expected_sha256(sha256)
    if not path.is_file():
        what = "is not a file" if path.exists() else "does not exist"
        raise ConfigError(f"--daqp-sdist {path} {what}")
    try:
        got = sha256_file(path)
    except OSError as exc:
        raise ConfigError(f"--daqp-sdist {path}: cannot read it: {exc.strerror}") from None
    if got != want:
        pin = "given" if sha256 else f"pinned DAQP {daqp_version()}"
        raise ConfigError(
            f"--daqp-sdist {path} has sha256 {got}, not the {pin} one {want} "
            f"(pass --daqp-sha256 {got} to use this archive anyway)"
        )
    return path


def daqp_csrc(
    sdist: str | Path | None = None, cache: Path | None = None, sha256: str | None = None
) -> Path:
    """DAQP's ``csrc`` directory, unpacked into the cache on first use (module docstring).

    Parameters
    ----------
    sdist : path or None
        A ``daqp-<version>.tar.gz`` to use instead of downloading it (checked even when the
        cache already holds the entry).
    cache : Path or None
        Cache folder (default :func:`cache_root`).
    sha256 : str or None
        The archive's sha256 instead of the pinned one (a patched DAQP).

    Raises
    ------
    ConfigError
        A given archive that is missing or has another hash; no pin for the installed DAQP.
    ExportError
        When the archive can be neither downloaded nor read (one line, with the cause).
    """
    given = check_daqp_sdist(sdist, sha256) if sdist is not None else None
    want, ver = expected_sha256(sha256), daqp_version()
    root = cache or cache_root()
    stem = f"daqp-{ver}-{want[:16]}"
    dest = root / stem
    if _intact(dest, want):
        return dest / "csrc"
    root.mkdir(parents=True, exist_ok=True)
    with exclusive_lock(root / f".daqp-{ver}.lock"):
        if _intact(dest, want):  # filled meanwhile by another process
            return dest / "csrc"
        for stale in root.glob(f".{stem}*"):  # a killed holder's temporary names
            if stale.is_dir():
                shutil.rmtree(stale, ignore_errors=True)
            else:
                stale.unlink(missing_ok=True)
        archive = root / f"{stem}.tar.gz"
        if given is not None or not (archive.is_file() and sha256_file(archive) == want):
            _store_archive(given, ver, want, archive)
        _unpack(archive, dest, want)
    return dest / "csrc"


def _store_archive(given: Path | None, ver: str, want: str, archive: Path) -> None:
    """Copy ``given`` (verified) or download the archive to ``archive``, atomically."""
    fd, name = tempfile.mkstemp(prefix=f".{archive.name}.", suffix=".part", dir=archive.parent)
    os.close(fd)
    tmp = Path(name)
    tmp.chmod(0o644)
    try:
        if given is not None:
            shutil.copyfile(given, tmp)
            if sha256_file(tmp) != want:
                raise ConfigError(f"--daqp-sdist {given} changed while it was copied")
        else:
            try:
                fetch_file(pip_sources(), "daqp", f"daqp-{ver}.tar.gz", want, tmp)
            except ExportError as exc:
                raise ExportError(
                    f"cannot fetch DAQP {ver}'s C sources: {exc}; pass --daqp-sdist "
                    f"daqp-{ver}.tar.gz"
                ) from None
        os.replace(tmp, archive)
    finally:
        tmp.unlink(missing_ok=True)


def _file_sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _intact(entry: Path, want: str) -> bool:
    """The entry's files are exactly those of its manifest, with their sizes and hashes."""
    try:
        doc = json.loads((entry / _MANIFEST).read_text())
        files: dict[str, list[int | str]] = doc["files"]
        if doc["archive_sha256"] != want or "csrc/include/api.h" not in files:
            return False
        present = {
            p.relative_to(entry).as_posix()
            for p in entry.rglob("*")
            if not p.is_dir() or p.is_symlink()
        }
        if present != {*files, _MANIFEST}:
            return False
        for rel, (size, digest) in files.items():
            p = entry / rel
            if p.is_symlink() or p.stat().st_size != size or _file_sha(p) != digest:
                return False
    except (OSError, ValueError, KeyError, TypeError):
        return False
    return True


def _unpack(archive: Path, dest: Path, want: str) -> None:
    """Extract ``*/csrc/**`` and ``*/LICENSE`` of the archive into ``dest`` with a manifest
    (in a temporary folder beside it, moved in place when complete)."""
    tmp = Path(tempfile.mkdtemp(prefix=f".{dest.name}.", suffix=".part", dir=dest.parent))
    try:
        try:
            with tarfile.open(archive, "r:gz") as tar:
                members = []
                for m in tar.getmembers():
                    parts = Path(m.name).parts
                    if len(parts) >= 2 and (parts[1] == "csrc" or parts[1:] == ("LICENSE",)):
                        if not (m.isfile() or m.isdir()) or ".." in parts:
                            continue
                        m.name = str(Path(*parts[1:]))
                        members.append(m)
                tar.extractall(tmp, members=members, filter="data")
        except (OSError, tarfile.TarError) as exc:
            raise ExportError(f"cannot read DAQP's source archive {archive}: {exc}") from None
        if not (tmp / "csrc/include/api.h").is_file():
            raise ExportError(f"{archive} has no csrc/include/api.h: not DAQP's source archive")
        files = {
            p.relative_to(tmp).as_posix(): [p.stat().st_size, _file_sha(p)]
            for p in sorted(tmp.rglob("*"))
            if p.is_file()
        }
        doc = {"archive_sha256": want, "files": files}
        (tmp / _MANIFEST).write_text(json.dumps(doc, indent=1) + "\n")
        tmp.chmod(0o755)
        replace_dir(tmp, dest)
    finally:
        with contextlib.suppress(OSError):
            shutil.rmtree(tmp)
