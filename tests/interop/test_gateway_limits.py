"""rcp_gateway's limits on every connection (issue 15), against the real binary: the refusal to serve the shipped
secret beyond loopback, secrets from a file, no secret in --print-default-config, the auth deadline, bad secrets
closing a session and delaying the address, idle unauthenticated sockets and observers that cannot keep an operator
out, an
observer's flood that neither delays the operator's DIRECT STOP nor makes its SET time out, and CONNECT lines
redacted on /rcp/transcript as the recorder's bag holds it, with each session's peer address."""
import os
import socket
import subprocess
import threading
import time

from conftest import binary, free_tcp_port, wait_for, wait_listening
from mcap_ros2.decoder import DecoderFactory
from rcp_client import RcpClient
from test_recorder import bag_dir, mcap_messages, start_recorder, stop

SECRET = "moon-limits"         # given through RCP_GATEWAY_SECRET_OPERATOR
STOP_BOUND_S = 0.100           # the bound on a DIRECT STOP answer, whatever else is queued


def start_gateway(procs, domain, tmp_path, config: str = "", *, listen="127.0.0.1", env=None, wait=True):
    path = tmp_path / "gateway.yaml"
    path.write_text("robot_timeout_s: 2.0\ncancel_timeout_s: 5.0\n" + config)
    port = free_tcp_port()
    proc = procs.start("rcp_gateway", "--listen", f"{listen}:{port}", "--gateway-config", str(path), domain=domain,
                       env={"RCP_GATEWAY_SECRET_OPERATOR": SECRET} if env is None else env)
    if wait:
        wait_listening(procs, proc, port, 20, f"rcp_gateway accepting on port {port}")
    return proc, port


def operator(port, secret=SECRET) -> RcpClient:
    c = RcpClient("127.0.0.1", port)
    assert c.call(f"CONNECT operator {secret}", 10).split(" TOKEN ")[0].endswith("PROFILE operator CONTROL")
    assert c.call("CONTROL BEGIN", 10).endswith("COMPLETED")
    return c


def wait_closed(c: RcpClient, timeout: float, what: str):
    with c.cond:
        deadline = time.monotonic() + timeout
        while not c.closed:
            left = deadline - time.monotonic()
            assert left > 0, f"{what}: the connection is still open; last lines {c.all_lines()[-5:]}"
            c.cond.wait(left)


def test_the_shipped_secret_is_refused_beyond_loopback_with_one_line_naming_the_setting(procs, domain_id, tmp_path):
    proc, _ = start_gateway(procs, domain_id, tmp_path, listen="0.0.0.0", env={}, wait=False)
    assert proc.wait(timeout=20) != 0
    lines = [l for l in procs.log_of(proc).splitlines() if "error" in l]
    assert len(lines) == 1, procs.log_of(proc)
    assert "profiles.operator.secret_file" in lines[0] and "RCP_GATEWAY_SECRET_OPERATOR" in lines[0], lines[0]
    assert "0.0.0.0" in lines[0] and "node up" not in procs.log_of(proc), procs.log_of(proc)


def test_a_secret_from_a_file_may_be_served_beyond_loopback(procs, domain_id, tmp_path):
    (tmp_path / "operator.secret").write_text("file-secret\n")
    config = "profiles:\n  operator: { secret_file: operator.secret, may_control: true }\n  observer: { secret: null }\n"
    _, port = start_gateway(procs, domain_id, tmp_path, config, listen="0.0.0.0", env={})
    c = RcpClient("127.0.0.1", port)
    try:
        assert " BAD_SECRET " in c.call("CONNECT operator hoap3", 10)
        assert c.call("CONNECT operator file-secret", 10).split(" TOKEN ")[0].endswith("PROFILE operator CONTROL")
    finally:
        c.close()


def test_print_default_config_shows_no_secret(tmp_path):
    (tmp_path / "operator.secret").write_text("from-a-file\n")
    (tmp_path / "gateway.yaml").write_text("profiles:\n  operator: { secret_file: operator.secret, may_control: true }\n")
    for args, env in (([], {"RCP_GATEWAY_SECRET_OPERATOR": SECRET}),
                      (["--gateway-config", str(tmp_path / "gateway.yaml")], {})):
        out = subprocess.run([str(binary("rcp_gateway")), *args, "--print-default-config"], capture_output=True,
                             text=True, timeout=30, env={**os.environ, **env}, check=True).stdout
        assert "secret: '***'" in out, out
        assert SECRET not in out and "from-a-file" not in out and "hoap3" not in out, out


