"""DAQP's source archive: found through pip's configured index without building anything,
verified against the pinned sha256, unpacked atomically under a file lock."""

from __future__ import annotations

import base64
import gzip
import hashlib
import io
import json
import os
import tarfile
import threading
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import pytest
from together import run_together

from softwrist.cli.main import main
from softwrist.errors import ConfigError
from softwrist.export.daqp_source import DAQP_SDIST_SHA256, daqp_csrc, daqp_version
from softwrist.export.errors import ExportError
from softwrist.export.package_index import pip_sources

VERSION = daqp_version()
NAME = f"daqp-{VERSION}.tar.gz"


@pytest.fixture(scope="session")
def sdist(csrc: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The verified archive the shared cache keeps beside its entry (fetched into a cache of
    its own if the shared one lost it)."""
    path = csrc.parent.parent / f"{csrc.parent.name}.tar.gz"
    if not path.is_file():
        own = daqp_csrc(cache=tmp_path_factory.mktemp("daqp-cache")).parent
        path = own.parent / f"{own.name}.tar.gz"
    assert hashlib.sha256(path.read_bytes()).hexdigest() == DAQP_SDIST_SHA256[VERSION]
    return path


class Index:
    """A PEP 691 simple index on loopback serving the archive; counts its downloads."""

    def __init__(self, archive: bytes, listed: str) -> None:
        self.archive, self.listed, self.downloads = archive, listed, 0
        self.auth: set[str | None] = set()
        index = self

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self) -> None:
                index.auth.add(self.headers.get("Authorization"))
                if self.path == "/simple/daqp/":
                    body = json.dumps({
                        "meta": {"api-version": "1.1"}, "name": "daqp",
                        "files": [{"filename": NAME, "url": f"/files/{NAME}",
                                   "hashes": {"sha256": index.listed}}],
                    }).encode()  # fmt: skip
                    ctype = "application/vnd.pypi.simple.v1+json"
                elif self.path == f"/files/{NAME}":
                    index.downloads += 1
                    body, ctype = index.archive, "application/octet-stream"
                else:
                    self.send_error(404)
                    return
                self.send_response(200)
                self.send_header("Content-Type", ctype)
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body)

            def log_message(self, *args: object) -> None:
                pass

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.server.server_port}/simple"
        threading.Thread(target=self.server.serve_forever, daemon=True).start()


def _only_index(monkeypatch: pytest.MonkeyPatch, url: str) -> None:
    """pip configured with the one index ``url``: no config files, no other PIP_ variable."""
    for key in [k for k in os.environ if k.startswith("PIP_")]:
        monkeypatch.delenv(key)
    monkeypatch.setenv("PIP_CONFIG_FILE", os.devnull)
    monkeypatch.setenv("PIP_INDEX_URL", url)


@pytest.fixture
def index(sdist: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Index]:
    idx = Index(sdist.read_bytes(), DAQP_SDIST_SHA256[VERSION])
    _only_index(monkeypatch, idx.url)
    yield idx
    idx.server.shutdown()


def _leftovers(cache: Path) -> list[str]:
    """Names in the cache other than the lock, the archive and the entry."""
    stem = f"daqp-{VERSION}-{DAQP_SDIST_SHA256[VERSION][:16]}"
    keep = {f".daqp-{VERSION}.lock", stem, f"{stem}.tar.gz"}
    return sorted(p.name for p in cache.iterdir() if p.name not in keep)


def test_pip_sources_are_pips_own_configuration(monkeypatch: pytest.MonkeyPatch) -> None:
    _only_index(monkeypatch, "https://a.invalid/simple")
    monkeypatch.setenv("PIP_EXTRA_INDEX_URL", "file:///srv/extra")
    monkeypatch.setenv("PIP_FIND_LINKS", "/srv/wheels")
    src = pip_sources()
    assert src.index == ("https://a.invalid/simple", "file:///srv/extra")
    assert src.find_links == ("/srv/wheels",)
    monkeypatch.setenv("PIP_NO_INDEX", "1")
    assert pip_sources().index == ()


def test_concurrent_fetches_download_once_and_leave_no_temporary_names(
    index: Index, tmp_path: Path
) -> None:
    """Three processes start the fetch on an empty cache at the same moment."""
    cache = tmp_path / "cache"
    code = (
        "from softwrist.export.daqp_source import daqp_csrc\n"
        "print(daqp_csrc(cache=Path(sys.argv[3])))\n"
    )
    runs = run_together(code, [[str(cache)]] * 3, tmp_path)
    assert [r[0] for r in runs] == [0, 0, 0], [r[2] for r in runs]
    paths = {r[1].strip() for r in runs}
    assert len(paths) == 1
    assert (Path(paths.pop()) / "include/api.h").is_file()
    assert index.downloads == 1  # the others waited on the lock and found the entry
    assert _leftovers(cache) == []


def test_a_truncated_entry_is_rebuilt_from_the_cached_archive(
    index: Index, sdist: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    cache = tmp_path / "cache"
    src = daqp_csrc(cache=cache) / "src/daqp.c"
    with tarfile.open(sdist) as tar:
        member = tar.extractfile(f"daqp-{VERSION}/csrc/src/daqp.c")
        assert member is not None
        truth = member.read()
    assert src.read_bytes() == truth
    src.write_bytes(truth[: len(truth) // 2])
    _only_index(monkeypatch, "http://127.0.0.1:9/simple")  # offline: nothing to download
    assert daqp_csrc(cache=cache) == src.parent.parent
    assert src.read_bytes() == truth
    (src.parent / "extra.c").write_text("int x;\n")  # a file the archive does not hold
    daqp_csrc(cache=cache)
    assert not (src.parent / "extra.c").exists()
    assert index.downloads == 1
    assert _leftovers(cache) == []


def test_a_corrupted_archive_is_refused(sdist: Path, tmp_path: Path) -> None:
    bad = tmp_path / NAME
    data = bytearray(sdist.read_bytes())
    data[len(data) // 2] ^= 0xFF
    bad.write_bytes(bytes(data))
    digest = hashlib.sha256(bytes(data)).hexdigest()
    with pytest.raises(ConfigError) as err:
        daqp_csrc(bad, cache=tmp_path / "cache")
    assert digest in str(err.value) and DAQP_SDIST_SHA256[VERSION] in str(err.value)
    assert not (tmp_path / "cache").exists()


def test_an_index_serving_another_file_is_refused(
    index: Index, sdist: Path, tmp_path: Path
) -> None:
    index.archive = sdist.read_bytes()[:-10]  # listed with the right hash, served truncated
    with pytest.raises(ExportError, match="not the pinned") as err:
        daqp_csrc(cache=tmp_path / "cache")
    assert "--daqp-sdist" in str(err.value) and len(str(err.value).splitlines()) == 1
    index.listed = "0" * 64  # listed with another hash: not even downloaded
    index.downloads = 0
    with pytest.raises(ExportError, match="listed with sha256 0000"):
        daqp_csrc(cache=tmp_path / "cache")
    assert index.downloads == 0
    assert not any((tmp_path / "cache").glob("daqp-*"))
    assert _leftovers(tmp_path / "cache") == []


def test_offline_with_an_empty_cache_is_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    _only_index(monkeypatch, "http://127.0.0.1:9/simple")
    with pytest.raises(ExportError, match=f"pass --daqp-sdist {NAME}") as err:
        daqp_csrc(cache=tmp_path / "cache")
    assert len(str(err.value).splitlines()) == 1


def _patched(sdist: Path, out: Path) -> Path:
    """The archive with one line added to api.c (another valid archive, another hash)."""
    buf = io.BytesIO()
    with tarfile.open(sdist) as src, tarfile.open(fileobj=buf, mode="w") as dst:
        for m in src.getmembers():
            f = src.extractfile(m) if m.isfile() else None
            data = f.read() if f else b""
            if m.name.endswith("csrc/src/api.c"):
                data += b"/* patched */\n"
                m.size = len(data)
            dst.addfile(m, io.BytesIO(data) if f else None)
    out.write_bytes(gzip.compress(buf.getvalue()))
    return out


def test_a_patched_archive_needs_its_hash_and_gets_an_entry_of_its_own(
    sdist: Path, tmp_path: Path
) -> None:
    patched = _patched(sdist, tmp_path / NAME)
    digest = hashlib.sha256(patched.read_bytes()).hexdigest()
    cache = tmp_path / "cache"
    with pytest.raises(ConfigError, match=f"--daqp-sha256 {digest}"):
        daqp_csrc(patched, cache=cache)
    mine = daqp_csrc(patched, cache=cache, sha256=digest)
    assert (mine / "src/api.c").read_bytes().endswith(b"/* patched */\n")
    pinned = daqp_csrc(sdist, cache=cache)
    assert pinned != mine
    assert not (pinned / "src/api.c").read_bytes().endswith(b"/* patched */\n")


def test_a_missing_sdist_exits_2_even_with_a_warm_cache(
    csrc: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert (csrc / "include/api.h").is_file()  # the default cache is warm
    out = tmp_path / "x"
    missing = tmp_path / "missing.tar.gz"
    assert main(["export", "--out", str(out), "--daqp-sdist", str(missing)]) == 2
    err = capsys.readouterr().err.strip()
    assert f"--daqp-sdist {missing} does not exist" in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_a_failed_unpack_and_a_killed_holder_leave_no_temporary_names(
    sdist: Path, tmp_path: Path
) -> None:
    cache = tmp_path / "cache"
    junk = tmp_path / NAME
    junk.write_bytes(b"not a gzip archive")
    digest = hashlib.sha256(junk.read_bytes()).hexdigest()
    with pytest.raises(ExportError, match="cannot read DAQP's source archive"):
        daqp_csrc(junk, cache=cache, sha256=digest)
    assert [p.name for p in cache.iterdir() if p.name.startswith(".")] == [f".daqp-{VERSION}.lock"]
    stem = f"daqp-{VERSION}-{DAQP_SDIST_SHA256[VERSION][:16]}"
    (cache / f".{stem}.abc.part/csrc").mkdir(parents=True)  # a killed process's folder
    (cache / f".{stem}.tar.gz.abc.part").write_bytes(b"half")
    daqp_csrc(sdist, cache=cache)
    assert [p.name for p in cache.iterdir() if p.name.startswith(".")] == [f".daqp-{VERSION}.lock"]


def test_credentials_in_the_index_url_are_sent_and_never_printed(
    index: Index, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    _only_index(monkeypatch, index.url.replace("http://", "http://me:s3cret@"))
    daqp_csrc(cache=tmp_path / "cache")
    assert index.auth == {"Basic " + base64.b64encode(b"me:s3cret").decode()}
    _only_index(monkeypatch, "http://me:s3cret@127.0.0.1:9/simple")
    with pytest.raises(ExportError) as err:
        daqp_csrc(cache=tmp_path / "other")
    assert "s3cret" not in str(err.value) and "***@127.0.0.1:9" in str(err.value)
