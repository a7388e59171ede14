"""Resumable sessions (issue 16, item 3), against the whole stack under `rcp_launch` in real time with the relay's
3 s each way: a socket closed mid-walk loses nothing. The walk goes on while nobody is connected, the session
keeps control, and `CONNECT ... RESUME <token>` on a new connection gets the walk's COMPLETED (with its client
tag) that the gateway kept; `CONTROL TAKE` from another operator moves the lock and the holder is told; and the
terminal client `rcp`, interactive or running a script, resumes by itself when the relay dies under it."""
import os
import re
import signal
import socket
import subprocess
import time

from conftest import binary, wait_for
from rcp_client import RcpClient
from test_command_control import DELAY_S, stack, tagged  # noqa: F401  (stack: a fixture)
from test_mission import SECRET, pids_of

TOKEN = re.compile(r" TOKEN ([0-9a-f]{32})\b")


def drop(c: RcpClient):
    """Ends the client's TCP connection at once (RST), as a link that fails does."""
    c.sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, b"\x01\x00\x00\x00\x00\x00\x00\x00")
    try:
        c.sock.shutdown(socket.SHUT_RDWR)
    except OSError:
        pass
    c.close()


def test_a_socket_closed_mid_walk_resumes_and_gets_the_walks_completed(stack):
    truth = stack["truth"]
    rtt = 2 * DELAY_S
    c = RcpClient("127.0.0.1", stack["relay_port"])
    other = None
    r = None
    x0, _ = truth.xy()
    try:
        # Long enough (about 10 s) to end after the gateway sees the drop, which the relay delays by 3 s too: a
        # line written to the old connection before that would be lost with it (docs/rcp-protocol.md).
        for line in (f"CONNECT operator {SECRET} #c", "CONTROL BEGIN #cb", "MOVE WALKING FORWARD 8 STEPS #walk"):
            c.sock.sendall(line.encode() + b"\n")
        answer = tagged(c, "c", lambda l: True, 2 * rtt, "CONNECT")
        session = re.search(r"COMPLETED SESSION (\d+) ", answer).group(1)
        token = TOKEN.search(answer).group(1)
        tagged(c, "walk", lambda l: " STARTED" in l, 3 * rtt, "the walk started")
        drop(c)

        # Nobody is connected: the walk goes on to its end, by the simulator's truth.
        def still_after_walking():
            a, _ = truth.xy()
            time.sleep(0.5)
            b, _ = truth.xy()
            return b - x0 > 0.2 and abs(b - a) < 0.002

        wait_for(still_after_walking, 60, "the walk ending with nobody connected")

        # Another operator may not take the lock the dropped session keeps, but CONTROL BEGIN says why.
        other = RcpClient("127.0.0.1", stack["gateway_port"])
        assert other.call(f"CONNECT operator {SECRET}", 10).split(" TOKEN ")[0].endswith("PROFILE operator CONTROL")
        locked = other.call("CONTROL BEGIN", 10)
        assert re.search(rf"KO COMMAND \d+ LOCKED session {session} holds control; its connection dropped", locked), locked

        r = RcpClient("127.0.0.1", stack["relay_port"])
        r.sock.sendall(f"CONNECT operator {SECRET} RESUME {token} #r\n".encode())
        resumed = tagged(r, "r", lambda l: True, 2 * rtt, "the resume")
        m = re.match(rf"^OK COMMAND \d+ COMPLETED SESSION {session} PROFILE operator CONTROL TOKEN ([0-9a-f]{{32}}) RESUMED (\d+) #r$", resumed)
        assert m, resumed
        assert m.group(1) != token, "each resume gives a new token"
        assert int(m.group(2)) >= 1, resumed
        done = tagged(r, "walk", lambda l: " COMPLETED" in l, 2 * rtt, "the walk's COMPLETED, kept while dropped")
        assert re.match(r"^OK COMMAND \d+ COMPLETED( AT \S+ \S+ \S+)? #walk$", done), done
        lines = r.all_lines()
        assert lines.index(done) == lines.index(resumed) + 1 or int(m.group(2)) > 1, lines

        # The used token resumes nothing.
        late = RcpClient("127.0.0.1", stack["gateway_port"])
        try:
            refused = late.call(f"CONNECT operator {SECRET} RESUME {token}", 10)
            assert re.match(r"^KO COMMAND \d+ UNKNOWN_SESSION ", refused), refused
        finally:
            late.close()

        # The session still holds control, until another operator takes it.
        taken = other.call("CONTROL TAKE", 10)
        assert taken.endswith(f"COMPLETED TAKEN FROM {session}"), taken
        notice = r.wait_line(lambda l: l.startswith("NOTIFY CONTROL TAKEN BY "), 2 * rtt + 5, "the holder told")
        other_session = re.search(r"session (\d+)", other.greeting).group(1)
        assert notice == f"NOTIFY CONTROL TAKEN BY {other_session} operator", notice
        r.sock.sendall(b"MOVE HEAD LEFT 5 DEGREES #h\n")
        assert " LOCKED " in tagged(r, "h", lambda l: True, 2 * rtt, "the old holder's motion refused")
    finally:
        for client in (c, other, r):
            if client is not None:
                client.close()



