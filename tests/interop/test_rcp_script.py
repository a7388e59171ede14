"""`rcp --script` against the whole stack (`rcp_launch` at 4x, as the mission test starts it): examples/lunar.rcp,
through the relay's delayed port (3 s each way, so every line it waits for costs a round trip), does the paper's task (the antenna ends on the floor at the drop site, by the
simulator's truth) and exits 0; its `&` line overlaps the next (the query is sent and answered while the walk
runs); its operator session and a second operator session that subscribed to nothing hear
`NOTIFY OBJECT DETECTED OBJECT(antenna)` by default; then a script with a failing line stops there, exit 3, the KO
shown, the lines after it not sent (on the gateway's own port)."""
import math
import re
import subprocess

from conftest import REPO, binary, wait_for
from rcp_client import RcpClient
from test_mission import SECRET, mission  # noqa: F401  (the fixture)

LUNAR = REPO / "examples" / "lunar.rcp"


def run_script(port: int, secret_file, *args: str, stdin: str | None = None, timeout: float = 300):
    return subprocess.run([str(binary("rcp")), f"127.0.0.1:{port}", "--profile", "operator", "--secret-file",
                           str(secret_file), "--colour", "never", "--wait-s", "60", *args],
                          input=stdin, capture_output=True, text=True, timeout=timeout)


def summary_rows(stderr: str) -> dict[str, list[str]]:
    """The summary table's rows by command text: [line, id, outcome]."""
    rows = {}
    lines = stderr.splitlines()
    head = next(i for i, l in enumerate(lines) if l.lstrip().startswith("line") and l.rstrip().endswith("time"))
    for l in lines[head + 1:]:
        m = re.match(r"^\s*(\S+)\s+(\S+)\s+(.+?)\s{2,}(\S.*?)\s{2,}\s*(\S+ s|-)$", l)
        if m:
            rows.setdefault(m.group(3), []).append([m.group(1), m.group(2), m.group(4)])
    return rows


def test_the_lunar_script_does_the_task_and_a_failing_line_stops_a_script(mission, tmp_path):
    m = mission
    truth = m["truth"]
    secret = tmp_path / "secret"
    secret.write_text(f"{SECRET}\n")
    # A second operator session with the default subscriptions: it hears the antenna come into view too.
    listener = RcpClient("127.0.0.1", m["gateway_port"])
    try:
        assert listener.call(f"CONNECT operator {SECRET}", 10).split(" TOKEN ")[0].endswith("PROFILE operator CONTROL")

        run = run_script(m["relay_port"], secret, "--script", str(LUNAR), "--strategy", "best")
        out, err = run.stdout, run.stderr
        assert run.returncode == 0, f"stdout:\n{out}\nstderr:\n{err}"
        lines = out.splitlines()
        assert any(l.startswith("NOTIFY OBJECT DETECTED OBJECT(antenna) ") for l in lines), out
        assert "SUBSCRIBE OBJECT" not in LUNAR.read_text(), "the script must rely on the default subscriptions"
        listener.wait_line(lambda l: l.startswith("NOTIFY OBJECT DETECTED OBJECT(antenna) "), 10,
                           "the antenna's notification in the second operator session")
        # The script's DISCONNECT released control before rcp ended (the close itself crosses the link later).
        session = re.search(r"COMPLETED SESSION (\d+) PROFILE operator", out).group(1)
        listener.wait_line(lambda l: l == f"NOTIFY CONTROL RELEASED {session} DISCONNECT", 1,
                           "the script's session releasing control by its DISCONNECT")

        # Every command of the script completed; the summary names each with its id.
        rows = summary_rows(err)
        script_lines = [l.strip() for l in LUNAR.read_text().splitlines() if l.strip() and not l.startswith("#")]
        for text in script_lines:
            text = text.removesuffix("&").strip()
            assert text in rows and all(r[2] == "COMPLETED" for r in rows[text]), f"{text}: {rows.get(text)}\n{err}"

        # The strategy dialogue: the GRAB asked, and the best strategy went back.
        grab_id = rows["GRAB OBJECT(antenna)"][0][1]
        offer = next(l for l in lines if l.startswith(f"SELECT STRATEGY FOR {grab_id} "))
        best = offer.split("[", 1)[1].split(",")[0].rstrip("]")
        assert f"> USE STRATEGY FOR {grab_id} {best}" in lines, out

        # The `&` walk overlaps the query after it: sent and answered before the walk's end.
        walk_id = rows["MOVE WALKING FORWARD 30 STEPS UNTIL DETECTED OBJECT(antenna)"][0][1]
        query_id = rows["QUERY POSITION"][0][1]
        # The walk ended where the antenna came into view, by its guard, on the robot's side.
        walk_end = next(i for i, l in enumerate(lines) if l.startswith(f"OK COMMAND {walk_id} COMPLETED AT ")
                        and l.endswith("UNTIL DETECTED OBJECT(antenna)"))
        assert lines.index("> QUERY POSITION") < walk_end, out
        answer = next(i for i, l in enumerate(lines) if l.startswith(f"OK COMMAND {query_id} COMPLETED POSITION"))
        assert answer < walk_end, out
        # ... and the GOTO after it was sent before the walk ended too, and waited for.
        assert lines.index("> GOTO OBJECT(antenna)") < walk_end, out

        # The task is done: the antenna is on the floor at the drop site.
        down = truth.object("antenna")
        sx, sy = m["drop_site"]["position_m"][:2]
        assert abs(down[2]) < 0.01, f"the antenna is not on the floor: {down}"
        assert math.hypot(down[0] - sx, down[1] - sy) < 0.3, f"the antenna is down at {down}, the site at {sx},{sy}"

        # A failing line: the GOTO of an object nobody knows is refused; the script stops there.
        failing = "CONTROL BEGIN\nQUERY POSITION\nGOTO OBJECT(rover)\nMOVE TURNING LEFT 10 DEGREES\n"
        run = run_script(m["gateway_port"], secret, "--script", "-", stdin=failing, timeout=120)
        out, err = run.stdout, run.stderr
        assert run.returncode == 3, f"stdout:\n{out}\nstderr:\n{err}"
        ko = [l for l in out.splitlines() if l.startswith("KO COMMAND")]
        assert len(ko) == 1 and "rover" in ko[0], out
        assert "> MOVE TURNING LEFT 10 DEGREES" not in out, out
        assert f"rcp: stopped at line 3 (GOTO OBJECT(rover)): {ko[0]}" in err, err
        assert summary_rows(err)["MOVE TURNING LEFT 10 DEGREES"][0][2] == "not sent", err
    finally:
        listener.close()
