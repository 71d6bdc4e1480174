"""One file of a package, downloaded from the indexes pip is configured with, never built.

:func:`pip_sources` asks the interpreter's pip what ``pip download`` would search (its config
files, ``PIP_INDEX_URL``, ``PIP_EXTRA_INDEX_URL``, ``PIP_FIND_LINKS``, ``PIP_NO_INDEX``, and
pip's own default index when nothing is set), its certificate bundle and its timeout.
:func:`fetch_file` reads each index's project page through the simple repository API (JSON of
PEP 691, else the HTML of PEP 503), takes the link of the exact file name, skips one whose
listed sha256 is not the expected one, and streams the file to disk while hashing it; the file
is kept only when its sha256 is the expected one. Find-links folders are looked in first.
"""

from __future__ import annotations

import base64
import contextlib
import hashlib
import json
import os
import re
import ssl
import subprocess
import sys
import urllib.error
import urllib.parse
import urllib.request
from dataclasses import dataclass
from html.parser import HTMLParser
from pathlib import Path

from softwrist.export.errors import ExportError

__all__ = ["PipSources", "fetch_file", "pip_sources", "sha256_file"]

#: Larger downloads are refused [bytes] (DAQP's source archive is 86 kB).
MAX_BYTES = 64 * 2**20
_ACCEPT = (
    "application/vnd.pypi.simple.v1+json, application/vnd.pypi.simple.v1+html;q=0.2, "
    "text/html;q=0.01"
)
#: Run in the interpreter's pip: the options ``pip download`` would run with, as JSON.
_PIP_OPTIONS = """
import json
from pip._internal.commands import create_command
o, _ = create_command("download").parse_args([])
print(json.dumps({"index": [] if o.no_index else [o.index_url, *o.extra_index_urls],
                  "find_links": o.find_links, "cert": o.cert, "timeout": o.timeout}))
"""


@dataclass(frozen=True)
class PipSources:
    """Where ``pip download`` looks for a file, and how it connects.

    Attributes
    ----------
    index : tuple of str
        Simple-API base URLs (pip's index URL first, then the extra ones).
    find_links : tuple of str
        Folders or pages of links searched before the indexes.
    cert : str or None
        CA bundle file for HTTPS (None: the system's).
    timeout : float
        Socket timeout [s].
    """

    index: tuple[str, ...]
    find_links: tuple[str, ...] = ()
    cert: str | None = None
    timeout: float = 15.0


def pip_sources() -> PipSources:
    """The sources ``pip download`` of this interpreter would use (module docstring).

    Raises
    ------
    ExportError
        When pip is missing or its configuration cannot be read (one line, with the cause).
    """
    run = subprocess.run(
        [sys.executable, "-c", _PIP_OPTIONS], capture_output=True, text=True, check=False
    )
    try:
        doc = json.loads(run.stdout)
        return PipSources(
            tuple(doc["index"]), tuple(doc["find_links"]), doc["cert"], float(doc["timeout"])
        )
    except (ValueError, KeyError, TypeError):
        why = (run.stderr.strip().splitlines() or ["no output"])[-1]
        raise ExportError(f"cannot read pip's index configuration: {why}") from None


def sha256_file(path: Path) -> str:
    """Hex SHA-256 of the file ``path``."""
    h = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 16), b""):
            h.update(block)
    return h.hexdigest()


def redact(url: str) -> str:
    """``url`` without its credentials (for messages)."""
    p = urllib.parse.urlsplit(url)
    if "@" not in p.netloc:
        return url
    return urllib.parse.urlunsplit(p._replace(netloc="***@" + p.netloc.rpartition("@")[2]))


