"""RCP over TLS (issue 15, item 2) against the real gateway and a real TLS peer: Python's ssl module (OpenSSL),
with certificates made by openssl through scripts/rcp_certs.sh, the commands the README shows.

The TLS port serves the same protocol, greeting and ids as the plain one; a plaintext client there gets no
greeting; with a client CA a client without a certificate is refused in the handshake, a mapped certificate
CONNECTs without a secret, and a new CRL closes the revoked session within its reload time; the transcript names
each session's certificate; TLS beyond loopback with the shipped secret needs client certificates."""
import os
import socket
import ssl
import subprocess
import time
from pathlib import Path

import pytest
from conftest import REPO, free_tcp_port, wait_for, wait_listening
from mcap_ros2.decoder import DecoderFactory
from rcp_client import RcpClient
from test_gateway_limits import SECRET, start_gateway
from test_recorder import bag_dir, mcap_messages, start_recorder, stop

CERTS = REPO / "scripts" / "rcp_certs.sh"


def certs(dir: Path, *args: str) -> str:
    return subprocess.run(["bash", str(CERTS), args[0], str(dir), *args[1:]], check=True, capture_output=True,
                          text=True, timeout=60).stdout


@pytest.fixture
def pki(tmp_path) -> Path:
    d = tmp_path / "pki"
    certs(d, "ca")
    certs(d, "gateway")
    certs(d, "client", "alice")
    certs(d, "client", "bob")
    return d


def subject(pem: Path) -> str:
    out = subprocess.run(["openssl", "x509", "-in", str(pem), "-noout", "-subject", "-nameopt", "RFC2253"],
                         check=True, capture_output=True, text=True).stdout
    return out.strip().removeprefix("subject=")


def tls_config(pki: Path, *, client_ca: bool, listen: str = "127.0.0.1", extra: str = "") -> tuple[str, int]:
    port = free_tcp_port()
    text = (f"tls:\n  listen: {listen}:{port}\n  cert: {pki / 'gateway.pem'}\n  key: {pki / 'gateway.key'}\n"
            "  reload_s: 0.2\n")
    if client_ca:
        text += (f"  client_ca: {pki / 'ca.pem'}\n  crl: {pki / 'crl.pem'}\n"
                 f"  profiles:\n    \"{subject(pki / 'alice.pem')}\": operator\n    \"{subject(pki / 'bob.pem')}\": operator\n")
    return text + extra, port


def tls_client(port: int, pki: Path, who: str | None = None) -> RcpClient:
    context = ssl.create_default_context(cafile=str(pki / "ca.pem"))
    if who:
        context.load_cert_chain(str(pki / f"{who}.pem"), str(pki / f"{who}.key"))
    raw = socket.create_connection(("127.0.0.1", port), timeout=10)
    sock = context.wrap_socket(raw, server_hostname="127.0.0.1")
    return RcpClient("127.0.0.1", port, sock=sock)


def gateway_with_tls(procs, domain_id, tmp_path, pki, **kw):
    config, tls_port = tls_config(pki, **kw)
    proc, port = start_gateway(procs, domain_id, tmp_path, config)
    wait_listening(procs, proc, tls_port, 20, f"the TLS port {tls_port}")
    return proc, port, tls_port


def test_the_tls_port_speaks_the_same_protocol_and_ids_and_a_plaintext_client_gets_no_greeting(procs, domain_id,
                                                                                               tmp_path, pki):
    proc, port, tls_port = gateway_with_tls(procs, domain_id, tmp_path, pki, client_ca=False)
    plain = RcpClient("127.0.0.1", port)
    tls = tls_client(tls_port, pki)
    try:
        assert tls.greeting.startswith("OK RCP 1.") and plain.greeting.split(",")[0][:10] == tls.greeting[:10]
        assert tls.sock.version() in ("TLSv1.3", "TLSv1.2")
        assert tls.call(f"CONNECT operator {SECRET}", 10).split(" TOKEN ")[0].endswith("PROFILE operator CONTROL")
        assert " BAD_SECRET " in plain.call("CONNECT operator wrong", 10)
        # One gateway, one sequence of command ids across both ports.
        first = tls.send("QUERY POSITION")
        tls.wait_reply(first, lambda l: True, 10, "QUERY POSITION over TLS")
        second = plain.send("QUERY PARAM step_length")
        plain.wait_reply(second, lambda l: True, 10, "a plain answer")
        assert second["id"] > first["id"]
    finally:
        tls.close()
        plain.close()
    # Plaintext on the TLS port: no greeting, and the connection is closed.
    with socket.create_connection(("127.0.0.1", tls_port), timeout=10) as s:
        s.sendall(b"CONNECT operator " + SECRET.encode() + b"\n")
        s.settimeout(10)
        got = b""
        while True:
            chunk = s.recv(4096)
            if not chunk:
                break
            got += chunk
        assert b"OK RCP" not in got and b"COMMAND" not in got, got
    assert "TLS handshake refused" in procs.log_of(proc)
    # Both ports on the one line the launcher's banner reads.
    assert f"RCP gateway listening addr=127.0.0.1:{port} tls=127.0.0.1:{tls_port} " in procs.log_of(proc)
    assert proc.poll() is None


