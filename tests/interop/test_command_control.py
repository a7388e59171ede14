"""Per-command control over the delayed link (issue 16, item 2), against the whole stack under `rcp_launch` in
real time with the relay's 3 s each way and no outage: three motions sent at once, each with a client tag; the
queue looked at while two wait; `STOP <id>` of the middle one (it ends at once, the others go on); `STOP <id>` of
the running one (it ends at its nearest stable posture, the queue goes on to the head motion); every reply ends
with the tag of its line; and the simulator's truth shows the turn really stopped early."""
import math
import re
import time

import pytest

from conftest import wait_for
from rcp_client import RcpClient
from test_mission import SECRET, Truth, launch_real_time, mission  # noqa: F401  (mission: a fixture)

DELAY_S = 3.0


@pytest.fixture
def stack(procs, tmp_path):
    yield from launch_real_time(procs, tmp_path)


def tagged(c: RcpClient, tag: str, pred, timeout: float, what: str) -> str:
    return c.wait_line(lambda l: l.endswith(f" #{tag}") and pred(l), timeout, f"{what} (#{tag})")


def id_of(line: str) -> int:
    return int(re.match(r"^(?:OK|KO) COMMAND (\d+) ", line).group(1))


class Turned:
    """How far the robot has turned since the start, by the simulator's truth: sampled often enough (the yaw
    wraps at 180 degrees) while waiting for lines."""

    def __init__(self, truth: Truth):
        self.truth = truth
        self.last = math.degrees(truth.yaw())
        self.total = 0.0

    def sample(self) -> float:
        yaw = math.degrees(self.truth.yaw())
        self.total += (yaw - self.last + 180) % 360 - 180
        self.last = yaw
        return self.total

    def wait(self, c: RcpClient, tag: str, pred, timeout: float, what: str) -> str:
        """As `tagged`, sampling the yaw meanwhile."""
        deadline = time.monotonic() + timeout
        while True:
            self.sample()
            found = [l for l in c.all_lines() if l.endswith(f" #{tag}") and pred(l)]
            if found:
                return found[0]
            assert time.monotonic() < deadline, f"no line for {what} (#{tag}) within {timeout:.0f}s: {c.all_lines()[-10:]}"
            time.sleep(0.1)


