"""Secured links: TLS over Fast DDS's TCP transport, with certificates from our own authority.

The Fast DDS in these wheels (2.14.5) has no DDS-Security plugins, so SROS2 cannot work; its TCP
transport speaks TLS (OpenSSL 1.1.1k, bundled with the wheels). This module makes what a TLS
graph needs (plain Python; the keys and certificates come from the `cryptography` package):

- a certificate authority (`make_ca`): `DIR/ca/ca.crt` and its key `DIR/ca/ca.key`;
- per host a bundle (`make_host`): `DIR/hosts/HOST/` with the CA certificate, the host's key and
  certificate (signed by the CA, for TLS server and client use) and `link.json` (where the hub
  listens);
- in the bundle, written for its current location each time a process is started with it
  (`write_profiles`): the Fast DDS XML profiles of a node and of the hub, and an OpenSSL
  configuration (`openssl.cnf`);
- the environment a ROS process needs to use them (`environment`).

The discovery scheme: one participant, the *hub*, is a Fast DDS discovery server listening on a
fixed TCP port (`Link.hub_port`, default 42100); every other participant is a discovery client
of it and listens on a port the kernel picks (listening port 0), which the hub passes on, so
the nodes then talk to each other directly, each pair over one TLS connection. No UDP and no
shared memory: the profile's only transport is TCP.

Why `openssl.cnf`: Fast DDS 2.14.5 never makes the accepting side of a TLS connection ask for
the peer's certificate. It sets `verify_mode` on a socket only after the accepting side's
handshake is over, and then only the first of its flags (an `else if` chain: VERIFY_PEER
hides VERIFY_FAIL_IF_NO_PEER_CERT); its SSL context keeps OpenSSL's default, verify none.
Measured: without the file, a participant with no certificate at all that connects to the hub
receives the graph's samples. The file sets `VerifyMode = Peer,Require` as the default of every
TLS context of the process, so the accepting side asks for a certificate, refuses a connection
without one and verifies it against the bundle's authority; the connecting side verifies the
accepting side's certificate (VERIFY_PEER, from the profile). It also sets TLS 1.2 as the oldest
protocol.
"""

from __future__ import annotations

import datetime as dt
import ipaddress
import json
import os
import re
import shlex
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import escape

from cryptography import x509
from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.hazmat.primitives.asymmetric.types import PrivateKeyTypes
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from bridge_bringup import fastdds

#: TCP port the hub (discovery server) listens on unless told otherwise.
DEFAULT_HUB_PORT = 42100
#: GUID prefix of the hub: the clients name the server they use by it (12 bytes, hex, dotted).
HUB_PREFIX = "44.53.42.52.49.44.47.45.54.4c.53.00"
#: Default lifetimes, days: the authority, and a host's certificate.
CA_DAYS = 3650
HOST_DAYS = 365
#: Roles of a participant: every node of the graph, or the hub they discover each other through.
ROLES = ("node", "hub")
#: Environment variables that would change the profile's transports or discovery: removed
#: (static peers too: the hub is the only way in).
CONFLICTING_ENV = ("ROS_STATIC_PEERS", *fastdds.OVERRIDING_ENV)

#: The files of a host bundle that make_host writes (write_profiles adds the profiles).
BUNDLE_FILES = ("ca.crt", "host.crt", "host.key", "link.json")

_DNS_LABEL = re.compile(r"[A-Za-z0-9](?:[A-Za-z0-9-]{0,61}[A-Za-z0-9])?")
_KEY_MODE = 0o600
#: A certificate is valid from a little before it is made, for hosts whose clocks lag.
_CLOCK_SKEW = dt.timedelta(minutes=5)


class TlsError(Exception):
    """A user mistake or a failed step, in one line."""