def test_client_certificates_refused_without_mapped_without_secret_and_named_in_the_transcript(procs, domain_id,
                                                                                              tmp_path, pki):
    out = tmp_path / "bags"
    out.mkdir()
    proc, port, tls_port = gateway_with_tls(procs, domain_id, tmp_path, pki, client_ca=True)
    # No certificate: refused during the handshake (TLS 1.3 reports it at the client's first read).
    with pytest.raises((ssl.SSLError, ConnectionError, AssertionError)):
        c = tls_client(tls_port, pki)
        c.close()
    wait_for(lambda: "TLS handshake refused" in procs.log_of(proc), 10, "the refusal logged")
    # A certificate from another CA: refused too.
    other = tmp_path / "other"
    certs(other, "ca")
    certs(other, "client", "alice")
    context = ssl.create_default_context(cafile=str(pki / "ca.pem"))
    context.load_cert_chain(str(other / "alice.pem"), str(other / "alice.key"))
    with pytest.raises((ssl.SSLError, ConnectionError)):
        with context.wrap_socket(socket.create_connection(("127.0.0.1", tls_port), timeout=10),
                                 server_hostname="127.0.0.1") as s:
            s.settimeout(10)
            if not s.recv(100):
                raise ConnectionError("closed")
    recorder = start_recorder(procs, domain_id, out)
    deadline = time.monotonic() + 60
    alice_subject = subject(pki / "alice.pem")
    while "RCP session boundary" not in procs.log_of(recorder):
        assert time.monotonic() < deadline, procs.log_of(recorder)[-2000:]
        c = tls_client(tls_port, pki, "alice")
        c.call("CONNECT operator", 10)
        c.call("DISCONNECT", 10)
        c.close()
        time.sleep(0.5)
    alice = tls_client(tls_port, pki, "alice")
    try:
        assert alice.greeting.endswith("your certificate is profile operator: CONNECT operator"), alice.greeting
        assert alice.call("CONNECT operator", 10).split(" TOKEN ")[0].endswith("PROFILE operator CONTROL")
        assert alice.call("CONTROL BEGIN", 10).endswith("COMPLETED")
    finally:
        alice.close()
    time.sleep(1.0)  # the transcript's last lines on their way to the recorder: a window, not a condition
    assert stop(recorder) == 0
    factory = DecoderFactory()
    texts = [factory.decoder_for(channel.message_encoding, schema)(message.data).text
             for schema, channel, message in mcap_messages(bag_dir(out)) if channel.topic == "/rcp/transcript"]
    assert any(t.startswith("<connection from 127.0.0.1:") and t.endswith(f", TLS certificate {alice_subject}>")
               for t in texts), texts[:10]
    assert "CONNECT operator" in texts
    assert proc.poll() is None