def test_stop_of_one_command_and_the_queue_over_the_delayed_link(stack):
    truth = stack["truth"]
    rtt = 2 * DELAY_S
    c = RcpClient("127.0.0.1", stack["relay_port"])
    turned = Turned(truth)
    try:
        # Everything at once: the queue is on the robot side, and tags tell the answers apart.
        for line in (f"CONNECT operator {SECRET} #c", "CONTROL BEGIN #cb", "MOVE TURNING LEFT 180 DEGREES #turn",
                     "MOVE WALKING FORWARD 3 STEPS #walk", "MOVE HEAD LEFT 30 DEGREES #head"):
            c.sock.sendall(line.encode() + b"\n")
        assert re.search(r"PROFILE operator CONTROL TOKEN [0-9a-f]{32} #c$", tagged(c, "c", lambda l: True, 2 * rtt, "CONNECT"))
        turn = id_of(tagged(c, "turn", lambda l: " QUEUED" in l, 2 * rtt, "the turn queued"))
        walk = id_of(tagged(c, "walk", lambda l: " QUEUED" in l, rtt, "the walk queued"))
        head = id_of(tagged(c, "head", lambda l: " QUEUED" in l, rtt, "the head motion queued"))
        turned.wait(c, "turn", lambda l: " STARTED" in l, rtt, "the turn started")

        # The queue while two wait; the middle one taken out (it ends at once, the turn goes on); the queue again;
        # then the running turn stopped. All in one go: the turn (about 11 s) is still running when they arrive.
        c.sock.sendall(f"QUERY QUEUE #q1\nSTOP {walk} #s1\nQUERY QUEUE #q2\nSTOP {turn} #s2\n".encode())
        q1 = turned.wait(c, "q1", lambda l: True, 2 * rtt, "the first queue answer")
        assert q1.endswith(f"COMPLETED QUEUE [{turn}:STARTED, {walk}:QUEUED, {head}:QUEUED] #q1"), "\n".join(c.all_lines())
        s1 = turned.wait(c, "s1", lambda l: True, rtt, "the STOP of the walk")
        stop1 = id_of(s1)
        assert s1 == f"OK COMMAND {stop1} COMPLETED #s1"
        assert f"OK COMMAND {walk} INTERRUPTEDBY {stop1} #walk" in c.all_lines()
        q2 = turned.wait(c, "q2", lambda l: True, rtt, "the second queue answer")
        assert q2.endswith(f"COMPLETED QUEUE [{turn}:STARTED, {head}:QUEUED] #q2"), q2

        # The running turn stopped: it ends at a stable posture, the STOP answers after it, the head motion runs.
        s2 = turned.wait(c, "s2", lambda l: True, rtt, "the STOP of the turn")
        stop2 = id_of(s2)
        assert s2 == f"OK COMMAND {stop2} COMPLETED #s2"
        lines = c.all_lines()
        ended = lines.index(f"OK COMMAND {turn} INTERRUPTEDBY {stop2} #turn")
        assert ended < lines.index(s2), lines[-10:]
        at_stop = turned.sample()
        turned.wait(c, "head", lambda l: " COMPLETED" in l, 2 * rtt, "the head motion, after the stopped turn")
        total = turned.sample()
        assert 20 < total < 160, f"the turn of 180 degrees was stopped early: {total:.0f} degrees by the truth"
        assert abs(total - at_stop) < 2, f"the robot turned on after its STOP: {at_stop:.1f} then {total:.1f} degrees"
        # No walk happened: it was taken out of the queue before it started.
        assert not any(l.startswith(f"OK COMMAND {walk} STARTED") for l in c.all_lines())

        # Every reply to a command ended with its line's tag; none came without.
        for l in c.all_lines():
            m = re.match(r"^(?:OK|KO) COMMAND (\d+) ", l)
            if m and int(m.group(1)) in (turn, walk, head, stop1, stop2):
                assert re.search(r" #(turn|walk|head|s1|s2)$", l), l
        # A STOP of a command that has ended is refused, tagged too.
        c.sock.sendall(f"STOP {walk} #s3\n".encode())
        s3 = tagged(c, "s3", lambda l: True, 2 * rtt, "the STOP of an ended command")
        assert re.match(rf"^KO COMMAND \d+ NOT_WAITING command {walk} is neither waiting nor running", s3), s3
    finally:
        c.close()


def test_a_guarded_walk_stops_where_the_antenna_comes_into_view_over_the_delayed_link(stack):
    """The paper's task, "walk until the antenna is seen", without a round trip: the robot side ends the walk."""
    truth = stack["truth"]
    rtt = 2 * DELAY_S
    steps, step_m = 30, 0.05
    x0, _ = truth.xy()
    c = RcpClient("127.0.0.1", stack["relay_port"])
    try:
        for line in (f"CONNECT operator {SECRET}", "CONTROL BEGIN", "MOVE HEAD DOWN 14 DEGREES #head",
                     f"MOVE WALKING FORWARD {steps} STEPS UNTIL DETECTED OBJECT(antenna) #walk"):
            c.sock.sendall(line.encode() + b"\n")
        done = tagged(c, "walk", lambda l: " COMPLETED" in l or l.startswith("KO"), 60 + 2 * rtt, "the guarded walk")
        m = re.match(r"^OK COMMAND \d+ COMPLETED AT (-?[\d.]+) (-?[\d.]+) (-?[\d.]+) UNTIL DETECTED OBJECT\(antenna\) #walk$",
                     done)
        assert m, done
        lines = c.all_lines()
        detected = next(i for i, l in enumerate(lines) if l.startswith("NOTIFY OBJECT DETECTED OBJECT(antenna) "))
        assert detected < lines.index(done), lines[-8:]
        # Fewer steps than asked, by the simulator's truth; the reported estimate is near it.
        x, _ = truth.xy()
        walked = x - x0
        assert 0.1 < walked < steps * step_m - 0.2, f"walked {walked:.2f} m of the {steps * step_m:.2f} m asked"
        assert abs(float(m.group(1)) - x) < 0.15, (done, x)
    finally:
        c.close()


