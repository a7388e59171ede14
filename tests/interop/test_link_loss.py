"""The link-loss policy (issue 16, item 5) against the whole stack under `rcp_launch` in real time, through the
relay's delayed port: the uplink goes down while a walk runs with a head motion queued behind it. The robot side
notices by itself (no keepalive from the ground for `link_timeout_s`), and each `on_link_loss` mode does what it
says, seen from the operator's side (the downlink stays up) and from the simulator's truth:
- `finish_current`: the walk ends as it would have, and the head motion starts only once the link is back;
- `hold`: the walk stops at once at a stable posture (`KO ... LINK_LOST`), short of its length, and the head
  motion, never aborted, starts once the link is back;
- `continue`: the head motion starts after the walk, in the outage."""
import os
import re
import signal
import time

import pytest
import yaml

from conftest import free_domains, wait_for
from rcp_client import RcpClient
from test_mission import SECRET, launch_mission, launch_real_time, pids_of, process_age_s, write_mission

DELAY_S = 0.5
OUTAGE_AT_S = 25.0          # seconds after the relay starts
OUTAGE_S = 20.0
LINK_TIMEOUT_S = 5.0        # config/delay_relay.yaml
STEPS, STEP_M = 25, 0.05    # about 16 s at 0.6 s a step


@pytest.fixture(params=["finish_current", "hold", "continue"])
def stack(procs, tmp_path, request):
    domain_id, ground = free_domains(2)
    m = write_mission(tmp_path, domain_id, ground)
    cfg = tmp_path / "config"
    scenario = yaml.safe_load(m["scenario"].read_text())
    scenario["launch"]["time_scale"] = 1.0
    m["scenario"].write_text(yaml.safe_dump(scenario, sort_keys=False))
    relay = yaml.safe_load((cfg / "delay_relay.yaml").read_text())
    assert relay["link_timeout_s"] == LINK_TIMEOUT_S, relay
    relay["uplink"]["delay_s"] = relay["downlink"]["delay_s"] = DELAY_S
    relay["uplink"]["outages"] = [{"start_s": OUTAGE_AT_S, "duration_s": OUTAGE_S, "period_s": None}]
    (cfg / "delay_relay.yaml").write_text(yaml.safe_dump(relay, sort_keys=False))
    gateway_yaml = cfg / "gateway.yaml"
    gateway = yaml.safe_load(gateway_yaml.read_text())
    assert gateway["on_link_loss"] == "finish_current", "the shipped default"
    gateway["on_link_loss"] = request.param
    gateway_yaml.unlink()  # a link to the shipped file: replaced by this run's own
    gateway_yaml.write_text(yaml.safe_dump(gateway, sort_keys=False))
    for facts in launch_mission(procs, tmp_path, m, domain_id):
        yield {**facts, "policy": request.param}


