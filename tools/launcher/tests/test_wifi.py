"""The wifi link's pure parts: `just certs` output, manifest tables, the Zenoh configs built."""

from __future__ import annotations

import json
import stat
import textwrap

import pytest
from cryptography import x509
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID
from guia_launcher import certs, load, wifi
from guia_launcher.manifest import REPO, ManifestError


@pytest.fixture(scope="module")
def secrets(tmp_path_factory):
    d = tmp_path_factory.mktemp("secrets")
    certs.generate(d, users=["operator", "screen"], robot_names=["guia-robot.local"],
                   robot_ips=["10.77.0.1"], echo=False)  # fmt: skip
    return d


def cert(path):
    return x509.load_pem_x509_certificate(path.read_bytes())


def signed_by(leaf: x509.Certificate, ca: x509.Certificate) -> bool:
    key = ca.public_key()
    assert isinstance(key, ec.EllipticCurvePublicKey)
    try:
        key.verify(
            leaf.signature, leaf.tbs_certificate_bytes, ec.ECDSA(leaf.signature_hash_algorithm)
        )
    except Exception:
        return False
    return leaf.issuer == ca.subject


def test_certs_makes_a_ca_a_robot_and_one_client_per_user(secrets):
    ca = cert(secrets / "ca.pem")
    assert ca.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
    robot = cert(secrets / "robot.pem")
    assert signed_by(robot, ca)
    san = robot.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert san.get_values_for_type(x509.DNSName) == ["guia-robot.local"]
    assert [str(a) for a in san.get_values_for_type(x509.IPAddress)] == ["10.77.0.1"]
    eku = robot.extensions.get_extension_for_class(x509.ExtendedKeyUsage).value
    assert ExtendedKeyUsageOID.SERVER_AUTH in eku
    for user in ("operator", "screen"):
        client = cert(secrets / f"{user}.pem")
        assert signed_by(client, ca)
        assert client.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value == user
        eku = client.extensions.get_extension_for_class(x509.ExtendedKeyUsage).value
        assert ExtendedKeyUsageOID.CLIENT_AUTH in eku
        assert certs.read_credentials(secrets / f"{user}.credentials")[0] == user
    lines = (secrets / "users.txt").read_text().splitlines()
    assert sorted(line.split(":")[0] for line in lines) == ["operator", "screen"]
    for private in ("ca.key", "robot.key", "operator.key", "operator.credentials", "users.txt"):
        assert stat.S_IMODE((secrets / private).stat().st_mode) == 0o600, private
    assert stat.S_IMODE(secrets.stat().st_mode) == 0o700


def test_certs_is_idempotent_and_a_new_user_is_signed_by_the_same_ca(secrets):
    before = (secrets / "operator.credentials").read_text(), (secrets / "ca.pem").read_bytes()
    assert certs.generate(secrets, users=["operator", "screen"], robot_names=["guia-robot.local"],
                          robot_ips=["10.77.0.1"], echo=False) == []  # fmt: skip
    written = certs.generate(secrets, users=["kiosk"], robot_names=["x"], robot_ips=[], echo=False)
    assert {p.name for p in written} == {"kiosk.pem", "kiosk.key", "kiosk.credentials", "users.txt"}
    assert (
        (secrets / "operator.credentials").read_text(),
        (secrets / "ca.pem").read_bytes(),
    ) == before
    assert signed_by(cert(secrets / "kiosk.pem"), cert(secrets / "ca.pem"))
    assert len((secrets / "users.txt").read_text().splitlines()) == 3


def test_certs_rejects_bad_names_and_addresses(tmp_path):
    with pytest.raises(certs.CertsError, match="user name 'a:b'"):
        certs.generate(tmp_path, users=["a:b"], robot_names=["r"], robot_ips=[], echo=False)
    with pytest.raises(certs.CertsError, match="'10.0.0.300' is not an IP address"):
        certs.generate(
            tmp_path, users=["a"], robot_names=["r"], robot_ips=["10.0.0.300"], echo=False
        )
    assert certs.main(["--dir", str(tmp_path / "x"), "--days", "0"]) == 64