@dataclass(frozen=True)
class Link:
    """Where the hub listens (IPv4 address, TCP port) and the interface nodes listen on."""

    hub_address: str
    hub_port: int
    interface: str | None  # None: all interfaces

    def to_json(self) -> str:
        return json.dumps(
            {
                "hub_address": self.hub_address,
                "hub_port": self.hub_port,
                "interface": self.interface,
            },
            indent=2,
        )

    @staticmethod
    def from_file(path: Path) -> Link:
        try:
            d = json.loads(path.read_text())
            return make_link(d["hub_address"], int(d["hub_port"]), d.get("interface"))
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise TlsError(f"{path}: not a host bundle's link file ({exc})") from None


def make_link(hub_address: str, hub_port: int, interface: str | None) -> Link:
    """A checked Link: IPv4 addresses, a port in 1..65535."""
    for what, value in (("hub address", hub_address), ("interface", interface)):
        if value is None:
            continue
        try:
            ipaddress.IPv4Address(value)
        except ValueError:
            raise TlsError(f"{what} must be an IPv4 address, got {value!r}") from None
    if not 1 <= hub_port <= 65535:
        raise TlsError(f"hub port must be in 1..65535, got {hub_port}")
    return Link(hub_address, hub_port, interface)


def _check_days(days: int) -> None:
    if not 1 <= days <= 36500:
        raise TlsError(f"--days must be in 1..36500, got {days}")


def check_host_name(host: str) -> None:
    """Refuse a host name that is not a DNS name (letters, digits, '-'; labels joined by '.')."""
    if len(host) > 253 or not all(_DNS_LABEL.fullmatch(label) for label in host.split(".")):
        raise TlsError(
            f"host name must be a DNS name (letters, digits and '-', labels joined by '.'), "
            f"got {host!r}"
        )


def _write_private(path: Path, data: bytes) -> None:
    """Write `data` to a new file readable by its owner only (never briefly by others)."""
    path.unlink(missing_ok=True)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, _KEY_MODE)
    with os.fdopen(fd, "wb") as fh:
        fh.write(data)


def _new_key(path: Path) -> ec.EllipticCurvePrivateKey:
    key = ec.generate_private_key(ec.SECP256R1())
    pem = key.private_bytes(
        serialization.Encoding.PEM,
        serialization.PrivateFormat.PKCS8,
        serialization.NoEncryption(),
    )
    _write_private(path, pem)
    return key


def _pem(cert: x509.Certificate) -> bytes:
    return cert.public_bytes(serialization.Encoding.PEM)


def load_cert(path: Path) -> x509.Certificate:
    """The certificate in the PEM file `path` (the first one if there are several)."""
    try:
        return x509.load_pem_x509_certificate(path.read_bytes())
    except (OSError, ValueError) as exc:
        raise TlsError(f"{path}: not a PEM certificate ({exc})") from None


def _load_key(path: Path) -> PrivateKeyTypes:
    try:
        return serialization.load_pem_private_key(path.read_bytes(), password=None)
    except (OSError, ValueError, TypeError) as exc:
        raise TlsError(f"{path}: not an unencrypted PEM private key ({exc})") from None


def not_after(cert: Path) -> dt.datetime:
    """The end of a certificate's validity (UTC)."""
    return load_cert(cert).not_valid_after_utc


def make_ca(folder: Path, name: str = "bridge links CA", days: int = CA_DAYS) -> Path:
    """Make the authority in `folder`/ca: an EC P-256 key and a self-signed certificate valid
    `days` days (from now). Refuses to overwrite an existing authority: every host certificate
    depends on it. Returns the certificate's path.
    """
    _check_days(days)
    if not name.strip() or any(c in name for c in "\n\r\0"):
        raise TlsError(f"the CA name must be a non-empty line, got {name!r}")
    ca = folder / "ca"
    if (ca / "ca.key").exists() or (ca / "ca.crt").exists():
        raise TlsError(f"{ca} already holds an authority; remove it first to make a new one")
    try:
        ca.mkdir(parents=True, exist_ok=True)
        key = _new_key(ca / "ca.key")
        subject = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, name)])
        now = dt.datetime.now(dt.UTC)
        cert = (
            x509.CertificateBuilder()
            .subject_name(subject)
            .issuer_name(subject)
            .public_key(key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(now - _CLOCK_SKEW)
            .not_valid_after(now + dt.timedelta(days=days))
            .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
            .add_extension(_key_usage(cert_sign=True), critical=True)
            .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), False)
            .sign(key, hashes.SHA256())
        )
        (ca / "ca.crt").write_bytes(_pem(cert))
    except OSError as exc:
        raise TlsError(f"cannot write the authority in {ca}: {exc.strerror}") from None
    return ca / "ca.crt"