def test_the_robot_side_applies_on_link_loss_when_the_ground_goes_silent(stack):
    policy, truth = stack["policy"], stack["truth"]
    relay_pid = pids_of(stack["procs"].log_of(stack["launcher"]), "delay_relay")[-1]
    assert process_age_s(relay_pid) < OUTAGE_AT_S - 7, "the stack took past the scheduled outage to start"
    c = RcpClient("127.0.0.1", stack["relay_port"], timeout=30)
    try:
        c.call(f"CONNECT operator {SECRET}", 10)
        c.call("CONTROL BEGIN", 10)
        # The walk reaches the robot about 3.5 s before the outage, and runs well past the moment the robot
        # notices it (the last keepalive before it arrives within a second of its start, then 5 s of silence) and
        # ends well before the link is back.
        wait_for(lambda: process_age_s(relay_pid) > OUTAGE_AT_S - 4, OUTAGE_AT_S, "four seconds before the outage")
        x0, _ = truth.xy()
        c.sock.sendall(f"MOVE WALKING FORWARD {STEPS} STEPS #walk\nMOVE HEAD UP 10 DEGREES #head\n".encode())
        c.wait_line(lambda l: l.endswith(" STARTED #walk"), 10, "the walk started")

        down = c.wait_line(lambda l: l.startswith("NOTIFY LINK DOWN"), OUTAGE_AT_S + 10, "the robot side's link down")
        age_down = process_age_s(relay_pid)
        i_down = c.all_lines().index(down)
        # Seen by the robot no sooner than the timeout after the ground fell silent, and within about two seconds of
        # it (+ the downlink's delay to tell the operator).
        assert OUTAGE_AT_S + LINK_TIMEOUT_S - 1.0 <= age_down <= OUTAGE_AT_S + LINK_TIMEOUT_S + 2.5 + DELAY_S, age_down
        if policy == "continue":
            assert "on_link_loss" not in down, down
        else:
            assert down.endswith(f"queued wait for the link (on_link_loss: {policy})"), down

        walk_end = c.wait_line(lambda l: l.endswith(" #walk") and (" COMPLETED" in l or l.startswith("KO")),
                               30, "the walk's end")
        x_end, _ = truth.xy()
        head_started = c.wait_line(lambda l: l.endswith(" STARTED #head"), OUTAGE_S + 20, "the head motion started")
        up = c.wait_line(lambda l: l.startswith("NOTIFY LINK UP"), OUTAGE_S + 10, "the link back", since=i_down)
        lines = c.all_lines()
        i_walk, i_head = lines.index(walk_end), lines.index(head_started)
        i_up = lines.index(up, i_down)
        walked = x_end - x0
        if policy == "hold":
            assert re.match(r"^KO COMMAND \d+ LINK_LOST stopped at a stable posture: the ground went silent", walk_end), walk_end
            assert i_down < i_walk, lines[-15:]
            assert 0.1 < walked < 0.8 * STEPS * STEP_M, f"walked {walked:.2f} m of {STEPS * STEP_M:.2f}"
            time.sleep(1.0)
            assert abs(truth.xy()[0] - x_end) < 0.01, "the robot walked on after LINK_LOST"
        else:
            assert " COMPLETED" in walk_end, walk_end
            assert walked > 0.8 * STEPS * STEP_M, f"walked {walked:.2f} m of {STEPS * STEP_M:.2f}"
        if policy == "continue":
            assert i_walk < i_head < i_up, lines[-15:]
        else:
            # Held until the robot heard the ground again: the queue then goes on, never aborted.
            assert i_walk < i_up < i_head, lines[-15:]
            assert up.endswith("the queue goes on (1 waiting)"), up
        c.wait_line(lambda l: l.endswith(" #head") and " COMPLETED" in l, 20, "the head motion's end")
        assert sum(l.startswith("NOTIFY LINK DOWN") for l in c.all_lines()) == 1, "\n".join(lines[-15:])
    finally:
        c.close()


@pytest.fixture
def plain_stack(procs, tmp_path):
    yield from launch_real_time(procs, tmp_path)


def test_a_hung_relay_takes_the_link_down_on_the_robot_side_until_one_speaks_again(plain_stack):
    """A relay that stops (SIGSTOP: it neither dies nor publishes) leaves no /link_state coming: 3 s after its last
    one (`link_state_timeout_s`) the gateway takes the link for down, and on_link_loss holds the queue, rather than
    trusting the relay's last word. Then the hung relay is killed (a RustDDS participant resumed after a stop does
    not always speak again, so SIGCONT proves nothing); the launcher restarts it, and the new one's first
    /link_state brings the link back."""
    m = plain_stack
    relay_pid = pids_of(m["procs"].log_of(m["launcher"]), "delay_relay")[-1]
    c = RcpClient("127.0.0.1", m["gateway_port"], timeout=30)
    try:
        c.call(f"CONNECT operator {SECRET}", 10)
        # The relay's first /link_state has reached the gateway: the link is known.
        wait_for(lambda: "SENSOR link UP" in c.call("QUERY SENSOR link", 10), 20, "the relay's /link_state", interval=0.5)
        os.kill(relay_pid, signal.SIGSTOP)
        t_stop = time.monotonic()
        try:
            down = c.wait_line(lambda l: l.startswith("NOTIFY LINK DOWN"), 15, "the link down once the relay fell silent")
            waited = time.monotonic() - t_stop
        finally:
            # The launcher may have killed the hung relay already (its liveness_timeout_s is 3 s too).
            try:
                os.kill(relay_pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        assert "no /link_state from the relay for" in down, down
        assert down.endswith("(on_link_loss: finish_current)"), down
        assert waited >= 2.5, f"down {waited:.1f} s after the relay stopped: before the 3 s timeout"
        c.wait_line(lambda l: l.startswith("NOTIFY LINK UP"), 30, "the link back with a relay speaking again",
                    since=c.all_lines().index(down))
        assert len(pids_of(m["procs"].log_of(m["launcher"]), "delay_relay")) >= 2, "the relay was restarted"
    finally:
        c.close()