def test_rate_limits_become_downsampling_of_stream_keys_only():
    ds = wifi.downsampling({"base/odom": 10, "sensors/range": 5.0}, "guia", "m.toml")
    assert ds == [{"id": "wifi_egress", "link_protocols": ["tls"], "flows": ["egress"], "messages": ["put"],
                   "rules": [{"key_expr": "guia/guia/base/odom", "freq": 10.0},
                             {"key_expr": "guia/guia/sensors/range", "freq": 5.0}]}]  # fmt: skip
    with pytest.raises(wifi.WifiError, match="'brain/command' is an event"):
        wifi.downsampling({"brain/command": 1.0}, "guia", "m.toml")
    with pytest.raises(wifi.WifiError, match="'incidents' is an event"):
        wifi.downsampling({"incidents": 1.0}, "guia", "m.toml")
    with pytest.raises(wifi.WifiError, match="'base/nope' is not in proto/KEYS.md"):
        wifi.downsampling({"base/nope": 1.0}, "guia", "m.toml")
    with pytest.raises(wifi.WifiError, match="must be a positive number"):
        wifi.downsampling({"base/odom": 0}, "guia", "m.toml")
    assert wifi.downsampling({}, "guia", "m.toml") == []


def test_the_gateway_config_holds_the_manifest_files_and_rates(secrets):
    server = wifi.WifiServer(REPO / "deploy/zenoh/robot-wifi.json5", "tls/0.0.0.0:7448", secrets / "users.txt",
                             secrets / "ca.pem", secrets / "robot.pem", secrets / "robot.key")  # fmt: skip
    conf = json.loads(str(wifi.gateway_config(server, local_router="tcp/0.0.0.0:7447",
                                              rate_limits={"base/odom": 10.0}, robot_id="guia", where="m")))  # fmt: skip
    assert conf["mode"] == "router"
    assert conf["listen"]["endpoints"] == ["tls/0.0.0.0:7448"]
    assert conf["connect"]["endpoints"] == ["tcp/127.0.0.1:7447"]
    assert conf["transport"]["auth"]["usrpwd"]["dictionary_file"] == str(secrets / "users.txt")
    assert conf["transport"]["link"]["tls"]["enable_mtls"] is True
    assert conf["access_control"]["enabled"] is True
    assert conf["access_control"]["default_permission"] == "deny"
    assert conf["downsampling"][0]["rules"] == [{"key_expr": "guia/guia/base/odom", "freq": 10.0}]


def test_the_laptop_config_is_written_private_with_its_login(secrets):
    client = wifi.WifiClient(secrets / "operator.credentials", secrets / "ca.pem", secrets / "operator.pem",
                             secrets / "operator.key")  # fmt: skip
    path = wifi.write_client_config(client, REPO / "deploy/zenoh/laptop.json5", "laptop", "m")
    assert path == secrets / "zenoh-laptop.json5"
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    text = path.read_text()
    conf = json.loads(text[text.index("{") :])
    user, password = certs.read_credentials(secrets / "operator.credentials")
    assert conf["transport"]["auth"]["usrpwd"] == {
        "user": user,
        "password": password,
        "dictionary_file": None,
    }
    assert conf["mode"] == "client"
    assert conf["connect"]["endpoints"] == ["tls/guia-robot.local:7448"]


def test_missing_secrets_say_to_run_just_certs(tmp_path):
    client = wifi.WifiClient(tmp_path / "operator.credentials", tmp_path / "ca.pem", tmp_path / "o.pem",
                             tmp_path / "o.key")  # fmt: skip
    with pytest.raises(
        wifi.WifiError, match=r"`credentials` file .* does not exist \(run `just certs`"
    ):
        wifi.client_config(client, None, "deploy/robot.toml: [hosts.laptop.wifi]")


def test_manifest_wifi_tables_are_checked(tmp_path):
    robot = load(REPO / "deploy" / "robot.toml", resolve=False)
    assert isinstance(robot.hosts["robot"].wifi, wifi.WifiServer)
    assert isinstance(robot.hosts["laptop"].wifi, wifi.WifiClient)
    assert robot.hosts["robot"].router == "tcp/127.0.0.1:7447", "only the gateway may face the wifi"
    bad = tmp_path / "bad.toml"
    bad.write_text(
        textwrap.dedent(f"""
        extends = "{REPO / "deploy" / "robot.toml"}"
        [hosts.robot.wifi]
        listen = "tcp/0.0.0.0:7448"
    """)
    )
    with pytest.raises(
        ManifestError, match=r"\[hosts.robot.wifi\]: listen = 'tcp/0.0.0.0:7448' must be a tls/"
    ):
        load(bad, resolve=False)
    bad.write_text(
        textwrap.dedent(f"""
        extends = "{REPO / "deploy" / "robot.toml"}"
        [hosts.laptop.wifi]
        password = "x"
    """)
    )
    with pytest.raises(ManifestError, match=r"\[hosts.laptop.wifi\]: unknown field 'password'"):
        load(bad, resolve=False)