def test_a_session_that_does_not_authenticate_in_time_is_closed_with_a_ko_line(procs, domain_id, tmp_path):
    _, port = start_gateway(procs, domain_id, tmp_path, "auth_timeout_s: 1.0\n")
    c = RcpClient("127.0.0.1", port)
    t0 = time.monotonic()
    try:
        line = c.wait_line(lambda l: l.startswith("KO RCP "), 10, "the auth timeout")
        assert line == "KO RCP NOT_CONNECTED no CONNECT within 1 s; closing", line
        wait_closed(c, 5, "after the auth timeout")
        assert 0.9 < time.monotonic() - t0 < 5
    finally:
        c.close()


def test_three_bad_secrets_close_the_session_and_the_address_is_then_delayed_and_logged(procs, domain_id, tmp_path):
    proc, port = start_gateway(procs, domain_id, tmp_path, "bad_secret_delay_s: 0.5\nbad_secret_max_delay_s: 2.0\n")
    c = RcpClient("127.0.0.1", port)
    try:
        tickets = [c.send(f"CONNECT operator guess{i}") for i in range(4)]
        for t in tickets[:3]:
            assert " BAD_SECRET " in c.wait_reply(t, lambda l: True, 10, "a bad secret")
        c.wait_line(lambda l: l == "KO RCP BAD_SECRET 3 wrong secrets; closing", 10, "the close")
        wait_closed(c, 5, "after 3 bad secrets")
        assert tickets[3]["id"] is None, "the fourth line is never answered: the session is gone"
    finally:
        c.close()
    # The same address again: its next guess waits 0.5 s (then 1 s), and the gateway says who at WARN.
    c = RcpClient("127.0.0.1", port)
    try:
        for expected in (0.5, 1.0):
            t0 = time.monotonic()
            assert " BAD_SECRET " in c.call("CONNECT operator guess", 10)
            elapsed = time.monotonic() - t0
            assert expected - 0.05 < elapsed < expected + 1.0, (expected, elapsed)
        log = procs.log_of(proc)
        warns = [l for l in log.splitlines() if "WARN" in l and "127.0.0.1" in l]
        assert any("wrong secret" in l for l in warns) and any("delay" in l for l in warns), log[-3000:]
        assert "guess" not in log, "no secret in the log"
        # A right secret still gets in (after its turn) and forgives the address.
        assert c.call(f"CONNECT operator {SECRET}", 10).split(" TOKEN ")[0].endswith("PROFILE operator CONTROL")
    finally:
        c.close()


def test_idle_unauthenticated_sockets_do_not_keep_an_operator_out(procs, domain_id, tmp_path):
    _, port = start_gateway(procs, domain_id, tmp_path, "max_sessions: 64\n")
    idle = []
    try:
        for _ in range(64):
            s = socket.create_connection(("127.0.0.1", port), timeout=10)
            idle.append(s)
        # Each got its greeting (beyond half the slots each new one pushed the oldest out, which was told why),
        # or, for one that came while the slots of those pushed out (and of the fixture's probe) were still being
        # freed, the session-limit refusal.
        greeted = 0
        for s in idle[1:]:
            s.settimeout(10)
            first = s.recv(4096)
            assert first.startswith((b"OK RCP", b"KO RCP UNAVAILABLE the gateway already serves")), first
            greeted += first.startswith(b"OK RCP")
        assert greeted >= 60, greeted
        idle[0].settimeout(10)
        said = b""
        while chunk := idle[0].recv(4096):
            said += chunk
        lines = said.decode().splitlines()
        assert lines[0].startswith("OK RCP") and lines[1].startswith(
            "KO RCP UNAVAILABLE 32 connections are waiting for CONNECT"), lines
        c = operator(port)
        c.close()
    finally:
        for s in idle:
            s.close()


