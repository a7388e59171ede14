"""What an operator sees when a node of the running system dies: the whole system under rcp_launch (its own
supervisor restarts what dies), an operator on the gateway's own port, and a `kill -9` of one node at a time,
each while a motion is in flight. For each node, two times from the kill:

  (a) the answer to the command in flight (for the gateway: the operator's connection closing);
  (b) the first motion of the same kind that completes afterwards, sent again every 0.2 s until one does (for
      the gateway: after reconnecting and a DIRECT STOP of the walk the dead gateway left): when it STARTED
      (the system takes motions again) and when it completed (that adds the motion's own duration, printed too).

The relay and the recorder are not on the command path: the motion in flight is not theirs to fail, and (a) is
its normal end. A last row is the floor the gateway's figure stands on, with nothing killed: a DIRECT STOP of the
same motion at the same point, and (b) from it (the robot must come to double support before it takes the next
motion, whoever asks). Prints a markdown table (median and worst of the rounds) for the README.

    .venv/bin/python tests/bench/kill_timings.py [--rounds 3]
"""
import argparse
import os
import re
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "interop"))
from conftest import BIN_DIR, REPO, binary, free_domains, free_tcp_port  # noqa: E402
from rcp_client import REPLY, RcpClient  # noqa: E402

SECRET = "hoap3"  # the operator secret of the shipped config/gateway.yaml
WALK = "MOVE TURNING LEFT 90 DEGREES"  # nine steps in place: in flight at the kill, and the robot stays put
TURN = "MOVE TURNING LEFT 5 DEGREES"
FLOOR = "nothing killed: `DIRECT STOP`"
HEAD_FAR = "MOVE HEAD LEFT 40 DEGREES"  # rounds alternate LEFT and RIGHT: the head moves relative to where it is
HEAD = "MOVE HEAD RIGHT 5 DEGREES"
# node -> (the motion in flight when it is killed, the motion that must complete after)
CASES = {
    "joint_state_sim": (WALK, TURN),
    "gait_planner": (WALK, TURN),
    "arm_planner": (HEAD_FAR, HEAD),
    "rcp_gateway": (WALK, TURN),
    "delay_relay": (TURN, TURN),
    "recorder": (TURN, TURN),
}


def write_config(tmp: Path, robot: int, ground: int) -> tuple[Path, int]:
    """The shipped lunar scenario under tmp/config (bags land in tmp/bags), on free ports, HMI off."""
    cfg = tmp / "config"
    cfg.mkdir()
    for f in (REPO / "config").iterdir():
        if f.is_file() and f.name != "lunar.yaml":
            (cfg / f.name).symlink_to(f)
    gw_port, relay_port = free_tcp_port(), free_tcp_port()
    scenario = yaml.safe_load((REPO / "config" / "lunar.yaml").read_text())
    launch = scenario["launch"]
    launch["ground_domain_offset"] = ground - robot
    for node in launch["nodes"]:
        if node["name"] == "rcp_gateway":
            node["args"] = ["--listen", f"127.0.0.1:{gw_port}"]
        elif node["name"] == "delay_relay":
            node["args"] = ["--listen", f"127.0.0.1:{relay_port}", "--gateway", f"127.0.0.1:{gw_port}"]
        elif node["name"] == "rcp_hmi":
            node["enabled"] = False
    path = cfg / "lunar.yaml"
    path.write_text(yaml.safe_dump(scenario, sort_keys=False))
    return path, gw_port


