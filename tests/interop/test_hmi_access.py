"""Who may use rcp_hmi (issue 15, item 1), against the real binary with raw sockets: a WebSocket from a foreign
Origin gets 403, one without the token 401, the page's own origin with the token 101; the URL logged at start
opens the page (the cookie it sets is HttpOnly and SameSite=Strict); every answer carries the CSP; a connect to an
address that is not one of the configured gateways is refused with a message and nothing is dialled; one page
more than max_connections gets 503; the token from --token-file or RCP_HMI_TOKEN; the operator secret held by
the HMI reaches the gateway without the page knowing it.

A tiny WebSocket client is written out here (RFC 6455 framing): the handshake's status line and headers are
what these tests are about, and no client library shows them as they are.
"""
import base64
import json
import os
import re
import socket
import struct
import threading

import pytest
from conftest import free_tcp_port, wait_for

URL = re.compile(r"http://127\.0\.0\.1:(\d+)/\?token=(\S+)")
LIMIT_S = 10.0


def write_config(tmp, gateway: str, direct: str, **extra) -> str:
    lines = [f"gateway: {gateway}", f"gateway_direct: {direct}"] + [f"{k}: {v}" for k, v in extra.items()]
    path = tmp / "hmi.yaml"
    path.write_text("\n".join(lines) + "\n")
    return str(path)


def start_hmi(procs, tmp, port: int, *args: str, env: dict | None = None):
    """Starts rcp_hmi without DDS and returns it once it logged the URL to open, with that URL's token."""
    p = procs.start("rcp_hmi", "--no-telemetry", "--listen", f"127.0.0.1:{port}", *args, env=env)
    m = wait_for(lambda: URL.search(procs.log_of(p)) or p.poll() is not None, LIMIT_S, "rcp_hmi's URL line")
    assert p.poll() is None, procs.log_of(p)
    assert int(m.group(1)) == port
    return p, m.group(2)


def http(port: int, request: str) -> bytes:
    """Sends one raw request (lines joined with CRLF) and reads the answer until the server closes."""
    with socket.create_connection(("127.0.0.1", port), timeout=LIMIT_S) as s:
        s.sendall(request.encode())
        out = b""
        while chunk := s.recv(65536):
            out += chunk
    return out


def get(port: int, path: str, *headers: str) -> tuple[int, dict, str]:
    req = "\r\n".join([f"GET {path} HTTP/1.1", f"Host: 127.0.0.1:{port}", "Connection: close", *headers, "", ""])
    head, _, body = http(port, req).partition(b"\r\n\r\n")
    status_line, *header_lines = head.decode().split("\r\n")
    hdrs = {}
    for line in header_lines:
        k, _, v = line.partition(":")
        hdrs.setdefault(k.strip().lower(), []).append(v.strip())
    return int(status_line.split()[1]), hdrs, body.decode(errors="replace")


class Ws:
    """A WebSocket client over a plain socket: handshake with chosen headers, masked text frames out, frames in."""

    def __init__(self, port: int, *headers: str):
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=LIMIT_S)
        key = base64.b64encode(os.urandom(16)).decode()
        req = "\r\n".join([f"GET /ws HTTP/1.1", f"Host: 127.0.0.1:{port}", "Upgrade: websocket", "Connection: Upgrade",
                           f"Sec-WebSocket-Key: {key}", "Sec-WebSocket-Version: 13", *headers, "", ""])
        self.sock.sendall(req.encode())
        self.buf = b""
        while b"\r\n\r\n" not in self.buf:
            chunk = self.sock.recv(65536)
            if not chunk:
                break
            self.buf += chunk
        head, _, self.buf = self.buf.partition(b"\r\n\r\n")
        self.status = int(head.split(b" ")[1])

    def _read(self, n: int) -> bytes:
        while len(self.buf) < n:
            chunk = self.sock.recv(65536)
            if not chunk:
                raise ConnectionError("socket closed")
            self.buf += chunk
        out, self.buf = self.buf[:n], self.buf[n:]
        return out

    def send_text(self, text: str):
        payload = text.encode()
        mask = os.urandom(4)
        n = len(payload)
        head = bytes([0x81]) + (bytes([0x80 | n]) if n < 126 else bytes([0x80 | 126]) + struct.pack("!H", n))
        self.sock.sendall(head + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(payload)))

    def recv(self) -> tuple[int, bytes]:
        b0, b1 = self._read(2)
        n = b1 & 0x7F
        if n == 126:
            n = struct.unpack("!H", self._read(2))[0]
        elif n == 127:
            n = struct.unpack("!Q", self._read(8))[0]
        return b0 & 0x0F, self._read(n)

    def until(self, what: str, pred) -> dict:
        while True:
            try:
                op, payload = self.recv()
            except socket.timeout:
                raise AssertionError(f"never got {what}")
            if op == 8:
                raise AssertionError(f"socket closed before {what}")
            if op == 1:
                m = json.loads(payload)
                if pred(m):
                    return m

    def close(self):
        self.sock.close()


class FakeGateway:
    """A listener standing in for a gateway: records each connection's first lines (without the client tag the
    HMI ends them with; the answers repeat it, as the gateway's do)."""

    def __init__(self):
        self.sock = socket.create_server(("127.0.0.1", 0))
        self.addr = f"127.0.0.1:{self.sock.getsockname()[1]}"
        self.lines: list[str] = []
        self.accepted = 0
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            self.accepted += 1
            conn.sendall(b"OK RCP 1.0 rcp_gateway ready, session 1\n")
            with conn, conn.makefile("r") as f:
                for i, line in enumerate(f, start=1):
                    text, _, tag = line.rstrip("\n").rpartition(" #")
                    if not text:
                        text, tag = line.rstrip("\n"), ""
                    self.lines.append(text)
                    suffix = f" #{tag}" if tag else ""
                    conn.sendall(f"OK COMMAND {i} COMPLETED{suffix}\n".encode())

    def close(self):
        self.sock.close()


