"""Issue 19, item 6: random, truncated, damaged and crafted bags fed to `rcp_bag info`, `sessions`, `play --dry-run`
and `recover`. Each must end with success or a clear error (exit status 1 and a message), never a panic, a signal or
a hang, and never allocate what a length read from the file claims: the processes run under a 1 GiB address-space
limit, so an allocation of a crafted length (or of a gigabyte chunk claimed by a few bytes) aborts and fails the test.
`recover` must never lose the original bytes: the file is still there unchanged, or kept as `<file>.damaged`."""
import random
import resource
import shutil
import struct
import subprocess
from pathlib import Path

import pytest

from conftest import binary
from test_bags import mcap_files, sample_bag

ADDRESS_SPACE_LIMIT = 1 << 30
COMMANDS = (["info"], ["sessions"], ["sessions", "--json"], ["play", "--dry-run"], ["recover"])
MAGIC = b"\x89MCAP0\r\n"


def _limit_memory():
    resource.setrlimit(resource.RLIMIT_AS, (ADDRESS_SPACE_LIMIT, ADDRESS_SPACE_LIMIT))


def run_all(bag: Path) -> list[str]:
    """Runs every command on `bag`; returns the problems found (empty: all ended cleanly)."""
    problems = []
    for cmd in COMMANDS:
        try:
            r = subprocess.run([str(binary("rcp_bag")), *cmd, str(bag)], capture_output=True, text=True, timeout=60,
                               preexec_fn=_limit_memory)
        except subprocess.TimeoutExpired:
            problems.append(f"{cmd}: no answer in 60 s")
            continue
        if r.returncode not in (0, 1):
            problems.append(f"{cmd}: exit status {r.returncode}: {r.stderr[-600:]}")
        elif "panicked" in r.stderr or "memory allocation" in r.stderr:
            problems.append(f"{cmd}: {r.stderr[-600:]}")
        elif r.returncode == 1 and "error" not in r.stderr.lower():
            problems.append(f"{cmd}: failed without saying why: {r.stderr[-600:]}")
    return problems


def originals_kept(bag: Path, before: dict[str, bytes]) -> list[str]:
    """Every file that was in the bag before recover is still there, or kept byte for byte as .damaged."""
    lost = []
    for name, data in before.items():
        here = bag / name
        kept = [p for p in bag.glob(f"{name}.damaged*") if p.read_bytes() == data]
        if not ((here.exists() and here.read_bytes() == data) or kept):
            lost.append(name)
    return lost


@pytest.fixture(scope="module")
def valid(tmp_path_factory) -> Path:
    bag, _ = sample_bag(tmp_path_factory.mktemp("valid"), 200, 64 * 1024)
    assert len(mcap_files(bag)) > 1
    return bag


def fresh_copy(valid: Path, dest: Path) -> Path:
    shutil.copytree(valid, dest)
    return dest


def check(bag: Path):
    before = {p.name: p.read_bytes() for p in bag.iterdir() if p.is_file()}
    problems = run_all(bag)
    missing = originals_kept(bag, before)
    assert not problems and not missing, (problems, missing)


def test_the_valid_bag_passes_under_the_memory_limit(valid, tmp_path):
    """The baseline: a sound bag works in every command under the same limit (so the limit itself fails none)."""
    bag = fresh_copy(valid, tmp_path / "bag")
    for cmd in COMMANDS:
        r = subprocess.run([str(binary("rcp_bag")), *cmd, str(bag)], capture_output=True, text=True, timeout=60,
                           preexec_fn=_limit_memory)
        assert r.returncode == 0, (cmd, r.stderr)


@pytest.mark.parametrize("seed", range(12))
def test_random_bytes_as_a_bag_file(tmp_path, seed):
    rng = random.Random(seed)
    bag = tmp_path / "bag"
    bag.mkdir()
    body = bytes(rng.randrange(256) for _ in range(rng.randrange(0, 8192)))
    (bag / "bag_0.mcap").write_bytes(MAGIC + body if seed % 2 else body)
    check(bag)