def _key_usage(*, cert_sign: bool) -> x509.KeyUsage:
    return x509.KeyUsage(
        digital_signature=not cert_sign,
        content_commitment=False,
        key_encipherment=False,
        data_encipherment=False,
        key_agreement=not cert_sign,
        key_cert_sign=cert_sign,
        crl_sign=cert_sign,
        encipher_only=False,
        decipher_only=False,
    )


def _load_ca(folder: Path) -> tuple[x509.Certificate, ec.EllipticCurvePrivateKey]:
    ca_key, ca_crt = folder / "ca" / "ca.key", folder / "ca" / "ca.crt"
    if not (ca_key.is_file() and ca_crt.is_file()):
        raise TlsError(f"no authority in {folder / 'ca'}: make it first (bridge-tls ca {folder})")
    cert, key = load_cert(ca_crt), _load_key(ca_key)
    if not isinstance(key, ec.EllipticCurvePrivateKey) or key.public_key() != cert.public_key():
        raise TlsError(f"{ca_key} is not the key of {ca_crt}")
    return cert, key


def make_host(
    folder: Path,
    host: str,
    link: Link,
    days: int = HOST_DAYS,
    *,
    force: bool = False,
    valid_from: dt.datetime | None = None,
) -> Path:
    """Make the bundle of `host` in `folder`/hosts/`host` with the authority of `folder`/ca.

    The host's EC P-256 key never leaves the bundle; its certificate (CN and DNS name `host`,
    TLS server and client use) is valid for `days` days from `valid_from` (default now) and not
    beyond the authority. Returns the bundle's folder.
    """
    _check_days(days)
    check_host_name(host)
    ca_cert, ca_key = _load_ca(folder)
    start = dt.datetime.now(dt.UTC) if valid_from is None else valid_from
    end = start + dt.timedelta(days=days)
    if end > ca_cert.not_valid_after_utc:
        raise TlsError(
            f"--days {days} outlives the authority (valid until "
            f"{ca_cert.not_valid_after_utc:%Y-%m-%d})"
        )
    bundle = folder / "hosts" / host
    if (bundle / "host.key").exists() and not force:
        raise TlsError(f"{bundle} already exists; --force makes a new key and certificate")
    try:
        bundle.mkdir(parents=True, exist_ok=True)
        key = _new_key(bundle / "host.key")
        ca_ski = ca_cert.extensions.get_extension_for_class(x509.SubjectKeyIdentifier).value
        cert = (
            x509.CertificateBuilder()
            .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, host)]))
            .issuer_name(ca_cert.subject)
            .public_key(key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(start - _CLOCK_SKEW)
            .not_valid_after(end)
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(_key_usage(cert_sign=False), critical=True)
            .add_extension(
                x509.ExtendedKeyUsage(
                    [ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]
                ),
                critical=False,
            )
            .add_extension(x509.SubjectAlternativeName([x509.DNSName(host)]), critical=False)
            .add_extension(
                x509.AuthorityKeyIdentifier.from_issuer_subject_key_identifier(ca_ski), False
            )
            .sign(ca_key, hashes.SHA256())
        )
        (bundle / "host.crt").write_bytes(_pem(cert))
        (bundle / "ca.crt").write_bytes(_pem(ca_cert))
        (bundle / "link.json").write_text(link.to_json() + "\n")
    except OSError as exc:
        raise TlsError(f"cannot write the bundle {bundle}: {exc.strerror}") from None
    return bundle