class System:
    def __init__(self, tmp: Path):
        robot, ground = free_domains(2)
        config, self.port = write_config(tmp, robot, ground)
        self.log_path = tmp / "rcp_launch.log"
        env = dict(os.environ, ROS_DOMAIN_ID=str(robot), RUST_LOG="info")
        self.launcher = subprocess.Popen([str(binary("rcp_launch")), "--config", str(config), "--no-build",
                                          "--bin-dir", str(BIN_DIR)], env=env, stdout=open(self.log_path, "wb"),
                                         stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True)

    def log(self) -> str:
        return self.log_path.read_text(errors="replace")

    def pid(self, node: str) -> int | None:
        pids = re.findall(rf"started node={node} pid=(\d+)", self.log())
        return int(pids[-1]) if pids else None

    def wait_up(self, nodes, timeout: float = 120):
        deadline = time.monotonic() + timeout
        while not all(f"[{n:<15}]" in self.log() and self.up(n) for n in nodes):
            assert self.launcher.poll() is None, self.log()[-3000:]
            assert time.monotonic() < deadline, "not every node came up:\n" + self.log()[-3000:]
            time.sleep(0.1)

    def up(self, node: str) -> bool:
        return any(l.startswith(f"[{node:<15}]") and "node up" in l for l in self.log().splitlines())

    def operator(self, timeout: float = 30) -> RcpClient:
        deadline = time.monotonic() + timeout
        while True:
            try:
                c = RcpClient("127.0.0.1", self.port, timeout=10)
                break
            except (OSError, AssertionError):
                assert time.monotonic() < deadline, "the gateway does not accept connections"
                time.sleep(0.05)
        assert c.call(f"CONNECT operator {SECRET}", 10).split(" TOKEN ")[0].endswith("PROFILE operator CONTROL")
        assert c.call("CONTROL BEGIN", 10).endswith("COMPLETED")
        c.call("SUBSCRIBE FAULT", 10)
        return c

    def close(self):
        if self.launcher.poll() is None:
            os.killpg(self.launcher.pid, signal.SIGINT)
            try:
                self.launcher.wait(30)
            except subprocess.TimeoutExpired:
                os.killpg(self.launcher.pid, signal.SIGKILL)
                self.launcher.wait()


def reply_time(c: RcpClient, ticket: dict, pred, timeout: float) -> tuple[float, str]:
    """When (monotonic) the answer to `ticket` matching `pred` arrived, and the answer."""
    line = c.wait_reply(ticket, pred, timeout, "the answer")
    cid = ticket["id"]
    with c.cond:
        at = next(t for t, l in c.lines if l == line and (m := REPLY.match(l)) and int(m.group(2)) == cid)
    return at, line


def ended(line: str) -> bool:
    return line.startswith("KO") or " COMPLETED" in line or "INTERRUPTEDBY" in line


def until_completed(c: RcpClient, motion: str, within: float, refusals: list | None = None) -> tuple[float, float]:
    """Sends `motion` every 0.2 s until one completes; when that one STARTED and when it completed. The
    answers of the attempts that did not complete go to `refusals`."""
    deadline = time.monotonic() + within
    while True:
        t = c.send(motion)
        at, line = reply_time(c, t, ended, 60)
        if " COMPLETED" in line:
            started, _ = reply_time(c, t, lambda l: l.endswith(" STARTED"), 1)
            return started, at
        if refusals is not None:
            refusals.append(re.sub(r"^(OK|KO) COMMAND \d+ ", "", line))
        assert time.monotonic() < deadline, f"no {motion} completed within {within} s: {line}"
        time.sleep(0.2)


def duration_of(c: RcpClient, motion: str) -> float:
    t = c.send(motion)
    at, line = reply_time(c, t, ended, 60)
    assert " COMPLETED" in line, line
    return at - t["sent"]


def one_kill(system: System, c: RcpClient, node: str, round_no: int) -> tuple[RcpClient, float, tuple[float, float], str, list]:
    in_flight, after = CASES[node]
    # Motions are relative: alternate directions, so the robot stays in the corridor and the head in its limits.
    if in_flight in (WALK, HEAD_FAR) and round_no % 2:
        in_flight = in_flight.replace("LEFT", "RIGHT")
    old = system.pid(node)
    t = c.send(in_flight)
    c.wait_reply(t, lambda l: True, 10, "the motion accepted")
    time.sleep(1.0 if in_flight == WALK else 0.2)  # under way
    killed = time.monotonic()
    os.kill(old, signal.SIGKILL)
    if node == "rcp_gateway":
        with c.cond:
            while not c.closed:
                c.cond.wait(5)
        a, answer = time.monotonic() - killed, "connection closed"
        c.close()
        c = system.operator()
        stop = c.send("DIRECT STOP")
        _, line = reply_time(c, stop, lambda l: True, 15)
        assert line.endswith("COMPLETED"), line
    else:
        at, answer = reply_time(c, t, ended, 30)
        a = at - killed
    refusals: list[str] = []
    sent, done = until_completed(c, after, 30, refusals)
    b = (sent - killed, done - killed)
    # The next round starts on a settled system: the node back and the robot still.
    deadline = time.monotonic() + 30
    while system.pid(node) == old:
        assert time.monotonic() < deadline, f"{node} was not restarted"
        time.sleep(0.1)
    c.call("STOP", 15)
    return c, a, b, re.sub(r"^(OK|KO) COMMAND \d+ ", "", answer), refusals