@pytest.mark.parametrize("seed", range(12))
def test_truncated_and_damaged_files(valid, tmp_path, seed):
    rng = random.Random(1000 + seed)
    bag = fresh_copy(valid, tmp_path / "bag")
    files = mcap_files(bag)
    target = files[rng.randrange(len(files))]
    data = bytearray(target.read_bytes())
    if seed % 3 != 1:
        data = data[: rng.randrange(0, len(data))]
    if seed % 3 != 0:
        for _ in range(rng.randrange(1, 12)):
            if data:
                data[rng.randrange(len(data))] = rng.randrange(256)
    target.write_bytes(bytes(data))
    check(bag)


def _summary_offsets(data: bytes) -> tuple[int, int]:
    """(summary start, footer start) of a finished MCAP file."""
    footer = len(data) - len(MAGIC) - 29
    assert data[footer] == 0x02
    summary_start = struct.unpack_from("<Q", data, footer + 9)[0]
    return summary_start, footer


def _records(data: bytes, start: int, end: int):
    pos = start
    while pos + 9 <= end:
        opcode, length = data[pos], struct.unpack_from("<Q", data, pos + 1)[0]
        yield pos, opcode, length
        pos += 9 + length


def craft(data: bytearray, how: str) -> bytearray:
    summary_start, footer = _summary_offsets(bytes(data))
    recs = list(_records(bytes(data), summary_start, footer))
    indexes = [p for p, op, _ in recs if op == 0x0D]
    if how == "metadata index length":
        # Metadata index: offset u64, length u64, name. Each claims 2^62 bytes at a real offset.
        assert indexes
        for pos in indexes:
            struct.pack_into("<Q", data, pos + 9 + 8, 1 << 62)
    elif how == "metadata index offset":
        assert indexes
        for pos in indexes:
            struct.pack_into("<Q", data, pos + 9, (1 << 64) - 16)
    elif how == "summary record length":
        pos = recs[0][0]
        struct.pack_into("<Q", data, pos + 1, (1 << 63) + 5)
    elif how == "footer summary start":
        struct.pack_into("<Q", data, footer + 9, (1 << 64) - 1)
    elif how == "chunk uncompressed size":
        # The first chunk of the data section claims a gigabyte less one byte, in a few KiB of file.
        pos = next(p for p, op, _ in _records(bytes(data), len(MAGIC), summary_start) if op == 0x06)
        struct.pack_into("<Q", data, pos + 9 + 16, (1 << 30) - 1)
    elif how == "chunk record length":
        pos = next(p for p, op, _ in _records(bytes(data), len(MAGIC), summary_start) if op == 0x06)
        struct.pack_into("<Q", data, pos + 1, (1 << 62))
    elif how == "header length":
        struct.pack_into("<Q", data, len(MAGIC) + 1, (1 << 62))
    else:
        raise AssertionError(how)
    return data


@pytest.mark.parametrize("how", ["metadata index length", "metadata index offset", "summary record length",
                                 "footer summary start", "chunk uncompressed size", "chunk record length",
                                 "header length"])
def test_crafted_lengths_are_refused_not_allocated(valid, tmp_path, how):
    bag = fresh_copy(valid, tmp_path / "bag")
    target = mcap_files(bag)[0]
    target.write_bytes(bytes(craft(bytearray(target.read_bytes()), how)))
    check(bag)


@pytest.mark.parametrize("what", ["garbage", "truncated", "huge"])
def test_a_bad_metadata_yaml_is_refused_clearly(valid, tmp_path, what):
    bag = fresh_copy(valid, tmp_path / "bag")
    meta = bag / "metadata.yaml"
    if what == "garbage":
        meta.write_bytes(bytes(random.Random(7).randrange(256) for _ in range(2000)))
    elif what == "truncated":
        meta.write_text(meta.read_text()[: len(meta.read_text()) // 2])
    else:
        # A sparse 2 GiB file, beyond the address-space limit: refused by its size before it is read.
        with open(meta, "r+b") as f:
            f.truncate(2 << 30)
    for cmd in (["info"], ["sessions"], ["play", "--dry-run"]):
        r = subprocess.run([str(binary("rcp_bag")), *cmd, str(bag)], capture_output=True, text=True, timeout=60,
                           preexec_fn=_limit_memory)
        assert r.returncode in (0, 1) and "panicked" not in r.stderr, (cmd, r.returncode, r.stderr)
        if what == "huge":
            assert r.returncode == 1 and "metadata.yaml" in r.stderr, (cmd, r.stderr)