def _check_validity(cert: x509.Certificate, path: Path, now: dt.datetime) -> None:
    if now < cert.not_valid_before_utc:
        raise TlsError(f"{path} is not valid before {cert.not_valid_before_utc:%Y-%m-%d %H:%M} UTC")
    if now > cert.not_valid_after_utc:
        raise TlsError(
            f"{path} expired on {cert.not_valid_after_utc:%Y-%m-%d}; make a new one "
            "(bridge-tls host DIR HOST --force)"
        )


def check_bundle(bundle: Path) -> Link:
    """The bundle's Link, after checking it: its files are there, its key is its owner's only
    and matches its certificate, the certificate is signed by the bundle's authority, and both
    are valid now. Raises TlsError (one line) otherwise."""
    missing = [n for n in BUNDLE_FILES if not (bundle / n).is_file()]
    if missing:
        raise TlsError(f"{bundle} is not a host bundle (missing {', '.join(missing)})")
    key_path = bundle / "host.key"
    if key_path.stat().st_mode & 0o077:
        raise TlsError(f"{key_path} can be read by others: chmod 600 {key_path}")
    ca, cert = load_cert(bundle / "ca.crt"), load_cert(bundle / "host.crt")
    try:
        cert.verify_directly_issued_by(ca)
    except (ValueError, TypeError, InvalidSignature):
        raise TlsError(f"{bundle / 'host.crt'} is not signed by {bundle / 'ca.crt'}") from None
    if _load_key(key_path).public_key() != cert.public_key():
        raise TlsError(f"{key_path} is not the key of {bundle / 'host.crt'}")
    now = dt.datetime.now(dt.UTC)
    _check_validity(ca, bundle / "ca.crt", now)
    _check_validity(cert, bundle / "host.crt", now)
    return Link.from_file(bundle / "link.json")


def _tcp_locator(address: str, port: int) -> str:
    return (
        f"<locator><tcpv4><address>{address}</address><physical_port>{port}</physical_port>"
        f"<port>{port}</port></tcpv4></locator>"
    )


def fastdds_profile(bundle: Path, link: Link, role: str) -> str:
    """The Fast DDS XML profile of a participant of `role` ("node" or "hub") with `bundle`.

    One TCPv4 transport with TLS (the bundle's key and certificate; peers verified against the
    bundle's CA, on the accepting side by OPENSSL_CONFIG; no SSLv2/3, TLS 1.0/1.1 or
    compression), built-in transports (UDP, shared memory) off; the hub listens on
    the link's port and serves discovery, a node listens on a port the kernel picks and is a
    discovery client of the hub. It is the default profile, so rmw_fastrtps_cpp applies it to
    every participant of the process.
    """
    if role not in ROLES:
        raise TlsError(f"role must be one of {', '.join(ROLES)}, got {role!r}")
    b = bundle.resolve()
    port = link.hub_port if role == "hub" else 0
    whitelist = fastdds.interface_whitelist(link.interface)
    hub_locator = _tcp_locator(link.hub_address, link.hub_port)
    if role == "hub":
        discovery = (
            f"<prefix>{HUB_PREFIX}</prefix><builtin><discovery_config>"
            "<discoveryProtocol>SERVER</discoveryProtocol></discovery_config>"
            f"<metatrafficUnicastLocatorList>{hub_locator}</metatrafficUnicastLocatorList>"
            "</builtin>"
        )
    else:
        discovery = (
            "<builtin><discovery_config><discoveryProtocol>CLIENT</discoveryProtocol>"
            f'<discoveryServersList><RemoteServer prefix="{HUB_PREFIX}">'
            f"<metatrafficUnicastLocatorList>{hub_locator}</metatrafficUnicastLocatorList>"
            "</RemoteServer></discoveryServersList></discovery_config></builtin>"
        )
    options = "".join(
        f"<option>{o}</option>"
        for o in (
            "DEFAULT_WORKAROUNDS",
            "NO_COMPRESSION",
            "NO_SSLV2",
            "NO_SSLV3",
            "NO_TLSV1",
            "NO_TLSV1_1",
        )
    )
    transport = f"""
        <type>TCPv4</type>
        <listening_ports><port>{port}</port></listening_ports>
        <!-- no Nagle: a lockstep sample and its answer are small messages, each waited for -->
        <enable_tcp_nodelay>true</enable_tcp_nodelay>
        {whitelist}
        <tls>
          <verify_file>{escape(str(b / "ca.crt"))}</verify_file>
          <cert_chain_file>{escape(str(b / "host.crt"))}</cert_chain_file>
          <private_key_file>{escape(str(b / "host.key"))}</private_key_file>
          <!-- Fast DDS applies this to the connecting side only; openssl.cnf (OPENSSL_CONF)
               makes the accepting side require and verify the peer's certificate. -->
          <verify_mode><verify>VERIFY_PEER</verify></verify_mode>
          <options>{options}</options>
          <handshake_role>DEFAULT</handshake_role>
        </tls>"""
    return fastdds.profile_document(
        f"Written by bridge-tls: a {role} of the TLS graph (bridge_bringup/README.md).",
        "bridge_tls",
        transport,
        f"bridge_tls_{role}",
        discovery,
    )


