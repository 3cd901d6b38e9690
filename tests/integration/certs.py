"""Test certificates made at test time with the ``openssl`` command line: one CA and one certificate per
identity (its common name is the identity: a vehicle id or ``router``), valid for the loopback addresses
the tests use, for both server and client authentication (mutual TLS)."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

LOOPBACK_SAN = "DNS:localhost,IP:127.0.0.1,IP:127.0.0.2,IP:127.0.0.3,IP:127.0.0.4,IP:127.0.0.5"


def _openssl(*args: str) -> None:
    subprocess.run(["openssl", *args], check=True, capture_output=True, timeout=30)


def make_certs(where: Path, names: list[str]) -> dict[str, tuple[Path, Path]]:
    """``{"ca": (ca.pem, ca.key), name: (name.pem, name.key), ...}`` under ``where``."""
    if shutil.which("openssl") is None:
        pytest.skip("the openssl command line is needed to make the test certificates")
    where.mkdir(parents=True, exist_ok=True)
    ca, ca_key = where / "ca.pem", where / "ca.key"
    ec = ("-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes")
    _openssl("req", "-x509", *ec, "-keyout", str(ca_key), "-out", str(ca), "-days", "2",
             "-subj", "/CN=coopsim-test-ca")  # fmt: skip
    out = {"ca": (ca, ca_key)}
    for name in names:
        pem, key, csr, ext = (where / f"{name}.{s}" for s in ("pem", "key", "csr", "ext"))
        ext.write_text(f"subjectAltName={LOOPBACK_SAN}\nextendedKeyUsage=serverAuth,clientAuth\n")
        _openssl("req", *ec, "-keyout", str(key), "-out", str(csr), "-subj", f"/CN={name}")
        _openssl("x509", "-req", "-in", str(csr), "-CA", str(ca), "-CAkey", str(ca_key), "-CAcreateserial",
                 "-out", str(pem), "-days", "2", "-extfile", str(ext))  # fmt: skip
        out[name] = (pem, key)
    return out
