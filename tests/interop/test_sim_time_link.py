"""The relay's link in simulated time (issue 16, item 8): with the simulation at 10x and `--use-sim-time` (the
launcher passes it with `--time-scale`), the relay follows `/clock`, so a 10 s one-way delay is 10 simulated seconds:
a round trip through the delayed RCP port takes about 2 s of wall time, not 20. The keepalives run in link time too:
once the robot end hears the ground, it keeps hearing it (keepalives a second of wall time apart would be 10 s of
link time, past the 5 s link timeout, and the link would go down and up all the time)."""
import time

from conftest import free_domains
from rcp_client import RcpClient
from lunar_task import write_task_stack
from test_mission import SECRET, launch_mission

TIME_SCALE = 10.0
DELAY_S = 10.0               # each way, simulated seconds
ROUND_TRIP_WALL_S = 2 * DELAY_S / TIME_SCALE


def test_a_link_in_simulated_seconds_follows_the_simulators_clock(procs, tmp_path):
    domain_id, ground = free_domains(2)
    m = write_task_stack(tmp_path, domain_id, ground, TIME_SCALE, DELAY_S)
    for facts in launch_mission(procs, tmp_path, m, domain_id):
        c = RcpClient("127.0.0.1", facts["relay_port"], timeout=60)
        try:
            c.call(f"CONNECT operator {SECRET}", 60)
            connected = len(c.all_lines())
            # Each round trip is 20 simulated seconds. Simulated time runs no faster than the scale but when it
            # catches up after a lag (a loaded machine makes it slower), so the wall time is about the scaled one; a
            # relay counting wall-clock seconds would take 20 s.
            trips = []
            for line in ("QUERY POSITION", "QUERY PARAM step_length", "QUERY SENSOR") * 2:
                t0 = time.monotonic()
                answer = c.call(line, 60)
                trips.append(time.monotonic() - t0)
                assert " COMPLETED" in answer, answer
            print("round trips (wall s):", trips)
            assert min(trips) >= 0.5 * ROUND_TRIP_WALL_S, trips
            assert max(trips) < DELAY_S, f"round trips of {trips} s: the link counts wall-clock seconds"
            # Six round trips are two minutes of link time, 24 link timeouts: the robot end heard the ground all along.
            later = c.all_lines()[connected:]
            assert not any(l.startswith("NOTIFY LINK DOWN") for l in later), later
        finally:
            c.close()
