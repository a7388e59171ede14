"""The `rcp` client against a real gateway: the secret from a file (never on the command line), and a wrong one
answered BAD_SECRET; its expected errors are one line each, with RUST_BACKTRACE set or not. The script runner
against the whole stack is test_rcp_script.py."""
import os
import subprocess

from conftest import binary, free_tcp_port
from test_gateway import SECRET, start_gateway


def rcp(port: int, *args: str, stdin: str = "") -> subprocess.CompletedProcess:
    return subprocess.run([str(binary("rcp")), f"127.0.0.1:{port}", "--batch", "--wait-s", "10", *args], input=stdin,
                          capture_output=True, text=True, timeout=60)


def test_rcp_takes_the_operator_secret_from_a_file(procs, domain_id, tmp_path):
    gateway = start_gateway(procs, domain_id, tmp_path, sim=False)
    good = tmp_path / "secret"
    good.write_text(f"{SECRET}\n")
    run = rcp(gateway.port, "--profile", "operator", "--secret-file", str(good), "--echo", "--fail-on-ko")
    assert run.returncode == 0, run.stdout + run.stderr
    replies = [line for line in run.stdout.splitlines() if line.startswith(("OK COMMAND", "KO COMMAND"))]
    assert len(replies) == 1 and " COMPLETED " in replies[0] and "PROFILE operator" in replies[0], run.stdout
    assert "> CONNECT operator ***" in run.stdout and SECRET not in run.stdout, run.stdout

    wrong = tmp_path / "wrong"
    wrong.write_text("not-the-secret\n")
    run = rcp(gateway.port, "--profile", "operator", "--secret-file", str(wrong), "--fail-on-ko")
    assert run.returncode == 3, run.stdout + run.stderr
    assert any(line.startswith("KO COMMAND") and "BAD_SECRET" in line for line in run.stdout.splitlines()), run.stdout


def test_expected_errors_are_one_line_whatever_rust_backtrace_says(tmp_path):
    """Issue 23, item 9: a refused connection, a script that does not parse, a missing secret file."""
    port = free_tcp_port()
    bad_script = tmp_path / "bad.rcp"
    bad_script.write_text("CONTROL BEGIN\nMOVE WALKING FORWARD 2 STEP\n")
    cases = [
        (["--batch"], "cannot connect to 127.0.0.1"),
        (["--script", str(bad_script)], "line 2"),
        (["--batch", "--profile", "operator", "--secret-file", str(tmp_path / "missing")], "missing"),
    ]
    for args, named in cases:
        r = subprocess.run([str(binary("rcp")), f"127.0.0.1:{port}", "--connect-timeout-s", "2", *args],
                           input="QUERY POSITION\n", capture_output=True, text=True, timeout=30,
                           env=dict(os.environ, RUST_BACKTRACE="1"))
        assert r.returncode == 1, (args, r.stderr)
        lines = r.stderr.splitlines()
        assert len(lines) == 1 and lines[0].startswith("rcp: error: ") and named in lines[0], (args, r.stderr)
        assert "panicked" not in r.stderr and "backtrace" not in r.stderr.lower(), r.stderr
