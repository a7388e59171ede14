"""A small RCP client for tests: one socket, a reader thread that files every line, and waits with timeouts.

Command ids are assigned by the gateway: the first `OK|KO COMMAND <id>` line with an id not seen before is the
answer to the oldest line sent and not yet answered (replies to a session's lines come in the order sent; motion
progress and notifications refer to ids already known)."""
import re
import socket
import threading
import time

REPLY = re.compile(r"^(OK|KO) COMMAND (\d+)\b ?(.*)$")


class RcpClient:
    def __init__(self, host: str, port: int, timeout: float = 30.0, sock: socket.socket | None = None):
        """Connects to host:port, or takes `sock`, already connected (test_two_hosts.py connects one from
        another network namespace)."""
        self.sock = sock or socket.create_connection((host, port), timeout=timeout)
        self.sock.settimeout(None)
        self.lines: list[tuple[float, str]] = []
        self.cond = threading.Condition()
        self.known_ids: set[int] = set()
        self.pending: list[dict] = []
        self.closed = False
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()
        self.greeting = self.wait_line(lambda l: l.startswith("OK RCP") or l.startswith("KO RCP"), timeout,
                                       "the greeting")

    def _read(self):
        buf = b""
        while True:
            try:
                chunk = self.sock.recv(65536)
            except OSError:
                chunk = b""
            if not chunk:
                with self.cond:
                    self.closed = True
                    self.cond.notify_all()
                return
            buf += chunk
            while b"\n" in buf:
                raw, buf = buf.split(b"\n", 1)
                line = raw.decode("utf-8", "replace").rstrip("\r")
                with self.cond:
                    self.lines.append((time.monotonic(), line))
                    m = REPLY.match(line)
                    if m and int(m.group(2)) not in self.known_ids:
                        self.known_ids.add(int(m.group(2)))
                        if self.pending:
                            self.pending.pop(0)["id"] = int(m.group(2))
                    self.cond.notify_all()

    def send(self, line: str) -> dict:
        """Sends a line; the returned dict gets its `id` when the first answer arrives."""
        ticket = {"line": line, "id": None, "sent": time.monotonic()}
        with self.cond:
            self.pending.append(ticket)
        self.sock.sendall(line.encode() + b"\n")
        return ticket

    def wait_line(self, pred, timeout: float, what: str, since: int = 0) -> str:
        deadline = time.monotonic() + timeout
        with self.cond:
            i = since
            while True:
                while i < len(self.lines):
                    if pred(self.lines[i][1]):
                        return self.lines[i][1]
                    i += 1
                left = deadline - time.monotonic()
                if left <= 0 or self.closed:
                    tail = "\n".join(l for _, l in self.lines[-15:])
                    raise AssertionError(f"no line for {what} within {timeout:.0f}s; last lines:\n{tail}")
                self.cond.wait(left)

    def id_of(self, ticket: dict, timeout: float) -> int:
        deadline = time.monotonic() + timeout
        with self.cond:
            while ticket["id"] is None:
                left = deadline - time.monotonic()
                if left <= 0 or self.closed:
                    raise AssertionError(f"no answer to {ticket['line']!r} within {timeout:.0f}s")
                self.cond.wait(left)
            return ticket["id"]

    def replies(self, cid: int) -> list[str]:
        with self.cond:
            return [l for _, l in self.lines if (m := REPLY.match(l)) and int(m.group(2)) == cid]

    def wait_reply(self, ticket: dict, pred, timeout: float, what: str) -> str:
        cid = self.id_of(ticket, timeout)
        return self.wait_line(lambda l: (m := REPLY.match(l)) is not None and int(m.group(2)) == cid and pred(l),
                              timeout, f"{what} (command {cid}: {ticket['line']})")

    def call(self, line: str, timeout: float) -> str:
        """An immediate command: its one answer."""
        t = self.send(line)
        return self.wait_reply(t, lambda l: True, timeout, "an answer")

    def motion(self, line: str, timeout: float) -> tuple[int, str]:
        """A motion: waits for its last answer (COMPLETED, KO or INTERRUPTEDBY)."""
        t = self.send(line)
        last = self.wait_reply(t, lambda l: l.startswith("KO") or " COMPLETED" in l or "INTERRUPTEDBY" in l, timeout,
                               "the end of the motion")
        return t["id"], last

    def all_lines(self) -> list[str]:
        with self.cond:
            return [l for _, l in self.lines]

    def close(self):
        try:
            self.sock.close()
        except OSError:
            pass
