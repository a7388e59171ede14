"""The lunar task at a Mars delay (issue 16): 10 minutes each way in simulated seconds, the simulation at 10x, the
operator's script sent at once (`queue` mode: the robot's queue and the walk's guard wait on the robot's side) through
the relay's delayed port. The task is done (the antenna on the floor at the drop site, by the simulator's truth) in
two round trips and the motions: one for the commands (the CONNECT with them) and the strategy question they bring,
one for its answer and the last replies. The motions take a few minutes of simulated time, well under a third round
trip. Move-and-wait would need a round trip per waited line, a dozen.
"""
import os

import pytest

from conftest import free_domains
from lunar_task import SimClock, antenna_at_drop_site, run_task, secret_file, write_task_stack
from test_mission import launch_mission

TIME_SCALE = float(os.environ.get("RCP_MARS_TIME_SCALE", "10"))
DELAY_S = float(os.environ.get("RCP_MARS_DELAY_S", "600"))


@pytest.fixture
def mars(procs, tmp_path):
    domain_id, ground = free_domains(2)
    m = write_task_stack(tmp_path, domain_id, ground, TIME_SCALE, DELAY_S)
    yield from launch_mission(procs, tmp_path, m, domain_id)


def test_the_lunar_task_at_a_mars_delay_takes_two_round_trips(mars, tmp_path):
    m = mars
    clock = SimClock(m["robot_domain"])
    try:
        clock.wait_running(30)
        rtt = 2 * DELAY_S
        r = run_task(m, "queue", secret_file(tmp_path), clock, timeout=4 * rtt / TIME_SCALE + 300)
        run = r["run"]
        print(f"task: {r['sim_s']:.0f} s simulated, {r['wall_s']:.0f} s wall; round trip {rtt:.0f} s")
        assert run.returncode == 0, f"stdout:\n{run.stdout}\nstderr:\n{run.stderr}"
        ok, where = antenna_at_drop_site(m, m["truth"])
        assert ok, where
        assert r["sim_s"] > 2 * rtt, f"{r['sim_s']} s: faster than the commands and the strategy's answer"
        assert r["sim_s"] < 3 * rtt, f"{r['sim_s']} s of simulated time: a third round trip of {rtt} s"
    finally:
        clock.close()