class _Links(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.hrefs: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        href = dict(attrs).get("href")
        if tag == "a" and href:
            self.hrefs.append(href)


def _opener(src: PipSources, url: str) -> tuple[urllib.request.Request, ssl.SSLContext | None]:
    """A request for ``url`` (credentials in the URL as a Basic header) and its TLS context."""
    p = urllib.parse.urlsplit(url)
    clean = urllib.parse.urlunsplit(p._replace(netloc=p.netloc.rpartition("@")[2], fragment=""))
    req = urllib.request.Request(clean, headers={"Accept": _ACCEPT})
    if p.username is not None:
        user = urllib.parse.unquote(p.username)
        pw = urllib.parse.unquote(p.password or "")
        token = base64.b64encode(f"{user}:{pw}".encode()).decode()
        req.add_header("Authorization", f"Basic {token}")
    ctx = ssl.create_default_context(cafile=src.cert) if p.scheme == "https" else None
    return req, ctx


def _local(url: str) -> Path | None:
    """The path of a ``file:`` URL or a plain path; None for a remote URL."""
    p = urllib.parse.urlsplit(url)
    if p.scheme == "file":
        return Path(urllib.request.url2pathname(p.path))
    if len(p.scheme) <= 1:  # a path (with a drive letter on Windows)
        return Path(url)
    return None


def _page_links(src: PipSources, url: str) -> list[tuple[str, str | None]]:
    """(file URL, listed sha256 or None) of every link of the page or folder at ``url``."""
    local = _local(url)
    if local is not None:
        if local.is_dir():
            index = local / "index.html"
            if not index.is_file():
                return [(p.resolve().as_uri(), None) for p in sorted(local.iterdir())]
            local = index
        if not local.is_file():
            return []
        body, ctype, base = local.read_bytes(), "text/html", local.resolve().as_uri()
    else:
        req, ctx = _opener(src, url)
        try:
            with urllib.request.urlopen(req, timeout=src.timeout, context=ctx) as r:
                body, ctype, base = r.read(MAX_BYTES), r.headers.get_content_type(), r.geturl()
        except urllib.error.HTTPError as exc:
            if exc.code == 404:
                return []
            raise
    if ctype == "application/vnd.pypi.simple.v1+json":
        files = json.loads(body).get("files", [])
        listed = [(f["url"], f.get("hashes", {}).get("sha256")) for f in files]
    else:
        parser = _Links()
        parser.feed(body.decode("utf-8", "replace"))
        listed = []
        for href in parser.hrefs:
            m = re.search(r"#sha256=([0-9a-fA-F]{64})", href)
            listed.append((href, m.group(1).lower() if m else None))
    return [(_same_auth(urllib.parse.urljoin(base, h), url), d) for h, d in listed]


def _same_auth(link: str, page: str) -> str:
    """``link`` with the page's credentials if it is on the page's host (as pip sends them)."""
    p, q = urllib.parse.urlsplit(page), urllib.parse.urlsplit(link)
    host = p.netloc.rpartition("@")[2]
    if "@" not in p.netloc or "@" in q.netloc or q.netloc != host:
        return link
    return urllib.parse.urlunsplit(q._replace(netloc=p.netloc))


def _pages(src: PipSources, project: str) -> list[str]:
    """The find-links pages, then each index's project page (PEP 503 normalised name)."""
    name = re.sub(r"[-_.]+", "-", project).lower()
    return [*src.find_links, *(u.rstrip("/") + f"/{name}/" for u in src.index)]


def _file_name(url: str) -> str:
    return urllib.parse.unquote(urllib.parse.urlsplit(url).path.rsplit("/", 1)[-1])


def _download(src: PipSources, url: str, dest: Path) -> str:
    """Stream ``url`` into ``dest``; its sha256."""
    h = hashlib.sha256()
    local = _local(url)
    size = 0
    with contextlib.ExitStack() as stack:
        if local is not None:
            f_in = stack.enter_context(local.open("rb"))
        else:
            req, ctx = _opener(src, url)
            f_in = stack.enter_context(
                urllib.request.urlopen(req, timeout=src.timeout, context=ctx)
            )
        f_out = stack.enter_context(dest.open("wb"))
        for block in iter(lambda: f_in.read(1 << 16), b""):
            size += len(block)
            if size > MAX_BYTES:
                raise ExportError(f"{redact(url)} is larger than {MAX_BYTES} bytes")
            h.update(block)
            f_out.write(block)
    return h.hexdigest()


def fetch_file(src: PipSources, project: str, filename: str, sha256: str, dest: Path) -> None:
    """Download ``filename`` of ``project`` into ``dest`` if its sha256 is ``sha256``.

    Raises
    ------
    ExportError
        When no source has the file with that hash (one line: where pip looked, why).
    """
    why = "no index lists it"
    for page in _pages(src, project):
        try:
            links = [(u, h) for u, h in _page_links(src, page) if _file_name(u) == filename]
        except (OSError, ValueError, urllib.error.URLError) as exc:
            why = f"{redact(page)}: {getattr(exc, 'reason', None) or exc}"
            continue
        for url, listed in links:
            if listed and listed != sha256:
                why = f"{redact(url)} is listed with sha256 {listed}, not the pinned {sha256}"
                continue
            try:
                got = _download(src, url, dest)
            except (OSError, urllib.error.URLError) as exc:
                why = f"{redact(url)}: {getattr(exc, 'reason', None) or exc}"
                continue
            if got == sha256:
                return
            why = f"{redact(url)} has sha256 {got}, not the pinned {sha256}"
    with contextlib.suppress(OSError):
        os.unlink(dest)
    where = ", ".join(redact(u) for u in (*src.find_links, *src.index)) or "no index (--no-index)"
    raise ExportError(f"cannot download {filename} (looked in {where}): {why}")