def test_a_new_crl_closes_the_revoked_session_and_refuses_its_next_handshake(procs, domain_id, tmp_path, pki):
    proc, port, tls_port = gateway_with_tls(procs, domain_id, tmp_path, pki, client_ca=True)
    alice = tls_client(tls_port, pki, "alice")
    bob = tls_client(tls_port, pki, "bob")
    try:
        assert alice.call("CONNECT operator", 10).split(" TOKEN ")[0].endswith("PROFILE operator CONTROL")
        assert bob.call("CONNECT operator", 10).split(" TOKEN ")[0].endswith("PROFILE operator CONTROL")
        assert bob.call("CONTROL BEGIN", 10).endswith("COMPLETED")
        alice.call("SUBSCRIBE CONTROL", 10)
        certs(pki, "revoke", "bob")
        revoked = time.monotonic()
        bob.wait_line(lambda l: l == "NOTIFY SESSION CLOSING certificate revoked", 10, "bob told")
        wait_for(lambda: bob.closed, 10, "bob's session closed")
        assert time.monotonic() - revoked < 5.0
        alice.wait_line(lambda l: l.startswith("NOTIFY CONTROL RELEASED") and "REVOKED" in l, 10, "control released")
        with pytest.raises((ssl.SSLError, ConnectionError, AssertionError)):
            again = tls_client(tls_port, pki, "bob")
            again.close()
        # Alice's session went on; a new handshake of hers is served.
        assert alice.call("CONTROL BEGIN", 10).endswith("COMPLETED")
        tls_client(tls_port, pki, "alice").close()
    finally:
        alice.close()
        bob.close()
    assert "TLS client CA / CRL reloaded" in procs.log_of(proc)


def test_tls_beyond_loopback_with_the_shipped_secret_needs_client_certificates(procs, domain_id, tmp_path, pki):
    config, _ = tls_config(pki, client_ca=False, listen="0.0.0.0")
    (tmp_path / "refused").mkdir()
    proc, _ = start_gateway(procs, domain_id, tmp_path / "refused", config, env={}, wait=False)
    assert proc.wait(timeout=20) != 0
    lines = [l for l in procs.log_of(proc).splitlines() if "error" in l]
    assert len(lines) == 1 and "tls.client_ca" in lines[0] and "0.0.0.0" in lines[0], procs.log_of(proc)
    # With client certificates the shipped secret stays behind them: served.
    proc, _, tls_port = gateway_with_tls(procs, domain_id, tmp_path, pki, client_ca=True, listen="0.0.0.0")
    c = tls_client(tls_port, pki, "alice")
    try:
        assert c.call("CONNECT operator", 10).split(" TOKEN ")[0].endswith("PROFILE operator CONTROL")
    finally:
        c.close()


def test_a_missing_certificate_file_ends_the_start_with_its_name(procs, domain_id, tmp_path, pki):
    config = f"tls:\n  cert: {tmp_path / 'nope.pem'}\n  key: {pki / 'gateway.key'}\n"
    proc, _ = start_gateway(procs, domain_id, tmp_path, config, wait=False)
    assert proc.wait(timeout=20) != 0
    log = procs.log_of(proc)
    assert "nope.pem" in log and "panicked" not in log, log


def test_the_relay_delays_a_tls_session_unread_and_the_certificate_check_stays_end_to_end(procs, domain_id, tmp_path,
                                                                                          pki):
    proc, port, tls_port = gateway_with_tls(procs, domain_id, tmp_path, pki, client_ca=True)
    relay_port, delay_s = free_tcp_port(), 0.4
    config = tmp_path / "relay.yaml"
    config.write_text(f"dds_enabled: false\nuplink: {{ delay_s: {delay_s} }}\ndownlink: {{ delay_s: {delay_s} }}\n"
                      f"rcp: {{ enabled: false }}\n")
    relay = procs.start("delay_relay", "--relay-config", str(config), "--tls-listen", f"127.0.0.1:{relay_port}",
                        "--tls-gateway", f"127.0.0.1:{tls_port}", domain=domain_id)
    wait_listening(procs, relay, relay_port, 20, "the relay's TLS port")
    c = tls_client(relay_port, pki, "alice")
    try:
        # The gateway saw alice's certificate through the relay: the handshake is end to end.
        assert c.greeting.endswith("your certificate is profile operator: CONNECT operator"), c.greeting
        sent = time.monotonic()
        assert c.call("CONNECT operator", 10).split(" TOKEN ")[0].endswith("PROFILE operator CONTROL")
        assert time.monotonic() - sent >= 2 * delay_s
    finally:
        c.close()
    # Without a certificate the gateway refuses it, through the relay too.
    with pytest.raises((ssl.SSLError, ConnectionError, AssertionError)):
        tls_client(relay_port, pki).close()
    assert "KO LINK" not in procs.log_of(relay)
    assert relay.poll() is None and proc.poll() is None


