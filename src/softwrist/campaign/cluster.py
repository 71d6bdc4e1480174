"""Which Dask scheduler a campaign may talk to, and with what security, checked before connecting.

A Dask scheduler and its workers can run code on the client: task results, errors and many
messages reach it as pickles, which run code when they are read. So a campaign talks only to a
cluster its user trusts:

* a local cluster (no ``--scheduler``) listens on 127.0.0.1 only;
* ``tls://HOST:PORT`` encrypts and authenticates both ends with
  :class:`distributed.security.Security` (a CA, and this client's certificate and key, from the
  options or from the Dask config ``distributed.comm.tls.ca-file``, ``.client.cert``,
  ``.client.key``); only a scheduler and workers with certificates of that CA are talked to;
* ``tcp://HOST:PORT`` (plain text) is allowed on loopback (``127.0.0.0/8``, ``::1``,
  ``localhost``); anywhere else it needs ``insecure`` (the user's word that the network and
  everyone on it are trusted).

Nothing here resolves a name or opens a connection.
"""

from __future__ import annotations

import ipaddress
from dataclasses import dataclass
from pathlib import Path

from distributed.comm.addressing import parse_address, parse_host_port
from distributed.security import Security

from softwrist.errors import ConfigError

__all__ = ["DEFAULT_PORT", "SCHEMES", "TLSFiles", "is_loopback", "scheduler_security"]

#: Schemes of a ``--scheduler`` address.
SCHEMES = ("tcp", "tls")
#: Dask's scheduler port, when an address gives none.
DEFAULT_PORT = 8786


@dataclass(frozen=True)
class TLSFiles:
    """PEM files of a TLS connection; None: from the Dask config.

    Attributes
    ----------
    ca_file : Path or None
        The certificate authority the scheduler's and workers' certificates must be signed by.
    cert : Path or None
        This client's certificate (it may hold the key too).
    key : Path or None
        This client's private key.
    """

    ca_file: Path | None = None
    cert: Path | None = None
    key: Path | None = None

    @property
    def given(self) -> bool:
        """True if any file was given."""
        return any(f is not None for f in (self.ca_file, self.cert, self.key))


def is_loopback(host: str) -> bool:
    """True if ``host`` is this machine by its literal form (``localhost``, an address of
    127.0.0.0/8 or ``::1``); a name is never resolved, so any other name is not loopback."""
    if host.lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def _tls(address: str, files: TLSFiles) -> Security:
    given = {"tls_ca_file": files.ca_file, "tls_client_cert": files.cert,
             "tls_client_key": files.key}  # fmt: skip
    for option, path in zip(("--tls-ca-file", "--tls-cert", "--tls-key"), given.values(),
                            strict=True):  # fmt: skip
        if path is not None and not Path(path).is_file():
            raise ConfigError(f"{option} {path}: not a file")
    sec = Security(require_encryption=True,
                   **{k: str(v) for k, v in given.items() if v is not None})  # fmt: skip
    if not getattr(sec, "tls_ca_file", None) or not getattr(sec, "tls_client_cert", None):
        raise ConfigError(
            f"--scheduler {address}: TLS needs --tls-ca-file and --tls-cert (and --tls-key "
            "unless the certificate holds the key), or distributed.comm.tls.ca-file and "
            ".client.cert in the Dask config"
        )
    try:
        sec.get_connection_args("client")  # loads the CA, the certificate and the key
    except (OSError, ValueError) as exc:
        reason = " ".join(str(exc).split())
        raise ConfigError(f"--scheduler {address}: cannot load the TLS files: {reason}") from None
    return sec


def scheduler_security(address: str, files: TLSFiles, insecure: bool = False) -> Security | None:
    """The security of a connection to ``address`` (module docstring); None: plain TCP.

    Raises
    ------
    ConfigError
        A malformed address or scheme, TLS files with a ``tcp://`` address, a ``tls://``
        address without its files, or a plain ``tcp://`` address off this machine without
        ``insecure``.
    """
    scheme, loc = parse_address(address, strict=False)
    if scheme not in SCHEMES:
        raise ConfigError(f"--scheduler {address}: unknown scheme {scheme!r}; allowed: "
                          "tcp://HOST:PORT, tls://HOST:PORT")  # fmt: skip
    try:
        host, _ = parse_host_port(loc, DEFAULT_PORT)
    except ValueError as exc:
        raise ConfigError(f"--scheduler {address}: {exc}; expected {scheme}://HOST:PORT") from None
    if not host:
        raise ConfigError(f"--scheduler {address}: no host; expected {scheme}://HOST:PORT")
    if scheme == "tls":
        return _tls(address, files)
    if files.given:
        raise ConfigError(f"--scheduler {address}: --tls-* files need a tls:// address")
    if not is_loopback(str(host)) and not insecure:
        raise ConfigError(f"--scheduler {address} is plain TCP off this machine: anyone on the "
                          "way can read the runs, and the scheduler and its workers can run code "
                          "here; use tls:// with --tls-ca-file, --tls-cert and --tls-key, or add "
                          "--insecure if you trust the network and the cluster")  # fmt: skip
    return None