def test_subscribe_time_stamps_every_line_with_the_simulators_clock(mission):
    """At 4x the robot's clock is the simulator's /clock: stamps follow it, four times faster than the wall."""
    from rosgraph_msgs.msg import Clock

    from conftest import RclpyPeer

    m = mission
    peer = RclpyPeer(m["robot_domain"], "time_probe")
    latest = {}

    def on_clock(msg):
        with peer.lock:
            latest["t"] = msg.clock.sec + msg.clock.nanosec * 1e-9
            latest["n"] = latest.get("n", 0) + 1

    peer.node.create_subscription(Clock, "/clock", on_clock, 10)
    c = RcpClient("127.0.0.1", m["gateway_port"])
    try:
        wait_for(lambda: "t" in latest, 30, "/clock in rclpy")
        assert c.call(f"CONNECT operator {SECRET}", 10).split(" TOKEN ")[0].endswith("PROFILE operator CONTROL")
        reply = c.call("SUBSCRIBE TIME", 10)
        assert re.search(r"SUBSCRIBED \[.*TIME\] @\d+\.\d{3}$", reply), reply

        def clock() -> float:
            with peer.lock:
                return latest["t"]

        def samples() -> int:
            with peer.lock:
                return latest["n"]

        def stamped(tag: str) -> float:
            before = clock()
            c.sock.sendall(f"QUERY POSITION #{tag}\n".encode())
            line = c.wait_line(lambda l: f" #{tag} @" in l, 10, f"the stamped answer #{tag}")
            assert re.match(rf"^OK COMMAND \d+ COMPLETED POSITION \S+ \S+ \S+ #{tag} @\d+\.\d{{3}}$", line), line
            t = float(line.rsplit("@", 1)[1])
            # The stamp is the simulator's clock when the gateway answered. Both the gateway and this peer
            # see /clock through DDS, each with its own lag, so compare with slack (0.5 s of robot time is
            # 125 ms of wall time at 4x), and take the upper bound from samples this peer received after
            # the answer rather than from whatever sample it held when the line arrived.
            assert t >= before - 0.5, (before, t)
            seen = samples()
            wait_for(lambda: samples() >= seen + 3, 10, "fresh /clock samples after the answer")
            after = clock()
            assert t <= after + 0.5, (before, t, after)
            return t

        t1 = stamped("p1")
        time.sleep(1.5)
        t2 = stamped("p2")
        assert t2 - t1 > 4.0, f"{t2 - t1:.2f} s of robot time in 1.5 s of wall time at 4x"

        # Time-tagged motions start by the robot's clock: AFTER from the line's arrival, AT at a robot time.
        assert c.call("CONTROL BEGIN", 10).endswith("COMPLETED @" + c.all_lines()[-1].rsplit("@", 1)[1])
        c.sock.sendall(b"AFTER 4 SECONDS MOVE HEAD LEFT 10 DEGREES #after\n")
        queued = c.wait_line(lambda l: " QUEUED #after @" in l, 10, "the AFTER motion queued")
        tq = float(queued.rsplit("@", 1)[1])
        c.sock.sendall(f"AT {tq + 6:.3f} MOVE HEAD RIGHT 10 DEGREES #at\n".encode())
        started = c.wait_line(lambda l: " STARTED #after @" in l, 10, "the AFTER motion started")
        ts = float(started.rsplit("@", 1)[1])
        assert 4.0 <= ts - tq < 6.0, f"started {ts - tq:.2f} s of robot time after it was queued"
        started = c.wait_line(lambda l: " STARTED #at @" in l, 10, "the AT motion started")
        assert float(started.rsplit("@", 1)[1]) >= tq + 6, (tq, started)
        c.wait_line(lambda l: " COMPLETED " in l and " #at @" in l, 10, "the AT motion completed")
    finally:
        c.close()
        peer.close()
