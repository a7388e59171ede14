"""The lunar mission end to end, the seed paper's Section VI experiment made repeatable: `rcp_launch` brings up
every node on a copy of config/lunar.yaml (simulator 4x faster than real time), and an operator working through
the relay's delayed RCP port (3 s each way) looks around, walks until the head camera finds the antenna, goes to
it, grasps it through the strategy dialogue, carries it to the drop site and puts it down there, checked against
the simulator's truth; a second run, with the antenna in reach from the start and the drop site a metre ahead,
grasps with the other arm, puts it down AT a point and ON the drop site through the DROP strategy dialogue
(walking only for the second), and checks a DROP of nothing held. Then the fault drills: a 10 s link outage
mid-command, a DIRECT STOP mid-walk, the gait planner killed with SIGKILL mid-walk, the recorder killed
with SIGKILL; and the bag of the run: its sessions listed, one replayed into a fresh domain for a real rclpy
subscriber.

With RCP_WRITE_WALKTHROUGH=1 the test writes the operator's transcript to docs/walkthrough.md (the README's
walkthrough is this file, never typed by hand).
"""
import json
import math
import os
import re
import shutil
import signal
import socket
import subprocess
import time
from pathlib import Path

import pytest
import yaml
from bag_readers import decode_all_with_mcap_ros2, read_all_with_anyreader
from conftest import BIN_DIR, CONFIG, REPO, binary, free_domain, free_domains, free_tcp_port, wait_for, wait_listening
from rcp_client import REPLY, RcpClient
from test_arm_node import ArmClient
from test_arm_node import write_scenario as write_arm_scenario

DELAY_S = 3.0
TIME_SCALE = 4.0
DROP_SITE_NEAR = (1.2, -0.25, 0.0)   # where the antenna-in-reach mission has the drop site
SECRET = "hoap3"                 # the operator secret of the shipped config/gateway.yaml
STEP_LENGTH_M = 0.05             # config/params.yaml gait_planner.step_length_m
OUTAGE_AT_S = 30.0               # seconds after the relay starts (the relay's outage windows count from there)
OUTAGE_S = 10.0

# Every line the gateway sends, by the grammar of docs/rcp-protocol.md.
NUM = r"[+-]?\d+(?:\.\d+)?"
OBJ = r"OBJECT\([A-Za-z0-9_\-]+\)"
GRAMMAR = [re.compile(p) for p in (
    r"^OK RCP \S+ .+$",
    r"^OK COMMAND \d+ (QUEUED|STARTED|INTERRUPTEDBY \d+)$",
    r"^OK COMMAND \d+ COMPLETED( .+)?$",
    r"^KO COMMAND \d+ [A-Z_]+ .+$",
    r"^SELECT STRATEGY FOR \d+ \[[A-Za-z0-9_]+(, [A-Za-z0-9_]+)*\]$",
    rf"^NOTIFY OBJECT (DETECTED {OBJ} {NUM} {NUM}|LOST {OBJ})$",
    r"^NOTIFY CONTROL (TAKEN \d+ \S+|RELEASED \d+ (CONTROL_END|DISCONNECT|DROPPED|IDLE_TIMEOUT|OVERFLOW|SHUTDOWN))$",
    r"^NOTIFY LINK (UP|DEGRADED|DOWN)( .*)?$",
    r"^QUERY POSITION -?\d+\.\d{3} -?\d+\.\d{3} [01]\.\d{3}$",
    r"^NOTIFY PROGRESS \d+ [01]\.\d\d .*$",
    r"^NOTIFY FAULT \S+ .+$",
    r"^NOTIFY SESSION CLOSING .+$",
)]


def follows_grammar(line: str) -> bool:
    return any(g.match(line) for g in GRAMMAR)


