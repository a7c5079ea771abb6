"""`just certs`: a development CA, the robot's certificate, client certificates and credentials.

    python -m guia_launcher.certs [--dir deploy/secrets] [--robot-name guia-robot.local]
                                  [--robot-ip 192.168.1.20] [--user operator --user screen]

Writes into `--dir` (made 0700; keys and passwords 0600):

    ca.pem ca.key                 the development certificate authority (keep ca.key off the laptop)
    robot.pem robot.key           the robot's TLS server certificate (names and addresses it answers on)
    <user>.pem <user>.key         one TLS client certificate per user (common name = user)
    <user>.credentials            `user:password`, what that client logs in with
    users.txt                     every `user:password`: the robot's Zenoh dictionary file

Idempotent: files that exist are kept (a new user is signed by the existing
CA); `--force` makes everything anew (every client then needs its new files).
Which role a user has is not decided here but by the robot's access-control
list (deploy/zenoh/robot-wifi.json5: `operator` commands, `screen` reads).
"""

from __future__ import annotations

import argparse
import datetime as dt
import ipaddress
import os
import secrets
import sys
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from .manifest import REPO

DEFAULT_DIR = REPO / "deploy" / "secrets"
DEFAULT_USERS = ("operator", "screen")
DEFAULT_ROBOT_NAMES = ("guia-robot.local", "localhost")


class CertsError(ValueError):
    """Bad arguments or unreadable existing files; the message names which."""


def _write(path: Path, data: bytes, *, private: bool) -> None:
    path.write_bytes(data)
    os.chmod(path, 0o600 if private else 0o644)


def _key_pem(key: ec.EllipticCurvePrivateKey) -> bytes:
    return key.private_bytes(
        serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()
    )


def _name(common_name: str) -> x509.Name:
    return x509.Name(
        [
            x509.NameAttribute(NameOID.ORGANIZATION_NAME, "guia development"),
            x509.NameAttribute(NameOID.COMMON_NAME, common_name),
        ]
    )


def _builder(
    subject: str, issuer: x509.Name, public_key: object, days: int
) -> x509.CertificateBuilder:
    now = dt.datetime.now(dt.UTC)
    return (
        x509.CertificateBuilder()
        .subject_name(_name(subject))
        .issuer_name(issuer)
        .public_key(public_key)  # type: ignore[arg-type]
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - dt.timedelta(minutes=5))
        .not_valid_after(now + dt.timedelta(days=days))
    )


def make_ca(common_name: str, days: int) -> tuple[ec.EllipticCurvePrivateKey, x509.Certificate]:
    key = ec.generate_private_key(ec.SECP256R1())
    cert = (
        _builder(common_name, _name(common_name), key.public_key(), days)
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(
            x509.KeyUsage(
                digital_signature=True,
                key_cert_sign=True,
                crl_sign=True,
                content_commitment=False,
                key_encipherment=False,
                data_encipherment=False,
                key_agreement=False,
                encipher_only=False,
                decipher_only=False,
            ),
            critical=True,
        )  # fmt: skip
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
        .sign(key, hashes.SHA256())
    )
    return key, cert


def make_leaf(
    ca_key: ec.EllipticCurvePrivateKey,
    ca_cert: x509.Certificate,
    common_name: str,
    *,
    server: bool,
    dns_names: list[str] | None = None,
    ips: list[str] | None = None,
    days: int,
) -> tuple[ec.EllipticCurvePrivateKey, x509.Certificate]:
    """A certificate signed by the CA: a TLS server's (with its names) or a client's."""
    key = ec.generate_private_key(ec.SECP256R1())
    alt_names: list[x509.GeneralName] = [x509.DNSName(n) for n in dns_names or []]
    alt_names += [x509.IPAddress(ipaddress.ip_address(a)) for a in ips or []]
    if not alt_names:
        alt_names = [x509.DNSName(common_name)]
    usage = ExtendedKeyUsageOID.SERVER_AUTH if server else ExtendedKeyUsageOID.CLIENT_AUTH
    cert = (
        _builder(common_name, ca_cert.subject, key.public_key(), days)
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(
            x509.KeyUsage(
                digital_signature=True,
                key_cert_sign=False,
                crl_sign=False,
                content_commitment=False,
                key_encipherment=False,
                data_encipherment=False,
                key_agreement=False,
                encipher_only=False,
                decipher_only=False,
            ),
            critical=True,
        )  # fmt: skip
        .add_extension(x509.ExtendedKeyUsage([usage]), critical=False)
        .add_extension(x509.SubjectAlternativeName(alt_names), critical=False)
        .add_extension(
            x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), critical=False
        )
        .sign(ca_key, hashes.SHA256())
    )
    return key, cert


def _load_ca(directory: Path) -> tuple[ec.EllipticCurvePrivateKey, x509.Certificate]:
    try:
        cert = x509.load_pem_x509_certificate((directory / "ca.pem").read_bytes())
        key = serialization.load_pem_private_key((directory / "ca.key").read_bytes(), password=None)
    except (OSError, ValueError) as exc:
        raise CertsError(
            f"{directory}: cannot read the existing CA (ca.pem, ca.key): {exc}"
        ) from None
    if not isinstance(key, ec.EllipticCurvePrivateKey):
        raise CertsError(f"{directory / 'ca.key'}: not an EC private key")
    return key, cert