def test_the_hmi_speaks_tls_to_the_gateway_with_its_own_certificate(procs, domain_id, tmp_path, pki):
    from test_hmi_access import Ws, start_hmi, write_config

    certs(pki, "client", "hmi")
    extra = f"  profiles:\n    \"{subject(pki / 'hmi.pem')}\": operator\n"
    config, tls_port = tls_config(pki, client_ca=True)
    config = config.replace("  profiles:\n", extra, 1)
    proc, _ = start_gateway(procs, domain_id, tmp_path, config)
    wait_listening(procs, proc, tls_port, 20, "the TLS port")
    addr = f"127.0.0.1:{tls_port}"
    hmi_config = write_config(tmp_path, addr, addr,
                              gateway_tls=f"{{ ca: {pki / 'ca.pem'}, cert: {pki / 'hmi.pem'}, key: {pki / 'hmi.key'} }}")
    port = free_tcp_port()
    _, token = start_hmi(procs, tmp_path, port, "--hmi-config", hmi_config)
    page = Ws(port, f"Origin: http://127.0.0.1:{port}", f"Authorization: Bearer {token}")
    try:
        assert page.status == 101
        page.until("hello", lambda m: m["type"] == "hello")
        # No secret anywhere: the HMI's certificate is the operator profile's.
        page.send_text('{"type": "connect", "addr": "%s", "profile": "operator", "control": true}' % addr)
        done = page.until("the CONNECT's answer", lambda m: m["type"] == "rcp" and m["dir"] == "in"
                          and "COMMAND" in m["text"])
        assert " COMPLETED SESSION " in done["text"] and done["text"].split(" TOKEN ")[0].endswith("PROFILE operator CONTROL"), done
    finally:
        page.close()
    assert f"subject={subject(pki / 'hmi.pem')}" in procs.log_of(proc)


def test_the_rcp_console_speaks_tls_with_and_without_its_certificate(procs, domain_id, tmp_path, pki):
    from conftest import binary

    proc, _, tls_port = gateway_with_tls(procs, domain_id, tmp_path, pki, client_ca=True)
    base = [str(binary("rcp")), "--tls", "--ca", str(pki / "ca.pem"), f"127.0.0.1:{tls_port}", "--batch",
            "--wait-s", "10"]
    # With alice's certificate: CONNECT needs no secret, and the gateway answers over TLS.
    run = subprocess.run([*base, "--cert", str(pki / "alice.pem"), "--key", str(pki / "alice.key"),
                          "--profile", "operator"], input="SUBSCRIBE PROGRESS\n", capture_output=True, text=True,
                         timeout=60)
    assert run.returncode == 0, run.stderr
    assert "OK COMMAND 1 COMPLETED SESSION" in run.stdout and "OK COMMAND 2 COMPLETED" in run.stdout, run.stdout
    # Without one: the gateway's refusal, in one line.
    run = subprocess.run(base, input="QUERY POSITION\n", capture_output=True, text=True, timeout=60,
                         env={**os.environ, "RUST_BACKTRACE": "1"})
    assert run.returncode != 0
    assert "COMPLETED" not in run.stdout, run.stdout
    # The gateway's alert, or, when the refused client had already sent its line, the reset that closing a socket
    # with unread bytes sends: either way one line saying the connection ended.
    errors = [l for l in run.stderr.splitlines() if l.strip()]
    assert len(errors) == 1 and errors[0].startswith("rcp: "), run.stderr
    assert "CertificateRequired" in errors[0] or "reset" in errors[0].lower(), run.stderr
    assert "panicked" not in run.stderr and "stack backtrace" not in run.stderr, run.stderr
    # A CA that did not sign the gateway's certificate (another CA of the same name): refused by the client.
    other = tmp_path / "other"
    certs(other, "ca")
    run = subprocess.run([str(binary("rcp")), "--tls", "--ca", str(other / "ca.pem"), f"127.0.0.1:{tls_port}",
                          "--batch"], input="", capture_output=True, text=True, timeout=60)
    assert run.returncode == 1 and run.stderr.startswith("rcp: error: TLS with 127.0.0.1:"), run.stderr
    assert "invalid peer certificate" in run.stderr and len(run.stderr.splitlines()) == 1, run.stderr