@pytest.fixture
def gateways():
    gw, direct, elsewhere = FakeGateway(), FakeGateway(), FakeGateway()
    yield gw, direct, elsewhere
    for g in (gw, direct, elsewhere):
        g.close()


def test_origin_token_gateways_and_limits(procs, tmp_path, gateways):
    gw, direct, elsewhere = gateways
    port = free_tcp_port()
    config = write_config(tmp_path, gw.addr, direct.addr, max_connections=2)
    _, token = start_hmi(procs, tmp_path, port, "--hmi-config", config)
    own = f"Origin: http://127.0.0.1:{port}"
    cookie = f"Cookie: rcp_hmi_token_{port}={token}"

    # The page: 401 without the token, saying what to open; the logged URL sets the cookie and drops the token
    # from the address; with the cookie, the page, and on every answer the CSP and no framing.
    status, hdrs, body = get(port, "/")
    assert status == 401 and "Open the URL rcp_hmi logged" in body and token not in body, body
    status, hdrs, _ = get(port, f"/?token={token}")
    assert status == 303 and hdrs["location"] == ["/"], hdrs
    assert hdrs["set-cookie"] == [f"rcp_hmi_token_{port}={token}; Path=/; HttpOnly; SameSite=Strict"], hdrs
    status, hdrs, body = get(port, "/", cookie)
    assert status == 200 and "HOAP-3 teleoperation" in body
    csp = hdrs["content-security-policy"][0]
    assert csp.startswith("default-src 'self';") and "frame-ancestors 'none'" in csp, csp
    assert f"connect-src 'self' ws://127.0.0.1:{port} ws://localhost:{port};" in csp, csp
    assert hdrs["x-frame-options"] == ["DENY"]
    assert get(port, "/", f"Authorization: Bearer {token}")[0] == 200

    # The WebSocket: a foreign origin 403 even with the token, no token 401, both right 101.
    for headers, want in [(("Origin: https://evil.example", cookie), 403), ((cookie,), 403), ((own,), 401),
                          ((own, f"Cookie: rcp_hmi_token_{port}={token[:-1]}x"), 401),
                          ((f"Origin: http://localhost:{port}", cookie), 101)]:
        ws = Ws(port, *headers)
        assert ws.status == want, (headers, ws.status)
        ws.close()
    page = Ws(port, own, cookie)
    assert page.status == 101
    hello = page.until("hello", lambda m: m["type"] == "hello")
    assert [g["addr"] for g in hello["gateways"]] == [gw.addr, direct.addr] and hello["secret_held"] is False

    # Only the configured gateways are reached.
    page.send_text(json.dumps({"type": "connect", "addr": elsewhere.addr, "profile": "operator", "secret": "hoap3",
                               "control": True}))
    err = page.until("the refusal", lambda m: m["type"] == "error")
    assert err["text"].startswith(f"refused: {elsewhere.addr} is not a gateway address of this HMI; it connects only "
                                  f"to {gw.addr} and {direct.addr}"), err
    page.send_text(json.dumps({"type": "connect", "addr": direct.addr, "profile": "operator", "secret": "hoap3"}))
    page.until("the direct session", lambda m: m["type"] == "cmd" and m["state"] == "COMPLETED")
    assert elsewhere.accepted == 0 and direct.lines == ["CONNECT operator hoap3"]

    # max_connections: 2 pages, a third is refused.
    second = Ws(port, own, cookie)
    assert second.status == 101
    third = Ws(port, own, cookie)
    assert third.status == 503, third.status
    for w in (page, second, third):
        w.close()


def test_token_from_file_or_environment_and_the_held_secret(procs, tmp_path, gateways):
    gw, direct, _ = gateways
    config = write_config(tmp_path, gw.addr, direct.addr)
    token_file = tmp_path / "token"
    token_file.write_text("from-a-file-0123456789\n")
    port = free_tcp_port()
    _, token = start_hmi(procs, tmp_path, port, "--hmi-config", config, "--token-file", str(token_file),
                         env={"RCP_HMI_TOKEN": "from-the-env-0123456789"})
    assert token == "from-a-file-0123456789"

    port = free_tcp_port()
    _, token = start_hmi(procs, tmp_path, port, "--hmi-config", config,
                         env={"RCP_HMI_TOKEN": "from-the-env-0123456789", "RCP_HMI_SECRET": "held-secret"})
    assert token == "from-the-env-0123456789"
    page = Ws(port, f"Origin: http://127.0.0.1:{port}", f"Authorization: Bearer {token}")
    assert page.status == 101
    assert page.until("hello", lambda m: m["type"] == "hello")["secret_held"] is True
    page.send_text(json.dumps({"type": "connect", "addr": gw.addr, "profile": "operator"}))
    shown = page.until("the CONNECT line", lambda m: m["type"] == "rcp" and m["dir"] == "out")
    assert shown["text"] == "CONNECT operator ***"
    wait_for(lambda: gw.lines, LIMIT_S, "the gateway's CONNECT")
    assert gw.lines == ["CONNECT operator held-secret"]
    page.close()

    # A token too short to be one is refused at start, with the reason.
    bad = procs.start("rcp_hmi", "--no-telemetry", "--listen", f"127.0.0.1:{free_tcp_port()}", "--hmi-config", config,
                      env={"RCP_HMI_TOKEN": "short"})
    assert bad.wait(timeout=LIMIT_S) != 0
    assert "RCP_HMI_TOKEN" in procs.log_of(bad) and "16 to 256 characters" in procs.log_of(bad), procs.log_of(bad)