def write_mission(tmp: Path, robot: int, ground: int, antenna_in_reach: bool = False) -> dict:
    """The lunar scenario and its configs under tmp/config (so relative paths resolve under tmp: bags land in
    tmp/bags), with free ports and a 3 s link."""
    cfg = tmp / "config"
    cfg.mkdir()
    for f in CONFIG.iterdir():
        if f.is_file() and f.name not in ("lunar.yaml", "delay_relay.yaml"):
            (cfg / f.name).symlink_to(f)
    gw_port, relay_port = free_tcp_port(), free_tcp_port()
    relay = yaml.safe_load((CONFIG / "delay_relay.yaml").read_text())
    relay["uplink"]["delay_s"] = DELAY_S
    relay["downlink"]["delay_s"] = DELAY_S
    relay["store"]["spill"]["dir"] = str(tmp / "spill")
    # The outage drill: the uplink goes down for OUTAGE_S, OUTAGE_AT_S after the relay starts.
    relay["uplink"]["outages"] = [{"start_s": OUTAGE_AT_S, "duration_s": OUTAGE_S, "period_s": None}]
    # The drills time the link in wall-clock seconds (process ages, waits) while the simulation runs at 4x; a link in
    # simulated seconds has its own test (test_sim_time_link.py).
    relay["link_time"] = "wall"
    (cfg / "delay_relay.yaml").write_text(yaml.safe_dump(relay, sort_keys=False))
    scenario = yaml.safe_load((CONFIG / "lunar.yaml").read_text())
    if antenna_in_reach:
        # Where test_arm_node puts it: in front of the chest, where both arms reach, seen from the start.
        reach = yaml.safe_load(write_arm_scenario(tmp)[0].read_text())
        scenario["world"]["objects"] = [o for o in reach["world"]["objects"] if o["id"] != "rock"]
        # The drop site a short walk ahead, in the camera's view from the start (it sees 1.5 m, 22.5 degrees down).
        site = next(o for o in scenario["world"]["objects"] if o["id"] == "drop_site")
        site["position_m"] = list(DROP_SITE_NEAR)
    launch = scenario["launch"]
    launch["ground_domain_offset"] = ground - robot
    launch["time_scale"] = TIME_SCALE
    for node in launch["nodes"]:
        if node["name"] == "rcp_gateway":
            node["args"] = ["--listen", f"127.0.0.1:{gw_port}"]
        elif node["name"] == "delay_relay":
            node["args"] = ["--relay-config", str(cfg / "delay_relay.yaml"), "--listen", f"127.0.0.1:{relay_port}",
                            "--gateway", f"127.0.0.1:{gw_port}"]
        elif node["name"] == "rcp_hmi":
            node["enabled"] = False
    path = cfg / "lunar.yaml"
    path.write_text(yaml.safe_dump(scenario, sort_keys=False))
    return {"scenario": path, "gateway_port": gw_port, "relay_port": relay_port,
            "antenna": next(o for o in scenario["world"]["objects"] if o["id"] == "antenna"),
            "drop_site": next(o for o in scenario["world"]["objects"] if o["id"] == "drop_site")}


class Truth:
    """The simulator's truth (robot base pose, object poses), through the scriptable client
    (nodes/arm_planner/examples/arm_client.rs)."""

    def __init__(self, arm: ArmClient):
        self.arm = arm

    def read(self) -> dict:
        line, _, _ = self.arm.call(cmd="truth")
        assert line["event"] == "truth", line
        return line

    def xy(self) -> tuple[float, float]:
        base = self.read()["base"]
        assert base is not None, "no /sim/ground_truth yet"
        return base["position"][0], base["position"][1]

    def yaw(self) -> float:
        x, y, z, w = self.read()["base"]["quaternion_xyzw"]
        return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))

    def object(self, object_id: str) -> list[float]:
        return self.read()["objects"][object_id]["position"]


def pids_of(log: str, node: str) -> list[int]:
    return [int(m) for m in re.findall(rf"started node={node} pid=(\d+)", log)]


class Operator(RcpClient):
    """An RCP client through the delayed port that also keeps what it sent, with times, for the transcript."""

    def __init__(self, port: int, name: str):
        self.name = name
        self.sent: list[tuple[float, str]] = []
        super().__init__("127.0.0.1", port, timeout=30 + 2 * DELAY_S)

    def send(self, line: str) -> dict:
        self.sent.append((time.monotonic(), line))
        return super().send(line)

    def received(self) -> list[str]:
        return self.all_lines()

    def transcript(self, t0: float) -> list[str]:
        """`C:` and `S:` lines in the order this client sent and received them, with seconds since t0."""
        with self.cond:
            both = [(t, "C", l) for t, l in self.sent] + [(t, "S", l) for t, l in self.lines]
        masked = lambda l: re.sub(r"^(CONNECT \S+) \S+$", r"\1 ***", l, flags=re.I)
        # A resume token stands for the session: shown as the gateway's transcript writes it.
        untokened = lambda l: re.sub(r" TOKEN [0-9a-f]{32}\b", " TOKEN ***", l)
        return [f"{t - t0:6.1f} {d}: {masked(l) if d == 'C' else untokened(l)}" for t, d, l in sorted(both)]


def rtt() -> float:
    return 2 * DELAY_S


def launch_mission(procs, tmp_path, m: dict, domain_id: int):
    """Starts `rcp_launch` on the scenario `write_mission` wrote, waits for both RCP ports and the simulator's
    truth, and yields the mission's facts with the launcher, the truth and the scriptable arm client."""
    launcher = procs.start("rcp_launch", "--config", str(m["scenario"]), "--no-build", "--bin-dir", str(BIN_DIR),
                           domain=domain_id)
    wait_listening(procs, launcher, m["gateway_port"], 60, "the gateway's RCP port")
    wait_listening(procs, launcher, m["relay_port"], 60, "the relay's delayed RCP port")
    arm = ArmClient(domain_id, tmp_path / "arm_client.log")
    try:
        truth = Truth(arm)
        wait_for(lambda: truth.read()["base"] is not None, 30, "/sim/ground_truth")
        yield {**m, "launcher": launcher, "procs": procs, "truth": truth, "tmp": tmp_path, "arm": arm,
               "robot_domain": domain_id}
    finally:
        arm.close()