def tmux(*args: str) -> str:
    return subprocess.run(["tmux", *args], check=True, capture_output=True, text=True).stdout


def test_the_terminal_client_resumes_by_itself_when_the_relay_dies(stack, tmp_path):
    """`rcp` in a real terminal (tmux), through the relay's delayed port: the relay is killed mid-walk (the
    launcher restarts it), both its connections drop, and `rcp` reconnects and resumes on its own; the walk's
    COMPLETED comes on the new connection."""
    secret = tmp_path / "operator.secret"
    secret.write_text(SECRET + "\n")
    session = f"rcp-resume-{os.getpid()}"
    cmd = " ".join([str(binary("rcp")), f"127.0.0.1:{stack['relay_port']}", "--interactive", "--profile", "operator",
                    "--secret-file", str(secret), "--control", "--colour", "never",
                    "--history", str(tmp_path / "history")])
    tmux("new-session", "-d", "-s", session, "-x", "200", "-y", "50", cmd)
    try:
        def pane() -> str:
            return tmux("capture-pane", "-p", "-J", "-S", "-200", "-t", session)

        wait_for(lambda: " COMPLETED SESSION " in pane() and "rcp>" in pane(), 30, "rcp connected")
        tmux("send-keys", "-t", session, "-l", "MOVE WALKING FORWARD 8 STEPS #walk")
        tmux("send-keys", "-t", session, "Enter")
        wait_for(lambda: "STARTED #walk" in pane(), 30, "the walk started")
        launcher_log = stack["procs"].log_of(stack["launcher"])
        relay = pids_of(launcher_log, "delay_relay")[-1]
        os.kill(relay, signal.SIGKILL)
        wait_for(lambda: "resuming the session" in pane(), 15, "rcp noticing the drop")
        wait_for(lambda: re.search(r"RESUMED \d+", pane()), 60, "the session resumed")
        wait_for(lambda: re.search(r"COMPLETED( AT \S+ \S+ \S+)? #walk", pane()), 60, "the walk's COMPLETED")
        text = pane()
        # Neither the secret nor a token is shown (the console keeps the token for the resume).
        assert SECRET not in text and not re.search(r"[0-9a-f]{32}", text) and "TOKEN ***" in text, text
        # Still in control on the resumed session: a motion is queued, not LOCKED.
        tmux("send-keys", "-t", session, "-l", "MOVE HEAD LEFT 5 DEGREES #h")
        tmux("send-keys", "-t", session, "Enter")
        wait_for(lambda: re.search(r"OK COMMAND \d+ (QUEUED|STARTED|COMPLETED) #h", pane()), 30, "the head motion accepted")
        tmux("send-keys", "-t", session, "-l", "/quit")
        tmux("send-keys", "-t", session, "Enter")
    finally:
        subprocess.run(["tmux", "kill-session", "-t", session], capture_output=True)


def test_a_script_resumes_when_the_relay_dies_and_runs_to_its_end(stack, tmp_path):
    """`rcp --script` through the relay: the relay is killed while the script's walk runs; the script resumes its
    session, gets the walk's COMPLETED, runs its last line and exits 0."""
    secret = tmp_path / "operator.secret"
    secret.write_text(SECRET + "\n")
    script = tmp_path / "walk.rcp"
    script.write_text("MOVE WALKING FORWARD 8 STEPS\nQUERY POSITION\n")
    p = subprocess.Popen([str(binary("rcp")), f"127.0.0.1:{stack['relay_port']}", "--profile", "operator",
                          "--secret-file", str(secret), "--control", "--script", str(script), "--colour", "never"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, stdin=subprocess.DEVNULL)
    try:
        out = []
        deadline = time.monotonic() + 60
        while not any(re.match(r"^OK COMMAND \d+ STARTED$", l) for l in out):
            assert time.monotonic() < deadline and p.poll() is None, out
            out.append(p.stdout.readline().rstrip("\n"))
        relay = pids_of(stack["procs"].log_of(stack["launcher"]), "delay_relay")[-1]
        os.kill(relay, signal.SIGKILL)
        rest, err = p.communicate(timeout=120)
        out += rest.splitlines()
        assert p.returncode == 0, (out, err)
        text = "\n".join(out)
        assert "resuming the session" in text and re.search(r"TOKEN \*\*\* RESUMED \d+ #resume", text), text
        walk = next(m.group(1) for l in out if (m := re.match(r"^OK COMMAND (\d+) STARTED$", l)))
        assert re.search(rf"^OK COMMAND {walk} COMPLETED( AT \S+ \S+ \S+)?$", text, flags=re.M), text
        assert re.search(r"^OK COMMAND \d+ COMPLETED POSITION ", text, flags=re.M), text
        assert SECRET not in text + err and not re.search(r"[0-9a-f]{32}", text), text
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