def test_observers_and_idle_sockets_together_do_not_keep_an_operator_out(procs, domain_id, tmp_path):
    """The observer profile needs no secret: anyone may connect as one. A quarter of the slots is theirs at most,
    half may wait for CONNECT, and the last quarter is left to a session with a secret."""
    _, port = start_gateway(procs, domain_id, tmp_path, "max_sessions: 16\n")
    observers, idle = [], []
    try:
        for _ in range(4):
            o = RcpClient("127.0.0.1", port)
            assert "PROFILE observer QUERY" in o.call("CONNECT observer", 10)
            observers.append(o)
        fifth = RcpClient("127.0.0.1", port)
        refused = fifth.call("CONNECT observer", 10)
        assert refused.startswith("KO COMMAND") and " UNAVAILABLE 4 sessions of profiles without a secret" in refused, refused
        idle.append(fifth)
        for _ in range(7):
            idle.append(socket.create_connection(("127.0.0.1", port), timeout=10))
        # 4 observers and 8 sessions waiting for CONNECT: the operator still gets in, and may take control.
        c = operator(port)
        c.close()
        # An observer that leaves makes room for another (shut down first: the client's reader thread would
        # otherwise keep the socket open).
        gone = observers.pop()
        gone.sock.shutdown(socket.SHUT_RDWR)
        gone.close()

        def next_observer():
            o = RcpClient("127.0.0.1", port)
            observers.append(o)
            return "PROFILE observer QUERY" in o.call("CONNECT observer", 10)
        wait_for(next_observer, 10, "a freed observer slot")
    finally:
        for o in observers:
            o.close()
        for s in idle:
            s.close()


def test_an_observers_flood_delays_neither_the_operators_direct_stop_nor_its_set(procs, domain_id, tmp_path):
    # The planners run, as in a mission: a STOP cancels on their action servers (one that is not running costs
    # the gateway a wait for its cancel service, longer than the bound).
    for name in ("joint_state_sim", "gait_planner", "arm_planner"):
        procs.start(name, domain=domain_id)
    _, port = start_gateway(procs, domain_id, tmp_path)
    op = operator(port)
    # The parameter service answers first: the SET below then measures the flood, not discovery.
    deadline = time.monotonic() + 30
    while " COMPLETED PARAM camera_range " not in op.call("QUERY PARAM camera_range", 10):
        assert time.monotonic() < deadline, "the simulator's parameters never answered"
        time.sleep(0.2)
    # Before the flood, a STOP within the bound (every cancel service matched, joint states flowing).
    stop_latency = []
    deadline = time.monotonic() + 30
    while True:
        t0 = time.monotonic()
        answer = op.call("DIRECT STOP", 10)
        stop_latency.append(time.monotonic() - t0)
        if answer.endswith("COMPLETED") and stop_latency[-1] < STOP_BOUND_S:
            break
        assert time.monotonic() < deadline, f"no DIRECT STOP within the bound before the flood: {answer}, " \
                                            f"{[round(x * 1000) for x in stop_latency]} ms"
        time.sleep(0.5)
    observer = RcpClient("127.0.0.1", port)
    assert observer.call("CONNECT observer", 10).split(" TOKEN ")[0].endswith("PROFILE observer QUERY")
    flood = b"QUERY PARAM camera_range\n" * 5000
    sender = threading.Thread(target=lambda: observer.sock.sendall(flood), daemon=True)
    sender.start()
    try:
        observer.wait_line(lambda l: " BUSY " in l, 20, "the flood reaching its in-flight limit")
        during = []
        for _ in range(5):
            t0 = time.monotonic()
            answer = op.call("DIRECT STOP", 10)
            elapsed = time.monotonic() - t0
            during.append(round(elapsed * 1000))
            assert answer.endswith("COMPLETED"), answer
            assert elapsed < STOP_BOUND_S, f"DIRECT STOP answered after {elapsed * 1000:.0f} ms during the flood " \
                                           f"(before it: {round(stop_latency[-1] * 1000)} ms)"
            t0 = time.monotonic()
            answer = op.call("SET camera_range 2.5", 10)
            assert answer.endswith("COMPLETED PARAM camera_range 2.5"), answer
            assert time.monotonic() - t0 < 2.0, f"SET took {time.monotonic() - t0:.2f} s during the flood"
            time.sleep(0.1)
        print(f"DIRECT STOP: {round(stop_latency[-1] * 1000)} ms before the flood, {during} ms during it")
        assert not observer.closed, "the observer is slowed, not dropped"
        answered = [l for l in observer.all_lines() if l.startswith(("OK COMMAND", "KO COMMAND"))]
        assert any(" COMPLETED PARAM camera_range " in l for l in answered[1:]), answered[:5]
    finally:
        observer.close()
        op.close()


