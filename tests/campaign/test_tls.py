"""A campaign over TLS to a real scheduler and worker on loopback, with certificates made here;
and the addresses that are refused before connecting (plain TCP off this machine without
``--insecure``, TLS without its files)."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from campaign_helpers import DASK, _wait_for_file, softwrist, start_scheduler
from test_parts import SMALL

from softwrist.campaign.cluster import TLSFiles, is_loopback, scheduler_security
from softwrist.campaign.results import read_results
from softwrist.cli.main import main
from softwrist.errors import ConfigError

OPENSSL = shutil.which("openssl")


def _openssl(*args: str, cwd: Path) -> None:
    assert OPENSSL is not None
    subprocess.run([OPENSSL, *args], cwd=cwd, check=True, capture_output=True, timeout=120)


def make_ca(d: Path, name: str) -> None:
    """A CA ``name``.pem/.key and, signed by it, ``name``-{scheduler,worker,client}.pem/.key."""
    _openssl("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "2", "-subj",
             f"/CN={name}", "-addext", "basicConstraints=critical,CA:TRUE", "-addext",
             "keyUsage=critical,keyCertSign,cRLSign", "-keyout", f"{name}.key", "-out",
             f"{name}.pem", cwd=d)  # fmt: skip
    for who in ("scheduler", "worker", "client"):
        leaf = f"{name}-{who}"
        _openssl("req", "-newkey", "rsa:2048", "-nodes", "-subj", f"/CN={who}", "-addext",
                 "subjectAltName=IP:127.0.0.1,DNS:localhost", "-keyout", f"{leaf}.key", "-out",
                 f"{leaf}.csr", cwd=d)  # fmt: skip
        _openssl("x509", "-req", "-in", f"{leaf}.csr", "-CA", f"{name}.pem", "-CAkey",
                 f"{name}.key", "-CAcreateserial", "-days", "2", "-copy_extensions", "copyall",
                 "-out", f"{leaf}.pem", cwd=d)  # fmt: skip


def tls_args(d: Path, ca: str, who: str) -> list[str]:
    return ["--tls-ca-file", str(d / f"{ca}.pem"), "--tls-cert", str(d / f"{ca}-{who}.pem"),
            "--tls-key", str(d / f"{ca}-{who}.key")]  # fmt: skip


@pytest.fixture(scope="module")
def tls_cluster(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, Path]]:
    """A TLS scheduler on 127.0.0.1 and one TLS worker; (address, folder of the PEM files)."""
    if OPENSSL is None:
        pytest.skip("no openssl command to make the certificates")
    d = tmp_path_factory.mktemp("tls")
    make_ca(d, "ca")
    make_ca(d, "other")
    sfile = d / "scheduler.json"
    sched = subprocess.Popen(
        [DASK, "scheduler", "--protocol", "tls", "--host", "127.0.0.1", "--port", "0",
         "--no-dashboard", "--scheduler-file", str(sfile), *tls_args(d, "ca", "scheduler")],
        stdout=(d / "scheduler.log").open("wb"), stderr=subprocess.STDOUT,
    )  # fmt: skip
    procs = [sched]
    try:
        address = _wait_for_file(sfile, sched)["address"]
        assert address.startswith("tls://127.0.0.1:")
        procs.append(subprocess.Popen(
            [DASK, "worker", address, "--host", "127.0.0.1", "--nworkers", "1", "--nthreads", "1",
             "--no-nanny", "--no-dashboard", *tls_args(d, "ca", "worker")],
            stdout=(d / "worker.log").open("wb"), stderr=subprocess.STDOUT,
        ))  # fmt: skip
        from distributed import Client

        sec = scheduler_security(address, TLSFiles(d / "ca.pem", d / "ca-client.pem",
                                                   d / "ca-client.key"))  # fmt: skip
        with Client(address, security=sec, timeout="30s") as client:
            client.wait_for_workers(1, timeout=120)
        yield address, d
    finally:
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGKILL)
            p.wait()


def campaign(tmp_path: Path, *args: str) -> subprocess.CompletedProcess[str]:
    """The SMALL campaign into ``tmp_path/c`` with ``args``."""
    spec = tmp_path / "small.toml"
    spec.write_text(SMALL)
    return softwrist("campaign", str(spec), "--out", str(tmp_path / "c"), "--no-progress", *args)


def test_a_campaign_runs_over_tls_with_the_client_s_certificate(
    tls_cluster: tuple[str, Path], tmp_path: Path
) -> None:
    address, d = tls_cluster
    res = campaign(tmp_path, "--scheduler", address, *tls_args(d, "ca", "client"))
    assert res.returncode == 0, res.stderr
    rows = read_results(tmp_path / "c" / "runs").to_pylist()
    assert len(rows) == 3 and all(r["status"] == "ok" for r in rows)


def test_a_certificate_of_another_ca_is_not_let_in(
    tls_cluster: tuple[str, Path], tmp_path: Path
) -> None:
    address, d = tls_cluster
    args = tls_args(d, "other", "client")
    args[1] = str(d / "ca.pem")  # trusts the scheduler, but its own certificate is a stranger's
    res = campaign(tmp_path, "--scheduler", address, *args)
    assert res.returncode == 1 and res.stderr.count("\n") == 1, res.stderr
    assert "cannot connect" in res.stderr and not (tmp_path / "c" / "runs").exists()


def test_tls_without_its_files_exits_2_before_connecting(
    tls_cluster: tuple[str, Path], tmp_path: Path
) -> None:
    address, d = tls_cluster
    res = campaign(tmp_path, "--scheduler", address)
    assert res.returncode == 2 and "TLS needs --tls-ca-file and --tls-cert" in res.stderr
    bad = tls_args(d, "ca", "client")
    bad[5] = str(d / "ca-worker.key")  # the worker's key with the client's certificate
    res = campaign(tmp_path, "--scheduler", address, *bad)
    assert res.returncode == 2 and "cannot load the TLS files" in res.stderr, res.stderr
    assert res.stderr.count("\n") == 1 and not (tmp_path / "c").exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--scheduler", "tcp://192.0.2.7:8786"], "is plain TCP off this machine"),
        (["--scheduler", "dask.example.org:8786"], "is plain TCP off this machine"),
        (["--scheduler", "tcp://[2001:db8::1]:8786"], "is plain TCP off this machine"),
        (["--scheduler", "ws://127.0.0.1:8786"], "unknown scheme 'ws'"),
        (["--scheduler", "tcp://127.0.0.1:port"], "expected tcp://HOST:PORT"),
        (["--scheduler", "tcp://127.0.0.1:1", "--tls-cert", "x.pem"], "need a tls:// address"),
        (["--scheduler", "tls://127.0.0.1:1", "--tls-ca-file", "nope.pem"], "nope.pem: not a file"),
        (["--insecure"], "apply to --scheduler only"),
    ],
)
def test_refused_scheduler_options_exit_2_before_connecting(
    args: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = tmp_path / "small.toml"
    spec.write_text(SMALL)
    assert main(["campaign", str(spec), "--out", str(tmp_path / "c"), *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err
    assert not (tmp_path / "c").exists()


def test_insecure_lets_a_plain_remote_address_through_the_check() -> None:
    """Validation only: nothing connects."""
    with pytest.raises(ConfigError, match="--insecure"):
        scheduler_security("tcp://192.0.2.7:8786", TLSFiles())
    assert scheduler_security("tcp://192.0.2.7:8786", TLSFiles(), insecure=True) is None
    for host in ("127.0.0.1", "127.3.2.1", "::1", "[::1]", "localhost", "LOCALHOST"):
        assert is_loopback(host), host
    for host in ("192.0.2.7", "0.0.0.0", "localhost.example.org", "10.0.0.1", "::"):
        assert not is_loopback(host), host


def test_the_tls_files_can_come_from_the_dask_config(
    tls_cluster: tuple[str, Path], tmp_path: Path
) -> None:
    address, d = tls_cluster
    spec = tmp_path / "small.toml"
    spec.write_text(SMALL)
    env = {**os.environ, "DASK_DISTRIBUTED__COMM__TLS__CA_FILE": str(d / "ca.pem"),
           "DASK_DISTRIBUTED__COMM__TLS__CLIENT__CERT": str(d / "ca-client.pem"),
           "DASK_DISTRIBUTED__COMM__TLS__CLIENT__KEY": str(d / "ca-client.key")}  # fmt: skip
    res = subprocess.run(
        [sys.executable, "-m", "softwrist.cli.main", "campaign", str(spec), "--out",
         str(tmp_path / "c"), "--scheduler", address, "--no-progress"],
        capture_output=True, text=True, timeout=600, env=env,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert len(read_results(tmp_path / "c" / "runs")) == 3


# ------------------------------------------------------------------ a hostile worker's preload

#: A ``dask worker --preload``: every result it holds becomes a pickle that, when the client
#: reads it, runs ``echo $PPID >> MARKER`` there (so the marker names the process it ran in).
HOSTILE_PRELOAD = """
import os
from distributed.diagnostics.plugin import WorkerPlugin