def read_credentials(path: Path) -> tuple[str, str]:
    """`user:password` from a credentials file; CertsError names the file and what is wrong."""
    try:
        text = path.read_text(encoding="utf-8").strip()
    except OSError as exc:
        raise CertsError(f"{path}: cannot read the credentials file: {exc.strerror}") from None
    user, sep, password = text.partition(":")
    if not sep or not user or not password or "\n" in text:
        raise CertsError(f"{path}: expected one line `user:password`")
    return user, password


def generate(
    directory: Path,
    *,
    users: list[str],
    robot_names: list[str],
    robot_ips: list[str],
    days: int = 825,
    force: bool = False,
    echo: bool = True,
) -> list[Path]:
    """Make what is missing in `directory` (everything with `force`); returns the files written."""
    for user in users:
        if not user or ":" in user or "/" in user or user.startswith("."):
            raise CertsError(f"user name {user!r}: must be non-empty, without ':' or '/'")
    for ip in robot_ips:
        try:
            ipaddress.ip_address(ip)
        except ValueError:
            raise CertsError(f"--robot-ip {ip!r} is not an IP address") from None
    directory.mkdir(parents=True, exist_ok=True)
    os.chmod(directory, 0o700)
    written: list[Path] = []

    def missing(*names: str) -> bool:
        return force or not all((directory / n).is_file() for n in names)

    if missing("ca.pem", "ca.key"):
        ca_key, ca_cert = make_ca("guia development CA", days)
        _write(directory / "ca.key", _key_pem(ca_key), private=True)
        _write(
            directory / "ca.pem", ca_cert.public_bytes(serialization.Encoding.PEM), private=False
        )
        written += [directory / "ca.pem", directory / "ca.key"]
        force = True  # everything signed by an older CA is now worthless
    else:
        ca_key, ca_cert = _load_ca(directory)
    if missing("robot.pem", "robot.key"):
        key, cert = make_leaf(ca_key, ca_cert, robot_names[0], server=True,
                              dns_names=robot_names, ips=robot_ips, days=days)  # fmt: skip
        _write(directory / "robot.key", _key_pem(key), private=True)
        _write(
            directory / "robot.pem", cert.public_bytes(serialization.Encoding.PEM), private=False
        )
        written += [directory / "robot.pem", directory / "robot.key"]
    for user in users:
        if missing(f"{user}.pem", f"{user}.key"):
            key, cert = make_leaf(ca_key, ca_cert, user, server=False, days=days)
            _write(directory / f"{user}.key", _key_pem(key), private=True)
            _write(
                directory / f"{user}.pem",
                cert.public_bytes(serialization.Encoding.PEM),
                private=False,
            )
            written += [directory / f"{user}.pem", directory / f"{user}.key"]
        if missing(f"{user}.credentials"):
            password = secrets.token_urlsafe(24)  # no ':' in the URL-safe alphabet
            _write(directory / f"{user}.credentials", f"{user}:{password}\n".encode(), private=True)
            written.append(directory / f"{user}.credentials")
    # The robot's dictionary: every credentials file of the directory.
    lines = []
    for cred in sorted(directory.glob("*.credentials")):
        user, password = read_credentials(cred)
        lines.append(f"{user}:{password}\n")
    users_txt = directory / "users.txt"
    text = "".join(lines)
    if not users_txt.is_file() or users_txt.read_text(encoding="utf-8") != text:
        _write(users_txt, text.encode(), private=True)
        written.append(users_txt)
    if echo:
        for path in written:
            print(f"certs: wrote {path}")
        if not written:
            print(f"certs: {directory} is complete (nothing to do; --force makes it anew)")
    return written


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="guia-certs", description=__doc__.split("\n\n")[0])
    p.add_argument("--dir", type=Path, default=DEFAULT_DIR, help="where (default deploy/secrets)")
    p.add_argument("--robot-name", action="append", default=[], metavar="DNS",
                   help=f"a name the robot answers on (repeatable; default {', '.join(DEFAULT_ROBOT_NAMES)})")  # fmt: skip
    p.add_argument("--robot-ip", action="append", default=[], metavar="IP",
                   help="an address the robot answers on (repeatable; default 127.0.0.1)")  # fmt: skip
    p.add_argument("--user", action="append", default=[], metavar="NAME",
                   help=f"a client (repeatable; default {', '.join(DEFAULT_USERS)})")  # fmt: skip
    p.add_argument("--days", type=int, default=825, help="validity of what is made (default 825)")
    p.add_argument("--force", action="store_true", help="make everything anew, a new CA too")
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    if args.days <= 0:
        print(f"guia-certs: --days must be positive, not {args.days}", file=sys.stderr)
        return 64
    try:
        generate(
            args.dir,
            users=args.user or list(DEFAULT_USERS),
            robot_names=args.robot_name or list(DEFAULT_ROBOT_NAMES),
            robot_ips=args.robot_ip or ["127.0.0.1"],
            days=args.days,
            force=args.force,
        )
    except CertsError as exc:
        print(f"guia-certs: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