def stop_floor(c: RcpClient, round_no: int) -> tuple[float, tuple[float, float], str]:
    """The no-kill floor: a DIRECT STOP of the walk at the point the kills happen, (a) its answer and (b) the
    next motion, from the STOP."""
    walk = WALK.replace("LEFT", "RIGHT") if round_no % 2 else WALK
    t = c.send(walk)
    c.wait_reply(t, lambda l: True, 10, "the motion accepted")
    time.sleep(1.0)
    stop = c.send("DIRECT STOP")
    at, answer = reply_time(c, stop, lambda l: True, 15)
    assert answer.endswith("COMPLETED"), answer
    sent, done = until_completed(c, TURN, 30)
    return at - stop["sent"], (sent - stop["sent"], done - stop["sent"]), re.sub(r"^(OK|KO) COMMAND \d+ ", "", answer)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rounds", type=int, default=3,
                    help="kills of each node; more than max_restarts (5) of one node within restart_window_s (60 s), "
                         "as with --only and 6 rounds, and the launcher rightly gives that node up")
    ap.add_argument("--only", help="comma-separated nodes to kill (default: all)")
    ap.add_argument("--keep", action="store_true", help="keep the run's folder (logs, bags) and print its path")
    args = ap.parse_args()
    nodes = args.only.split(",") if args.only else list(CASES)
    d = tempfile.mkdtemp(prefix="kill_timings-")
    try:
        if args.keep:
            print(f"run folder: {d}", flush=True)
        system = System(Path(d))
        try:
            system.wait_up(CASES)
            c = system.operator()
            until_completed(c, TURN, 60)
            until_completed(c, HEAD, 60)
            baseline = {m: duration_of(c, m) for m in (TURN, HEAD)}
            results: dict[str, list] = {n: [] for n in nodes}
            results[FLOOR] = []
            for r in range(args.rounds):
                for node in nodes:
                    c, a, b, answer, refusals = one_kill(system, c, node, r)
                    results[node].append((a, b, answer))
                    print(f"round {r + 1} {node}: (a) {a:.2f} s {answer!r}; (b) taken {b[0]:.2f} s, done "
                          f"{b[1]:.2f} s; {len(refusals)} refused before: {sorted(set(refusals))}", flush=True)
                a, b, answer = stop_floor(c, r)
                results[FLOOR].append((a, b, answer))
                print(f"round {r + 1} no kill, DIRECT STOP: (a) {a:.2f} s; (b) taken {b[0]:.2f} s, done {b[1]:.2f} s",
                      flush=True)
            c.close()
        finally:
            system.close()
    finally:
        if not args.keep:
            shutil.rmtree(d, ignore_errors=True)
    print()
    print(f"Motions alone: `{TURN}` {baseline[TURN]:.2f} s, `{HEAD}` {baseline[HEAD]:.2f} s.")
    print()
    print("| node killed | in flight | (a) its answer | (b) next motion taken | ... and done | answer |")
    print("|---|---|---|---|---|---|")
    for node, runs in results.items():
        a = [x[0] for x in runs]
        taken = [x[1][0] for x in runs]
        done = [x[1][1] for x in runs]
        fmt = lambda v: f"{statistics.median(v):.2f} / {max(v):.2f} s"
        name, (in_flight, after) = (FLOOR, (WALK, TURN)) if node == FLOOR else (f"`{node}`", CASES[node])
        print(f"| {name} | `{in_flight}` | {fmt(a)} | {fmt(taken)} | {fmt(done)} (`{after}`) | {runs[-1][2][:60]} |")
    print()
    print("Times from the kill -9, median / worst of the rounds. (b) taken: the motion that then completed was")
    print("STARTED (the system takes motions again); done: it completed. The last row is timed from the STOP.")


if __name__ == "__main__":
    main()
