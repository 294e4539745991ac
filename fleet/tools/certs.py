"""`fleet certs DIR`: a CA and one key pair and certificate per node identity, for a secure run.

Each leaf certificate's common name is the identity (`fleet.wire.secure.identities`: the
simulator, the obstacle generator, each vessel, the viewer, the router, the launcher),
its SANs are the identity itself (a compose service of that name), ``localhost``,
``127.0.0.1`` and every ``--host``; extended key usage serverAuth and clientAuth (the
router serves with its certificate, every other node is a client with its own). Keys are
EC P-256, written 0600; nothing is overwritten without ``force``. The CA's private key
(``ca.key``) signs new certificates and belongs on the issuing machine only
(docs/security.md).
"""

from __future__ import annotations

import datetime
import ipaddress
import os
from collections.abc import Sequence
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from fleet.wire import secure

DEFAULT_HOSTS = ("localhost", "127.0.0.1")
VALID_DAYS = 365


class CertsError(ValueError):
    """A directory `fleet certs` will not write: one line, exit 2."""


def _name(common_name: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.ORGANIZATION_NAME, "fleet"), x509.NameAttribute(NameOID.COMMON_NAME, common_name)])


def _san(hosts: Sequence[str]) -> x509.SubjectAlternativeName:
    names: list[x509.GeneralName] = []
    for host in dict.fromkeys(hosts):
        try:
            names.append(x509.IPAddress(ipaddress.ip_address(host)))
        except ValueError:
            names.append(x509.DNSName(host))
    return x509.SubjectAlternativeName(names)


def _write_key(path: Path, key: ec.EllipticCurvePrivateKey) -> None:
    pem = key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption())
    path.unlink(missing_ok=True)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)  # never readable by others, not even for a moment
    with os.fdopen(fd, "wb") as f:
        f.write(pem)


def _write_cert(path: Path, cert: x509.Certificate) -> None:
    path.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    path.chmod(0o644)


def _sign(subject: str, public: ec.EllipticCurvePublicKey, issuer: x509.Name, ca_key: ec.EllipticCurvePrivateKey, days: int, ca: bool, hosts: Sequence[str]) -> x509.Certificate:
    now = datetime.datetime.now(datetime.UTC)
    builder = (
        x509.CertificateBuilder()
        .subject_name(_name(subject))
        .issuer_name(issuer)
        .public_key(public)
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(minutes=5))  # clocks of other machines may lag
        .not_valid_after(now + datetime.timedelta(days=days))
        .add_extension(x509.BasicConstraints(ca=ca, path_length=0 if ca else None), critical=True)
    )
    if ca:
        builder = builder.add_extension(
            x509.KeyUsage(False, False, False, False, False, True, True, False, False), critical=True  # keyCertSign, cRLSign
        )
    else:
        builder = builder.add_extension(
            x509.KeyUsage(True, False, False, False, False, False, False, False, False), critical=True  # digitalSignature
        )
        builder = builder.add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]), critical=False)
        builder = builder.add_extension(_san(hosts), critical=False)
    return builder.sign(ca_key, hashes.SHA256())


def issue(out: Path, names: Sequence[str], hosts: Sequence[str] = (), force: bool = False, days: int = VALID_DAYS) -> list[Path]:
    """Write ``ca.crt``, ``ca.key`` and ``<identity>.crt`` / ``.key`` for each of `names` into `out`; the paths written.

    `CertsError` if any of them exists and not `force` (then nothing is written).
    """
    files = [out / secure.CA_CERT, out / secure.CA_KEY] + [p for n in names for p in secure.cert_paths(out, n)]
    existing = [p for p in files if p.exists()]
    if existing and not force:
        raise CertsError(f"{existing[0]}: expected a directory without certificates, got an existing file (--force replaces them)")
    out.mkdir(parents=True, exist_ok=True)
    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca_name = _name("fleet CA")
    ca = _sign("fleet CA", ca_key.public_key(), ca_name, ca_key, days, ca=True, hosts=())
    _write_key(out / secure.CA_KEY, ca_key)
    _write_cert(out / secure.CA_CERT, ca)
    for name in names:
        key = ec.generate_private_key(ec.SECP256R1())
        cert_path, key_path = secure.cert_paths(out, name)
        _write_key(key_path, key)
        _write_cert(cert_path, _sign(name, key.public_key(), ca_name, ca_key, days, ca=False, hosts=[name, *DEFAULT_HOSTS, *hosts]))
    return files


def issue_for(out: Path, vessels: Sequence[str], hosts: Sequence[str] = (), force: bool = False) -> list[Path]:
    """`issue` for every identity of a fleet of `vessels` (`fleet.wire.secure.identities`)."""
    try:
        names = secure.identities(vessels)
    except secure.SecurityError as exc:
        raise CertsError(str(exc)) from None
    return issue(out, names, hosts, force)