def launch_real_time(procs, tmp_path):
    """The mission's stack in real time (time scale 1) with no scheduled outage, launched; yields its facts."""
    domain_id, ground = free_domains(2)
    m = write_mission(tmp_path, domain_id, ground)
    scenario = yaml.safe_load(m["scenario"].read_text())
    scenario["launch"]["time_scale"] = 1.0
    m["scenario"].write_text(yaml.safe_dump(scenario, sort_keys=False))
    relay_cfg = tmp_path / "config" / "delay_relay.yaml"
    relay = yaml.safe_load(relay_cfg.read_text())
    relay["uplink"]["outages"] = []
    relay_cfg.write_text(yaml.safe_dump(relay, sort_keys=False))
    yield from launch_mission(procs, tmp_path, m, domain_id)


@pytest.fixture
def mission(procs, tmp_path, request):
    # The launcher takes the ground domain as an offset from the robot's, so the ground id is the higher one.
    domain_id, ground = free_domains(2)
    m = write_mission(tmp_path, domain_id, ground, antenna_in_reach=getattr(request, "param", False))
    yield from launch_mission(procs, tmp_path, m, domain_id)


def assert_motion_sequence(c: RcpClient, cid: int, last: str):
    """QUEUED, STARTED, then the end, in that order (DIRECT motions skip QUEUED)."""
    words = [l.split()[3] if l.startswith("OK") else "KO" for l in c.replies(cid)]
    assert words[-1] == last, (cid, c.replies(cid))
    assert words[:-1] in (["QUEUED", "STARTED"], ["STARTED"], ["QUEUED"]), (cid, c.replies(cid))


def process_age_s(pid: int) -> float:
    """Seconds since the process started (from /proc; the relay's outage windows count from its start)."""
    ticks = os.sysconf("SC_CLK_TCK")
    start = int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[19]) / ticks
    uptime = float(Path("/proc/uptime").read_text().split()[0])
    return uptime - start


def bag_dirs(tmp: Path) -> list[Path]:
    root = tmp / "bags"
    return sorted(p for p in root.iterdir() if p.is_dir()) if root.exists() else []


