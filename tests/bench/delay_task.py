"""The lunar task (examples/lunar.rcp: find the antenna, GOTO, GRAB, GOTO the drop site, DROP) over the relay at
one-way delays of 0, 1.3, 3 and 600 s, in simulated seconds with the simulation at 10x (RCP_TASK_TIME_SCALE), two ways:

  wait   the script as written: each line waits for the one before it to end (the paper's own mode, move-and-wait);
  queue  every line sent at once: the robot's queue and the walk's guard (UNTIL DETECTED) wait on the robot's side,
         and only the GRAB's strategy question needs the operator.

Each run is a fresh stack under rcp_launch (the antenna back in its place), timed by the simulator's /clock from the
first line sent to the last answer. Per delay and mode it prints the task's simulated time, its ratio to the same
mode at zero delay, and the round trips the operator waited for: (time - time at zero delay) / round trip. Targets
(issue 16): with queue and guards, the task at 3 s takes at most 1.3x its zero-delay time; at 600 s it needs at most
3 round trips.

    .venv/bin/python tests/bench/delay_task.py [--delays 0,1.3,3,600] [--modes wait,queue]
"""
import argparse
import os
import shutil
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "interop"))
from conftest import Processes, free_domains  # noqa: E402
from lunar_task import MODES, SimClock, antenna_at_drop_site, run_task, secret_file, write_task_stack  # noqa: E402
from test_mission import launch_mission  # noqa: E402

TIME_SCALE = float(os.environ.get("RCP_TASK_TIME_SCALE", "10"))


def one_run(delay_s: float, mode: str) -> dict:
    tmp = Path(tempfile.mkdtemp(prefix="delay_task_"))
    procs = Processes(tmp)
    ok = False
    try:
        robot, ground = free_domains(2)
        m = write_task_stack(tmp, robot, ground, TIME_SCALE, delay_s)
        for facts in launch_mission(procs, tmp, m, robot):
            clock = SimClock(robot)
            try:
                clock.wait_running(30)
                rtt = 2 * delay_s
                r = run_task(facts, mode, secret_file(tmp), clock, timeout=20 * rtt / TIME_SCALE + 900)
                done, where = antenna_at_drop_site(facts, facts["truth"])
                ok = r["run"].returncode == 0 and done
                if not ok:
                    print(f"  {mode} at {delay_s} s failed ({where}):\n{r['run'].stdout[-3000:]}\n{r['run'].stderr[-2000:]}",
                          file=sys.stderr)
                return {**r, "ok": ok}
            finally:
                clock.close()
    finally:
        procs.stop_all()
        if ok:
            shutil.rmtree(tmp, ignore_errors=True)
        else:
            print(f"  the run's logs are in {tmp}", file=sys.stderr)
    raise AssertionError("the stack did not start")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--delays", default="0,1.3,3,600")
    ap.add_argument("--modes", default=",".join(MODES))
    args = ap.parse_args()
    delays = [float(d) for d in args.delays.split(",")]
    modes = args.modes.split(",")
    results: dict[tuple[str, float], dict] = {}
    for mode in modes:
        for d in delays:
            print(f"running {mode} at {d} s ...", file=sys.stderr, flush=True)
            results[(mode, d)] = r = one_run(d, mode)
            print(f"  {r['sim_s']:.1f} s simulated, {r['wall_s']:.1f} s wall, ok={r['ok']}", file=sys.stderr, flush=True)
    print("| mode | one-way delay | task (simulated) | vs zero delay | round trips waited | done |")
    print("|---|---|---|---|---|---|")
    for mode in modes:
        zero = results.get((mode, 0.0))
        for d in delays:
            r = results[(mode, d)]
            ratio = f"{r['sim_s'] / zero['sim_s']:.2f}x" if zero else "-"
            trips = f"{(r['sim_s'] - zero['sim_s']) / (2 * d):.1f}" if zero and d > 0 else "-"
            print(f"| {mode} | {d:g} s | {r['sim_s']:.0f} s | {ratio} | {trips} | {'yes' if r['ok'] else 'NO'} |")


if __name__ == "__main__":
    main()