def test_connect_lines_are_redacted_on_the_transcript_whatever_their_shape(procs, domain_id, tmp_path):
    out = tmp_path / "bags"
    out.mkdir()
    proc, port = start_gateway(procs, domain_id, tmp_path)
    recorder = start_recorder(procs, domain_id, out)
    # The recorder has matched the gateway's transcript once it marks a session from it.
    deadline = time.monotonic() + 60
    while "RCP session boundary" not in procs.log_of(recorder):
        assert time.monotonic() < deadline, procs.log_of(recorder)[-2000:]
        c = RcpClient("127.0.0.1", port)
        c.call("CONNECT observer", 10)
        c.call("DISCONNECT", 10)
        c.close()
        time.sleep(0.5)
    # Two bad secrets, the right one, then shapes answered ALREADY_CONNECTED or refused by the parser: one
    # session, never closed by a third BAD_SECRET.
    typed = [
        ("connect operator s3cr3t-a", "connect operator ***"),
        ("  CONNECT   operator \t s3cr3t-b  ", "CONNECT operator ***"),
        (f"CONNECT operator {SECRET}", "CONNECT operator ***"),
        ("CONECT operator s3cr3t-c", "CONECT operator ***"),
        ("CONNECT operator s3cr3t-d RESUME t0k3n", "CONNECT operator *** RESUME ***"),
        ("DIRECT CONNECT operator s3cr3t-e", "DIRECT CONNECT operator ***"),
    ]
    c = RcpClient("127.0.0.1", port)
    tokens = []
    try:
        for line, _ in typed:
            answer = c.call(line, 10)
            if " TOKEN " in answer:
                tokens.append(answer.split(" TOKEN ")[1].split()[0])
        c.call("QUERY POSITION", 10)
    finally:
        c.close()
    # The session's token resumes it on a new connection; neither token is written down.
    assert len(tokens) == 1, tokens
    r = RcpClient("127.0.0.1", port)
    try:
        resumed = r.call(f"CONNECT operator {SECRET} RESUME {tokens[0]}", 10)
        assert " RESUMED " in resumed, resumed
        tokens.append(resumed.split(" TOKEN ")[1].split()[0])
        r.call("DISCONNECT", 10)
    finally:
        r.close()
    time.sleep(1.0)  # the transcript's last lines on their way to the recorder: a window, not a condition
    assert stop(recorder) == 0
    texts = []
    factory = DecoderFactory()
    for schema, channel, message in mcap_messages(bag_dir(out)):
        if channel.topic == "/rcp/transcript":
            texts.append(factory.decoder_for(channel.message_encoding, schema)(message.data).text)
    assert "QUERY POSITION" in texts, texts[-20:]
    assert not [t for t in texts if "s3cr3t" in t or "t0k3n" in t or SECRET in t or any(k in t for k in tokens)], texts
    assert sum("PROFILE operator CONTROL TOKEN *** " in f"{t} " for t in texts) == 2, [t for t in texts if "TOKEN" in t]
    for _, recorded in typed:
        assert recorded in texts, (recorded, texts)
    assert any(t.startswith("<connection from 127.0.0.1:") for t in texts), texts[:10]
    assert proc.poll() is None


def test_a_gateway_alone_accepts_at_once_and_names_the_nodes_that_are_not_running(procs, domain_id, tmp_path):
    started = time.monotonic()
    proc, port = start_gateway(procs, domain_id, tmp_path, wait=False)
    wait_listening(procs, proc, port, 20, "rcp_gateway accepting")
    accepting = time.monotonic() - started
    c = operator(port)
    try:
        assert accepting < 5.0, f"accepting {accepting:.1f} s after start"  # a process start on a loaded CI machine
        # Within the discovery grace a missing planner is waited for (robot_timeout_s: 2); after it, named at once.
        deadline = time.monotonic() + 20
        while True:
            sent = time.monotonic()
            t = c.send("MOVE WALKING FORWARD 2 STEPS")
            last = c.wait_reply(t, lambda l: l.startswith("KO"), 10, "the walk's KO")
            if "is not running" in last:
                break
            assert time.monotonic() < deadline, last
        assert time.monotonic() - sent < 1.0, f"answered {time.monotonic() - sent:.2f} s after it was sent"
        assert last.startswith(f"KO COMMAND {t['id']} UNAVAILABLE /gait_planner is not running: no heartbeat from it "
                               "and no /gait_planner/walk in the graph"), last
        q = c.send("QUERY PARAM camera_range")
        last = c.wait_reply(q, lambda l: True, 1.0, "the parameter's KO")
        assert last.startswith(f"KO COMMAND {q['id']} UNAVAILABLE /joint_state_sim is not running"), last
        # The STOP is not held up behind them either.
        stop = c.send("STOP")
        last = c.wait_reply(stop, lambda l: True, 3.0, "the STOP's answer")
        assert " UNAVAILABLE cannot confirm the robot is still" in last, last
    finally:
        c.close()