#: The OpenSSL configuration of a TLS graph's processes (see the module docstring).
OPENSSL_CONFIG = """\
# Written by bridge-tls: the defaults of every TLS context of a process of the TLS graph.
openssl_conf = bridge_tls_init

[bridge_tls_init]
ssl_conf = bridge_tls_ssl

[bridge_tls_ssl]
system_default = bridge_tls_defaults

[bridge_tls_defaults]
# Both sides of a connection present a certificate and verify the other's (Fast DDS 2.14.5
# does not require it on the accepting side by itself).
VerifyMode = Peer,Require
MinProtocol = TLSv1.2
"""


def profile_path(bundle: Path, role: str) -> Path:
    """Where write_profiles puts the Fast DDS profile of `role`."""
    return bundle / f"fastdds_{role}.xml"


def write_profiles(bundle: Path) -> Link:
    """Check the bundle, write its profiles and OpenSSL configuration for where it is now."""
    link = check_bundle(bundle)
    try:
        for role in ROLES:
            profile_path(bundle, role).write_text(fastdds_profile(bundle, link, role))
        (bundle / "openssl.cnf").write_text(OPENSSL_CONFIG)
    except OSError as exc:
        raise TlsError(f"cannot write the profiles into {bundle}: {exc.strerror}") from None
    return link


def environment(bundle: Path, role: str, base: dict[str, str] | None = None) -> dict[str, str]:
    """The environment of a ROS process of `role` with `bundle`: `base` (default os.environ)
    with the profile, the OpenSSL configuration, rmw_fastrtps_cpp, and the discovery range
    that the rmw leaves alone (measured: with LOCALHOST, which the tests' conftest sets,
    rmw_fastrtps_cpp adds UDP and shared memory to the profile's transports), and without
    CONFLICTING_ENV. Call write_profiles first."""
    if role not in ROLES:
        raise TlsError(f"role must be one of {', '.join(ROLES)}, got {role!r}")
    b = bundle.resolve()
    env = fastdds.profile_environment(
        profile_path(b, role), "SYSTEM_DEFAULT", CONFLICTING_ENV, base
    )
    env["OPENSSL_CONF"] = str(b / "openssl.cnf")
    return env


def shell_lines(bundle: Path, role: str) -> list[str]:
    """`export`/`unset` lines that set environment(bundle, role) in a POSIX shell."""
    env = environment(bundle, role, base={})
    lines = [f"unset {' '.join(CONFLICTING_ENV)}"]
    lines += [f"export {k}={shlex.quote(v)}" for k, v in env.items()]
    return lines