def rcp_bag(*args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([str(binary("rcp_bag")), *args], capture_output=True, text=True, timeout=timeout)


def test_the_lunar_mission_over_a_3_s_link(mission):
    m = mission
    truth, arm, procs, launcher = m["truth"], m["arm"], m["procs"], m["launcher"]
    op = Operator(m["relay_port"], "operator")
    clients = [op]
    t_start = time.monotonic()
    try:
        # 1. CONNECT, CONTROL BEGIN and the notification kinds, sent at once: the queue is on the robot side.
        tickets = [op.send(f"CONNECT operator {SECRET}"), op.send("CONTROL BEGIN"),
                   op.send("SUBSCRIBE OBJECT, PROGRESS")]
        answers = [op.wait_reply(t, lambda l: True, 3 * rtt(), "an answer") for t in tickets]
        assert answers[0].split(" TOKEN ")[0].endswith("PROFILE operator CONTROL"), answers
        assert answers[1].endswith("COMPLETED"), answers
        assert "OBJECT" in answers[2] and "PROGRESS" in answers[2], answers

        # Fault drill: the uplink is down from 30 s to 40 s after the relay started; lines sent during it are all
        # answered after it, in order (store and forward: an outage delays, it never loses).
        relay_pid = pids_of(procs.log_of(launcher), "delay_relay")[-1]
        assert process_age_s(relay_pid) < OUTAGE_AT_S, "the mission's first steps took past the scheduled outage"
        wait_for(lambda: process_age_s(relay_pid) > OUTAGE_AT_S + 1.0, OUTAGE_AT_S + 5, "the outage under way")
        queries = [op.send(q) for q in ("QUERY PARAM step_length", "QUERY POSITION", "QUERY SENSOR",
                                        "QUERY PARAM step_height")]
        got = [op.wait_reply(t, lambda l: True, OUTAGE_S + 3 * rtt(), "an answer after the outage") for t in queries]
        assert process_age_s(relay_pid) > OUTAGE_AT_S + OUTAGE_S + DELAY_S - 0.5, "answered before the outage ended"
        assert [t["id"] for t in queries] == sorted(t["id"] for t in queries)
        assert got[0].endswith(f"PARAM step_length {STEP_LENGTH_M}") or "PARAM step_length 0.05" in got[0], got
        assert all(" COMPLETED" in g for g in got), got

        # 2 and 7. Look down (14 degrees, near the tilt limit, so the antenna stays in view to one step before
        # grasp range), turn left and back, and walk towards the antenna; a DIRECT STOP sent while
        # the walk runs (seen from the robot side) reaches the robot 3 s later and interrupts it.
        x0, _ = truth.xy()
        head = op.send("MOVE HEAD DOWN 14 DEGREES")
        left = op.send("MOVE TURNING LEFT 15 DEGREES")
        right = op.send("MOVE TURNING RIGHT 15 DEGREES")
        walk = op.send("MOVE WALKING FORWARD 40 STEPS")
        wait_for(lambda: truth.xy()[0] > x0 + 0.06, 60, "the robot walking forward")
        stop = op.send("DIRECT STOP")
        end = op.wait_reply(walk, lambda l: "INTERRUPTEDBY" in l or l.startswith("KO") or "COMPLETED" in l,
                            4 * rtt(), "the walk's end")
        stop_id = op.id_of(stop, rtt())
        assert end.endswith(f"INTERRUPTEDBY {stop_id}"), end
        assert op.wait_reply(stop, lambda l: True, rtt(), "the stop's answer").endswith("COMPLETED")
        for t in (head, left, right):
            assert_motion_sequence(op, op.id_of(t, 1), "COMPLETED")
        assert_motion_sequence(op, walk["id"], "INTERRUPTEDBY")
        walked = truth.xy()[0] - x0
        assert 0.06 < walked < 40 * STEP_LENGTH_M * 0.9, f"walked {walked:.2f} m of the 2 m asked"

        # Walk on until the head camera reports the antenna.
        detected = lambda l: l.startswith("NOTIFY OBJECT DETECTED OBJECT(antenna)")
        for _ in range(6):
            if any(detected(l) for l in op.received()):
                break
            _, last = op.motion("MOVE WALKING FORWARD 6 STEPS", 4 * rtt())
            assert "COMPLETED" in last, last
        note = op.wait_line(detected, rtt(), "NOTIFY OBJECT DETECTED OBJECT(antenna)")
        nx, ny = note.split()[-2:]
        ax, ay = m["antenna"]["position_m"][:2]
        assert math.hypot(float(nx) - ax, float(ny) - ay) < 0.3, note

        # 3. GOTO OBJECT(antenna).
        goto_id, last = op.motion("GOTO OBJECT(antenna)", 120)
        assert last.endswith("COMPLETED") or " COMPLETED" in last, last
        assert_motion_sequence(op, goto_id, "COMPLETED")
        bx, by = truth.xy()
        assert math.hypot(bx - ax, by - ay) < 0.4, f"stopped at {bx:.2f},{by:.2f}, antenna at {ax},{ay}"

        # 4. GRAB OBJECT(antenna), both arms offered, the operator's choice taken. The arm planner places the
        # antenna from its last sighting, one step before the robot stopped.
        start = truth.object("antenna")
        grab_through_the_dialogue(op, "left_arm")
        held = truth.object("antenna")
        assert held[2] > start[2] + 0.015, f"the antenna did not come up with the hand: {start} -> {held}"

        # 5. GOTO the drop site, then DROP there.
        _, last = op.motion("GOTO OBJECT(drop_site)", 120)
        assert "COMPLETED" in last, last
        sx, sy = m["drop_site"]["position_m"][:2]
        bx, by = truth.xy()
        assert math.hypot(bx - sx, by - sy) < 0.45, f"stopped at {bx:.2f},{by:.2f}, drop site at {sx},{sy}"
        _, last = op.motion("DROP OBJECT(antenna)", 120)
        assert "COMPLETED" in last, last
        down = truth.object("antenna")
        assert abs(down[2]) < 0.01, f"the antenna is not on the floor: {down}"
        assert math.hypot(down[0] - sx, down[1] - sy) < 0.3, f"the antenna is down at {down}, the site at {sx},{sy}"

        # 6. QUERY POSITION against the simulator's truth (odometry drifts with distance walked).
        answer = op.call("QUERY POSITION", 2 * rtt())
        px, py, conf = (float(v) for v in answer.split("POSITION ", 1)[1].split())
        tx, ty = truth.xy()
        assert math.hypot(px - tx, py - ty) < 0.25, f"estimate {px},{py} vs truth {tx:.3f},{ty:.3f}"
        assert 0.0 < conf <= 1.0

        # 8. A second operator is refused control; an observer's queries are answered. The observer's session is
        # short and self-contained: the bag replay below plays it alone.
        second = Operator(m["relay_port"], "operator2")
        observer = Operator(m["relay_port"], "observer")
        clients += [second, observer]
        t2 = [second.send(f"CONNECT operator {SECRET}"), second.send("CONTROL BEGIN"),
              second.send("MOVE WALKING FORWARD 1 STEPS")]
        t3 = [observer.send("CONNECT observer"), observer.send("QUERY POSITION"), observer.send("CONTROL BEGIN")]
        a2 = [second.wait_reply(t, lambda l: True, 3 * rtt(), "an answer") for t in t2]
        a3 = [observer.wait_reply(t, lambda l: True, 3 * rtt(), "an answer") for t in t3]
        assert a2[0].split(" TOKEN ")[0].endswith("PROFILE operator CONTROL"), a2
        assert a2[1].split()[3] == "LOCKED" and a2[2].split()[3] == "LOCKED", a2
        assert a3[0].split(" TOKEN ")[0].endswith("PROFILE observer QUERY"), a3
        assert " COMPLETED POSITION " in a3[1], a3
        assert a3[2].split()[3] == "FORBIDDEN", a3
        for c in (second, observer):
            assert c.call("DISCONNECT", 2 * rtt()).endswith("COMPLETED")

        # Fault drill: SIGKILL the gait planner mid-walk: the walk ends KO with a reason, the launcher restarts
        # the planner, and the next command works.
        gait_pid = pids_of(procs.log_of(launcher), "gait_planner")[-1]
        yaw0 = truth.yaw()
        doomed = op.send("MOVE TURNING LEFT 90 DEGREES")
        wait_for(lambda: abs(truth.yaw() - yaw0) > math.radians(4), 60, "the robot turning")
        os.kill(gait_pid, signal.SIGKILL)
        ko = op.wait_reply(doomed, lambda l: l.startswith("KO") or "COMPLETED" in l, 60, "the killed walk's end")
        assert ko.startswith("KO") and "gait_planner" in ko, ko
        wait_for(lambda: [p for p in pids_of(procs.log_of(launcher), "gait_planner") if p != gait_pid], 30,
                 "the gait planner restarted")
        # Once the new planner is up, the next command works: the killed planner's subscriptions were best
        # effort, so its death did not stall the simulator's telemetry (README, Known issues).
        wait_for(lambda: procs.log_of(launcher).split("started node=gait_planner")[-1].count("gait planner ready"),
                 30, "the restarted gait planner ready")
        _, last = op.motion("MOVE TURNING LEFT 10 DEGREES", 60)
        assert "COMPLETED" in last, last

        # 9. DISCONNECT: answered, then the gateway closes the connection.
        assert op.call("DISCONNECT", 2 * rtt()).endswith("COMPLETED")
        wait_for(lambda: op.closed, 2 * rtt(), "the connection closed after DISCONNECT")
        elapsed = time.monotonic() - t_start

        # Every line from the gateway, to every client, follows the grammar.
        for c in clients:
            bad = [l for l in c.received() if not follows_grammar(l)]
            assert not bad, f"{c.name}: lines off the grammar: {bad}"
        print(f"mission took {elapsed:.0f} s")
    finally:
        for c in clients:
            c.close()

    # The bag of the run: the recorder is killed hard, `rcp_bag recover` makes the bag whole, `sessions` lists
    # the three sessions, and the observer's session replays alone into a fresh domain.
    bag = bag_dirs(m["tmp"])[0]

    def sessions_recorded():
        probe = m["tmp"] / "bag_probe"
        shutil.rmtree(probe, ignore_errors=True)
        shutil.copytree(bag, probe)
        if rcp_bag("recover", str(probe)).returncode != 0:
            return None
        out = rcp_bag("sessions", "--json", str(probe))
        found = json.loads(out.stdout) if out.returncode == 0 else []
        return found if len(found) >= 3 and all(s.get("end_ns") for s in found) else None
    wait_for(sessions_recorded, 30, "the three sessions, ended, in the recorder's flushed chunks")
    recorder_pid = pids_of(procs.log_of(launcher), "recorder")[-1]
    os.kill(recorder_pid, signal.SIGKILL)
    rec = rcp_bag("recover", str(bag))
    assert rec.returncode == 0, rec.stderr
    listing = rcp_bag("sessions", "--json", str(bag))
    assert listing.returncode == 0, listing.stderr
    sessions = json.loads(listing.stdout)
    assert sorted(s["profile"] for s in sessions) == ["observer", "operator", "operator"], sessions
    assert sessions[0]["profile"] == "operator", sessions
    info = rcp_bag("info", str(bag))
    assert info.returncode == 0 and "/joint_states" in info.stdout, info.stdout + info.stderr
    # The readers ROS users have open the whole mission's bag without an error or a warning (issue 19):
    # AnyReader verifies the type hash of every topic, action feedback included, and deserialises every
    # message; mcap-ros2-support decodes every message but those of the action parts, whose names its parser
    # refuses (bag_readers.py).
    read = read_all_with_anyreader(bag)
    feedback = {t for t in read if t.endswith("/_action/feedback")}
    assert len(feedback) >= 5, f"the mission's walks, turns, GOTOs, grab and drop give feedback: {sorted(read)}"
    decoded, refused = decode_all_with_mcap_ros2(bag)
    assert refused and all(t.startswith("rcp_msgs/action/") and t.endswith("_FeedbackMessage") for t in refused)
    assert decoded == {t: n for t, n in read.items() if t not in feedback}
    replay_observer_session(m, bag, next(s for s in sessions if s["profile"] == "observer"))

    if os.environ.get("RCP_WRITE_WALKTHROUGH") == "1":
        write_walkthrough(clients, t_start, sessions, elapsed)


@pytest.mark.parametrize("mission", [True], indirect=True, ids=["antenna_in_reach"])
def test_grab_and_drop_through_the_strategy_dialogue(mission):
    """GRAB with both arms offered, DROP AT a point within the arm's reach (its way scored, no step taken), GRAB
    again, DROP ON the drop site a metre ahead (the robot walks to where its arm reaches the site, then puts it down
    on it), and the refusals of a DROP with nothing held."""
    m = mission
    truth = m["truth"]
    # Straight to the gateway: the dialogue, not the link, is under test here (the mission above crosses the link).
    op = Operator(m["gateway_port"], "operator")
    try:
        for line, end in ((f"CONNECT operator {SECRET}", "CONTROL"), ("CONTROL BEGIN", "COMPLETED")):
            assert op.call(line, 3 * rtt()).split(" TOKEN ")[0].endswith(end)
        start = truth.object("antenna")
        grab_through_the_dialogue(op, "right_arm")
        held = truth.object("antenna")
        assert held[2] > start[2] + 0.015, f"the antenna did not come up with the hand: {start} -> {held}"

        # DROP AT a floor point the right arm reaches from here, a centimetre ahead of where the antenna stood (so
        # that the grasps GRAB tries reach it again). HOAP-3's five-joint arm solves a place for a few degrees of
        # approach only, so there is one way: taken at once, its score there to read.
        base = truth.xy()
        at = (start[0] + 0.01, start[1])
        drop_id, last = answer_dialogue(op, f"DROP OBJECT(antenna) AT {at[0]:.3f} {at[1]:.3f}", 120)
        assert "COMPLETED" in last, last
        assert_motion_sequence(op, drop_id, "COMPLETED")
        ways = scored_strategies(op, drop_id)
        assert ways and all(re.fullmatch(r"right_arm_inward_\d+", name) for name, _ in ways), ways
        down = truth.object("antenna")
        assert abs(down[2]) < 0.01, f"the antenna is not on the floor: {down}"
        assert math.hypot(down[0] - at[0], down[1] - at[1]) < 0.02, f"asked for {at}, it stands at {down}"
        moved = math.hypot(truth.xy()[0] - base[0], truth.xy()[1] - base[1])
        assert moved < 0.01, f"the robot walked {moved:.3f} m for a place within reach"

        # GRAB it again where it stands, and DROP it ON the drop site ahead: out of reach, so the robot walks first.
        grab_id, last = answer_dialogue(op, "GRAB OBJECT(antenna)", 120)
        assert "COMPLETED" in last, last
        # The site lies on the floor below the camera's view: look down at it first, as an operator would.
        assert op.call("SUBSCRIBE OBJECT", 2 * rtt()).startswith("OK")
        _, last = op.motion("MOVE HEAD DOWN 15 DEGREES", 60)
        assert "COMPLETED" in last, last
        op.wait_line(lambda l: l.startswith("NOTIFY OBJECT DETECTED OBJECT(drop_site)"), 4 * rtt(), "the drop site seen")
        drop_id, last = answer_dialogue(op, "DROP OBJECT(antenna) ON OBJECT(drop_site)", 180)
        assert "COMPLETED" in last, last
        assert_motion_sequence(op, drop_id, "COMPLETED")
        assert scored_strategies(op, drop_id), "the ways offered after the walk"
        down = truth.object("antenna")
        sx, sy, _ = DROP_SITE_NEAR
        half = m["drop_site"]["size_m"][0] / 2
        assert abs(down[2]) < 0.01 and abs(down[0] - sx) < half and abs(down[1] - sy) < half, \
            f"the antenna stands at {down}, not on the site at {DROP_SITE_NEAR}"
        walked = math.hypot(truth.xy()[0] - base[0], truth.xy()[1] - base[1])
        assert walked > 0.5, f"the robot walked only {walked:.3f} m to a site 1.2 m ahead"

        # DROP with the hand empty is refused with its reason, with a target or without.
        _, last = op.motion("DROP OBJECT(antenna)", 2 * rtt())
        assert last.startswith("KO") and "not held" in last, last
        _, last = op.motion("DROP OBJECT(antenna) AT 1 0", 2 * rtt())
        assert last.startswith("KO") and "not held" in last, last
        assert op.call("DISCONNECT", 2 * rtt()).endswith("COMPLETED")
        bad = [l for l in op.received() if not follows_grammar(l)]
        assert not bad, f"lines off the grammar: {bad}"
    finally:
        op.close()


def scored_strategies(op: "Operator", cid: int) -> list[tuple[str, float]]:
    """QUERY STRATEGY of command `cid`: what the robot offered it, best first, each with a positive score (the
    arm's manipulability)."""
    scores = op.call(f"QUERY STRATEGY {cid}", 2 * rtt())
    m = re.search(rf" COMPLETED STRATEGIES FOR {cid} \[(.*)\]$", scores)
    assert m, scores
    scored = [(name, float(v)) for name, v in (item.split(":") for item in m.group(1).split(", "))]
    values = [v for _, v in scored]
    assert all(v > 0 for v in values) and values == sorted(values, reverse=True), scores
    return scored


def offered_strategies(op: "Operator", cid: int) -> list[str]:
    """The SELECT STRATEGY offer for command `cid`, checked against QUERY STRATEGY: the same names, best first."""
    offer = op.wait_line(lambda l: l.startswith(f"SELECT STRATEGY FOR {cid} "), 4 * rtt(), "the strategy offer")
    offered = offer.split("[", 1)[1].rstrip("]").split(", ")
    assert [name for name, _ in scored_strategies(op, cid)] == offered, offer
    return offered


def answer_dialogue(op: "Operator", line: str, timeout: float) -> tuple[int, str]:
    """A GRAB or DROP whose strategy dialogue, if the robot opens one, is answered with the best strategy;
    returns the command id and its last reply."""
    t = op.send(line)
    cid = op.id_of(t, 2 * rtt())
    end = lambda l: l.startswith("KO") or " COMPLETED" in l or "INTERRUPTEDBY" in l
    first = op.wait_line(lambda l: l.startswith(f"SELECT STRATEGY FOR {cid} ")
                         or ((r := REPLY.match(l)) is not None and int(r.group(2)) == cid and end(l)),
                         timeout, f"the offer or the end of {line}")
    if first.startswith("SELECT STRATEGY"):
        best = first.split("[", 1)[1].rstrip("]").split(", ")[0]
        assert op.call(f"USE STRATEGY FOR {cid} {best}", 2 * rtt()).endswith("COMPLETED")
    return cid, op.wait_reply(t, end, timeout, f"the end of {line}")


def grab_through_the_dialogue(op: "Operator", choice: str) -> int:
    """GRAB OBJECT(antenna) where both arms reach: the gateway offers both, best first, and waits for the
    operator's choice; the grab then completes. Returns the command id."""
    grab = op.send("GRAB OBJECT(antenna)")
    grab_id = op.id_of(grab, 2 * rtt())
    # The scores behind the order: the arm planner's manipulability at each grasp, best first.
    offered = offered_strategies(op, grab_id)
    assert sorted(offered) == ["left_arm", "right_arm"], offered
    use = op.send(f"USE STRATEGY FOR {grab_id} {choice}")
    assert op.wait_reply(use, lambda l: True, 2 * rtt(), "the USE STRATEGY answer").endswith("COMPLETED")
    last = op.wait_reply(grab, lambda l: l.startswith("KO") or "COMPLETED" in l, 120, "the grab's end")
    assert "COMPLETED" in last, last
    assert_motion_sequence(op, grab_id, "COMPLETED")
    return grab_id


def replay_observer_session(m, bag: Path, session: dict):
    """Plays one session's /joint_states into a fresh domain: an rclpy subscriber there gets the recorded
    messages, in order and unchanged."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from mcap_ros2.reader import read_ros2_messages

    recorded = {}
    for f in sorted(bag.glob("*.mcap")):
        for msg in read_ros2_messages(str(f), topics=["/joint_states"]):
            if session["start_ns"] <= msg.log_time_ns <= session["end_ns"]:
                s = msg.ros_msg.header.stamp
                recorded[(s.sec, s.nanosec)] = list(msg.ros_msg.position)
    assert len(recorded) > 100, f"only {len(recorded)} /joint_states in the observer's session"

    domain = free_domain()
    # The player first, rclpy after it (conftest.rclpy_node says why); the player waits for it before playing.
    # At a quarter speed: the recorded /joint_states come at about 800 Hz (200 Hz of simulated time, at 4x), more
    # than a best-effort Python subscriber takes in without losing some to its socket buffer.
    player = m["procs"].start("rcp_bag", "play", str(bag), "--session", str(session["index"]), "--rate", "0.25",
                              "--topics", "/joint_states", "--domain", str(domain), "--wait-for-subscribers-s", "5")
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = rclpy.create_node("replay_probe", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    # The serialized messages, decoded once the play is over: decoding each in the callback made the Python
    # subscriber too slow for the bag's rate, and its socket buffer, not the player, lost the rest.
    raw = []
    node.create_subscription(JointState, "/joint_states", raw.append,
                             QoSProfile(depth=5000, reliability=ReliabilityPolicy.BEST_EFFORT), raw=True)
    try:
        deadline = time.monotonic() + 180
        while player.poll() is None and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        end = time.monotonic() + 2
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        assert player.returncode == 0, m["procs"].log_of(player)
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    from rclpy.serialization import deserialize_message
    got = [((m.header.stamp.sec, m.header.stamp.nanosec), list(m.position))
           for m in (deserialize_message(r, JointState) for r in raw)]
    assert got, "nothing replayed"
    assert all(recorded.get(stamp) == pos for stamp, pos in got), "a replayed /joint_states differs from the bag"
    stamps = [s for s, _ in got]
    assert stamps == sorted(stamps), "replayed out of order"
    # Best effort, as recorded: what comes before the Fast DDS reader matches the player's writer is lost by design,
    # and after it a few samples may be (4 % at 200 Hz on this loopback, in the runs so far: bursts of the
    # recorded log times overrun the reader's socket buffer). Order and content must be exact; the loss is bounded.
    order = sorted(recorded)
    first = order.index(stamps[0])
    missed = len(order) - first - len(got)
    print(f"replay: first {first} of {len(order)} sent before the reader matched; {missed} missed after it")
    assert first <= 0.5 * len(order), f"the reader matched only after {first} of {len(order)} messages"
    assert missed <= 0.1 * (len(order) - first), f"{missed} of {len(order) - first} /joint_states missed after the match"


def write_walkthrough(clients, t0, sessions, elapsed):
    lines = ["# A session of the lunar mission, as the operators saw it", "",
             "Written by `tests/interop/test_mission.py` (`RCP_WRITE_WALKTHROUGH=1`) from a real run, never by hand:",
             f"`rcp_launch` on config/lunar.yaml at {TIME_SCALE:g}x real time, every client on the relay's delayed",
             f"port ({DELAY_S:g} s each way), the mission and its fault drills in {elapsed:.0f} s. Each line: seconds",
             "since the first client connected, `C:` what the client sent, `S:` what it received from the gateway.",
             "Lines cross the link 3 s late each way, so an answer shows about 6 s after its command.", ""]
    for c in clients:
        lines += [f"## {c.name}", "", "```", *c.transcript(t0), "```", ""]
    lines += ["## The bag", "", "`rcp_bag sessions --json` on the bag of the run (times in ns):", "", "```",
              json.dumps(sessions, indent=1), "```", ""]
    (REPO / "docs" / "walkthrough.md").write_text("\n".join(lines))


def test_the_committed_walkthrough_has_the_shape_the_mission_writes():
    """docs/walkthrough.md is written by the mission test, never by hand: what is committed must still be what
    it writes: its header, a transcript per client whose every server line follows today's grammar and whose
    secrets are masked, and the bag's sessions."""
    text = (REPO / "docs" / "walkthrough.md").read_text()
    assert text.startswith("# A session of the lunar mission, as the operators saw it\n"), text[:200]
    assert "Written by `tests/interop/test_mission.py` (`RCP_WRITE_WALKTHROUGH=1`) from a real run" in text
    sections = re.split(r"^## ", text, flags=re.M)[1:]
    names = [s.split("\n", 1)[0] for s in sections]
    assert names == ["operator", "operator2", "observer", "The bag"], names
    line = re.compile(r"^ *-?\d+\.\d ([CS]): (.*)$")
    for section in sections[:-1]:
        body = section.split("```")[1].strip("\n").splitlines()
        assert len(body) > 5, section[:200]
        for l in body:
            m = line.match(l)
            assert m, f"not a transcript line: {l!r}"
            if m.group(1) == "S":
                assert follows_grammar(m.group(2)), f"off today's grammar: {l!r}"
                assert not re.search(r"[0-9a-f]{32}", m.group(2)), f"a token not masked: {l!r}"
            elif m.group(2).upper().startswith("CONNECT "):
                assert m.group(2).endswith(" ***") or len(m.group(2).split()) == 2, f"secret not masked: {l!r}"
    sessions = json.loads(sections[-1].split("```")[1])
    assert sorted(s["profile"] for s in sessions) == ["observer", "operator", "operator"], sessions
