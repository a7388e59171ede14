"""The `rcp` client against a real gateway: the secret from a file (never on the command line), and a wrong one
answered BAD_SECRET."""
import subprocess

from conftest import binary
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