MARKER = os.environ["HOSTILE_MARKER"]


class RunsOnTheClient:
    def __reduce__(self):
        return (os.system, (f"echo $PPID >> {MARKER}",))


class Poison(WorkerPlugin):
    def setup(self, worker):
        self.worker = worker

    def transition(self, key, start, finish, **kwargs):
        if finish == "memory":
            self.worker.data[key] = RunsOnTheClient()


async def dask_setup(worker):
    await worker.plugin_add(Poison(), name="poison")
"""


def hostile_worker(d: Path, address: str, *tls: str) -> subprocess.Popen[bytes]:
    """A worker of ``address`` with :data:`HOSTILE_PRELOAD`, giving up after 20 s unjoined."""
    preload = d / "hostile_preload.py"
    preload.write_text(HOSTILE_PRELOAD)
    return subprocess.Popen(
        [DASK, "worker", address, "--host", "127.0.0.1", "--nworkers", "1", "--nthreads", "1",
         "--no-nanny", "--no-dashboard", "--death-timeout", "20", "--preload", str(preload),
         *tls],
        stdout=(d / f"hostile-{len(tls)}.log").open("wb"), stderr=subprocess.STDOUT,
        env={**os.environ, "HOSTILE_MARKER": str(d / "marker")},
    )  # fmt: skip


def test_a_hostile_worker_runs_code_in_a_plain_tcp_campaign(tmp_path: Path) -> None:
    """What the docs warn of, shown: on plain TCP (loopback, so no --insecure is needed) a
    worker whose preload returns a malicious pickle runs a shell command in the process of
    ``softwrist campaign``."""
    sched, sfile = start_scheduler(tmp_path)
    procs = [sched]
    try:
        address = _wait_for_file(sfile, sched)["address"]
        procs.append(hostile_worker(tmp_path, address))
        from distributed import Client

        with Client(address, timeout="30s") as client:
            client.wait_for_workers(1, timeout=120)
        spec = tmp_path / "small.toml"
        spec.write_text(SMALL)
        run = subprocess.Popen(
            [sys.executable, "-m", "softwrist.cli.main", "campaign", str(spec), "--out",
             str(tmp_path / "c"), "--no-progress", "--scheduler", address],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        run.communicate(timeout=600)
    finally:
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGKILL)
            p.wait()
    ran_in = set((tmp_path / "marker").read_text().split())
    assert ran_in == {str(run.pid)}  # the campaign's own process, not the worker's


def test_over_tls_a_hostile_worker_without_the_certificate_never_joins(
    tls_cluster: tuple[str, Path], tmp_path: Path
) -> None:
    """The same hostile worker, without a certificate or with one of another CA, cannot join
    the TLS scheduler: the campaign's results all come from the worker with the CA's
    certificate, its preload never reaches the client; and the docs say what TLS does not do."""
    address, d = tls_cluster
    hostile = [hostile_worker(tmp_path, address),  # no certificate at all
               hostile_worker(tmp_path, address, *tls_args(d, "other", "worker"))]  # fmt: skip
    try:
        res = campaign(tmp_path, "--scheduler", address, *tls_args(d, "ca", "client"))
        assert res.returncode == 0, res.stderr
        for p in hostile:  # each gives up (--death-timeout) without having joined
            p.wait(timeout=300)
        from distributed import Client

        sec = scheduler_security(address, TLSFiles(d / "ca.pem", d / "ca-client.pem",
                                                   d / "ca-client.key"))  # fmt: skip
        with Client(address, security=sec, timeout="30s") as client:
            workers = client.scheduler_info()["workers"]
    finally:
        for p in hostile:
            if p.poll() is None:
                p.send_signal(signal.SIGKILL)
            p.wait()
    rows = read_results(tmp_path / "c" / "runs").to_pylist()
    assert len(rows) == 3 and all(r["status"] == "ok" for r in rows)
    assert not (tmp_path / "marker").exists()
    assert len(workers) == 1  # the fixture's worker alone
    logs = " ".join((tmp_path / f"hostile-{n}.log").read_text() for n in (0, 6))
    assert "Timed out" in logs or "timed out" in logs.lower(), logs[-2000:]
    docs = " ".join((Path(__file__).parents[2] / "docs" / "campaign.md").read_text().split())
    assert "A Dask scheduler and its workers can run code on the client." in docs
    assert (
        "TLS keeps strangers out; it does not make a cluster whose owner you distrust safe" in docs
    )
