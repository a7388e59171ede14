"""Shared fixtures for the interop tests: real peers (rclpy, Pinocchio, bag readers) against the project's binaries.

Binaries come from the cargo target dir (release profile, built by tests/run_all.sh). Every test that touches DDS
gets its own free domain id, so tests never see each other's traffic; every process a test starts is stopped
when the test ends.
"""
import os
import random
import signal
import socket
import subprocess
import threading
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
BIN_DIR = Path(os.environ.get("RCP_BIN_DIR", Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target")) / "release"))
CONFIG = REPO / "config"


def binary(name: str) -> Path:
    path = BIN_DIR / name
    if not path.exists():
        raise FileNotFoundError(f"{path} is missing: build it with `cargo build --release --bin {name}`")
    return path


def _domain_ports_free(domain: int) -> bool:
    # RTPS well-known ports for the domain: PB + DG * domain (+ d0/d1 offsets). Participant 0..3 unicast too.
    base = 7400 + 250 * domain
    for port in (base, base + 1) + tuple(base + 10 + 2 * p for p in range(4)):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            s.bind(("0.0.0.0", port))
        except OSError:
            return False
        finally:
            s.close()
    return True


# Domains handed out by this pytest process, oldest first. The suite needs more domains than there are ids, so an
# id is handed out again once every id has been used, the least recently used first, and only if no participant
# holds its ports any more (every process of the test that had it has been stopped by then).
_used_domains: list[int] = []
_handed_out = 0
DOMAIN_IDS = range(1, 102)


def free_domain() -> int:
    """A DDS domain id nobody on this machine is using now: 1..101, never 0 (the user's default) and never above
    101, whose RTPS ports fall in Linux's ephemeral range (32768-60999) where any socket may take them
    (the limit the ROS 2 documentation gives for domain ids). Ids never handed out come first, in random order."""
    global _handed_out
    rng = random.Random(os.getpid() ^ time.monotonic_ns())
    fresh = [d for d in DOMAIN_IDS if d not in _used_domains]
    rng.shuffle(fresh)
    for d in fresh + list(_used_domains):
        if _domain_ports_free(d):
            _handed_out += 1
            if d in _used_domains:
                _used_domains.remove(d)
            _used_domains.append(d)
            return d
    raise RuntimeError("no free DDS domain id: every id 1..101 has a participant on this machine")


def free_domains(n: int) -> list[int]:
    """`n` distinct free domain ids, lowest first."""
    ids: list[int] = []
    while len(ids) < n:
        d = free_domain()
        if d in ids:
            # Handed out again: every other id is busy, so there are not n free ones.
            raise RuntimeError(f"fewer than {n} free DDS domain ids on this machine")
        ids.append(d)
    return sorted(ids)


def pytest_terminal_summary(terminalreporter):
    terminalreporter.write_line(f"DDS domain ids handed out: {_handed_out} ({len(_used_domains)} distinct of "
                                f"{len(DOMAIN_IDS)})")


def free_tcp_port() -> int:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


@pytest.fixture
def domain_id():
    return free_domain()


# Nodes that log "node up" once their DDS participant and ROS node exist.
STAGGERED = {"joint_state_sim", "gait_planner", "arm_planner", "rcp_gateway", "recorder"}


class Processes:
    """Starts project binaries and guarantees they are gone when the test ends."""

    def __init__(self, tmp_path: Path):
        self.procs: list[tuple[str, subprocess.Popen]] = []
        self.tmp = tmp_path

    def start(self, name: str, *args: str, env: dict | None = None, domain: int | None = None,
              netns: str | None = None) -> subprocess.Popen:
        """Starts a binary of the project (in network namespace `netns`, if given: `ip netns exec` runs it as
        the same process, so its pid and signals are the binary's own)."""
        full_env = dict(os.environ)
        full_env.setdefault("RUST_LOG", "info")
        if domain is not None:
            full_env["ROS_DOMAIN_ID"] = str(domain)
        if env:
            full_env.update(env)
        log = open(self.tmp / f"{name}-{len(self.procs)}.log", "wb")
        wrap = ["ip", "netns", "exec", netns] if netns else []
        p = subprocess.Popen([*wrap, str(binary(name)), *args], env=full_env, stdout=log, stderr=subprocess.STDOUT,
                             stdin=subprocess.DEVNULL, start_new_session=True)
        self.procs.append((name, p))
        if name in STAGGERED:
            # One node at a time, as rcp_launch starts them: each burst of discovery stays small (README,
            # "Looking at it from ROS 2"). Waits for the node's own log line.
            deadline = time.monotonic() + 10
            while time.monotonic() < deadline and p.poll() is None and "node up" not in self.log_of(p):
                time.sleep(0.02)
        return p

    def log_of(self, p: subprocess.Popen) -> str:
        for i, (name, q) in enumerate(self.procs):
            if q is p:
                return (self.tmp / f"{name}-{i}.log").read_text(errors="replace")
        return ""

    def stop_all(self):
        for _, p in self.procs:
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGINT)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + 10
        for _, p in self.procs:
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    setattr(item, f"report_{report.when}", report)


@pytest.fixture
def procs(request, tmp_path):
    ps = Processes(tmp_path)
    yield ps
    ps.stop_all()
    failed = any(getattr(getattr(request.node, f"report_{when}", None), "failed", False)
                 for when in ("setup", "call"))
    if failed:
        # The report then shows what every process said, which is what a CI log needs to explain the failure.
        for log in sorted(tmp_path.glob("*.log")):
            text = log.read_text(errors="replace").splitlines()
            print(f"----- {log.name} (last {min(40, len(text))} of {len(text)} lines) -----")
            print("\n".join(text[-40:]))


def wait_for(cond, timeout: float, what: str, interval: float = 0.05):
    """Polls `cond` until it returns a truthy value; fails naming `what` if it never does."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        v = cond()
        if v:
            return v
        time.sleep(interval)
    raise AssertionError(f"timed out after {timeout:.1f}s waiting for {what}")


def wait_listening(procs, proc, port: int, timeout: float, what: str):
    """Waits until something accepts TCP connections on 127.0.0.1:`port`; fails with `proc`'s log if `proc`
    (the process that should be listening, or the launcher that starts it) ends first."""
    def accepting():
        assert proc.poll() is None, procs.log_of(proc)
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
            return True
        except OSError:
            return False
    wait_for(accepting, timeout, what)


@pytest.fixture
def rclpy_node(domain_id):
    """A real rclpy node (Kilted, Fast DDS) in the test's own domain.

    Tests that start several project processes at once ask for it after starting them
    (`request.getfixturevalue("rclpy_node")`): a Fast DDS participant that is already running when many RustDDS
    participants start together now and then never discovers one of them (docs/dds-notes.md)."""
    import rclpy
    from rclpy.context import Context

    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    node = rclpy.create_node(f"interop_probe_{os.getpid()}", context=ctx)
    from rclpy.executors import SingleThreadedExecutor

    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    node.executor_for_test = ex
    yield node
    ex.shutdown()
    node.destroy_node()
    rclpy.shutdown(context=ctx)


class RclpyPeer:
    """A real rclpy node in its own context and domain, spun on a background thread (for tests that need
    several, or one in another domain than the test's). `lock` guards what its callbacks collect."""

    def __init__(self, domain: int, name: str):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        self.node = rclpy.create_node(name, context=self.ctx)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self.lock = threading.Lock()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        while self.ctx.ok():
            try:
                self.executor.spin_once(timeout_sec=0.02)
            except Exception:  # the context is shut down under us at teardown
                return

    def close(self):
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)
        self.thread.join(timeout=5)


def spin_for(node, seconds: float):
    """Spins the node's executor for `seconds`: an observation window (or a pause between retries), not a wait
    for a condition."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        node.executor_for_test.spin_once(timeout_sec=min(0.05, max(0.0, deadline - time.monotonic())))


def spin_until(node, cond, timeout: float, what: str):
    """Spins the node's executor until `cond()` is truthy; fails naming `what` otherwise."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        node.executor_for_test.spin_once(timeout_sec=0.05)
        v = cond()
        if v:
            return v
    raise AssertionError(f"timed out after {timeout:.1f}s waiting for {what}")
