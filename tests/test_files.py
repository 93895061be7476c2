"""Atomic writes (:mod:`mmm.files`): a writer killed half-way leaves the previous file intact,
two concurrent writers leave one complete file, a full disk is a one-line user error."""

from __future__ import annotations

import errno
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import mmm
from mmm.files import atomic_write, atomic_write_text, check_output, write_npz

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "urdf" / "paper_4dof.urdf"


def _baseline_plan(seed: int, samples: int = 40) -> mmm.Plan:
    arm = mmm.load(PAPER)
    path = mmm.paths.circle((0.8, 0.2), (1.0, 0.2), samples=samples, duration=2.0)
    return mmm.plan_baseline(arm, path, strategy="fixed", seed=seed)


def _child(code: str, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code), *args],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
    )


KILLED_SAVE = """
import os, signal, sys
import numpy as np
import mmm
from tests.test_files import _baseline_plan

calls = []
real = np.lib.format.write_array

def write_then_die(*a, **k):
    calls.append(1)
    if len(calls) == 3:  # half-way through the archive's members
        sys.stdout.flush()
        os.kill(os.getpid(), signal.SIGKILL)
    return real(*a, **k)

np.lib.format.write_array = write_then_die
_baseline_plan(seed=1).save(sys.argv[1])
"""


@pytest.mark.parametrize("ext", [".npz", ".json"])
def test_a_save_killed_half_way_leaves_the_previous_file_intact(tmp_path, ext):
    target = tmp_path / f"plan{ext}"
    before = _baseline_plan(seed=0)
    before.save(target)
    data = target.read_bytes()
    if ext == ".npz":
        code = KILLED_SAVE
    else:  # JSON: die while the text is being written
        code = KILLED_SAVE.replace(
            "np.lib.format.write_array = write_then_die",
            "import mmm.files as f\n"
            "real_text = f.atomic_write_bytes\n"
            "def half(fn, data):\n"
            "    with f.atomic_write(fn) as fh:\n"
            "        fh.write(data[: len(data) // 2]); fh.flush()\n"
            "        os.kill(os.getpid(), signal.SIGKILL)\n"
            "f.atomic_write_bytes = half",
        )
    r = _child(code, str(target))
    assert r.returncode == -9, r.stderr  # really killed, not finished
    assert target.read_bytes() == data  # the previous file, byte for byte
    back = mmm.Plan.load(target, arm=mmm.load(PAPER))
    assert np.array_equal(back.q, before.q)
    # the killed writer's temporary file is hidden and never mistaken for the plan
    leftovers = [p.name for p in tmp_path.iterdir() if p.name != target.name]
    assert all(n.startswith(f".{target.name}.") and n.endswith(".tmp") for n in leftovers)


CONCURRENT = """
import os, sys, time
from pathlib import Path
from tests.test_files import _baseline_plan
plan = _baseline_plan(seed=int(sys.argv[2]), samples=int(sys.argv[3]))
target = Path(sys.argv[1])
(target.parent / f"ready{sys.argv[2]}").touch()
while not (target.parent / "go").exists():  # both writers start together
    time.sleep(0.001)
for _ in range(int(sys.argv[4])):
    plan.save(target)
"""


def test_two_concurrent_writers_leave_one_complete_file(tmp_path):
    target = tmp_path / "plan.npz"
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", textwrap.dedent(CONCURRENT), str(target), str(seed), n, "100"],
            cwd=ROOT,
            stderr=subprocess.PIPE,
        )
        for seed, n in ((0, "300"), (1, "200"))
    ]
    while not all((tmp_path / f"ready{k}").exists() for k in (0, 1)):
        assert all(p.poll() is None for p in procs), "a writer died before it started"
        time.sleep(0.01)
    (tmp_path / "go").touch()
    arm = mmm.load(PAPER)
    reads = 0
    while any(p.poll() is None for p in procs):  # a reader during the writes: always whole
        if target.exists():
            plan = mmm.Plan.load(target, arm=arm)
            assert len(plan) in (300, 200)
            reads += 1
    for p in procs:
        assert p.wait() == 0, p.stderr.read() if p.stderr else ""
    final = mmm.Plan.load(target, arm=arm)
    expected = {300: _baseline_plan(0, 300), 200: _baseline_plan(1, 200)}[len(final)]
    expected.save(tmp_path / "expected.npz")
    assert target.read_bytes() == (tmp_path / "expected.npz").read_bytes()
    assert [p.name for p in tmp_path.iterdir() if p.suffix == ".tmp"] == []
    assert reads > 0  # the reader saw the file while both wrote


def test_full_disk_is_an_output_error_and_keeps_the_old_file(tmp_path, monkeypatch):
    target = tmp_path / "a.txt"
    target.write_text("old")

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(mmm.OutputError, match="no space left") as info:
        atomic_write_text(target, "new")
    assert "\n" not in str(info.value)
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]


def test_an_exception_inside_the_block_leaves_the_target_alone(tmp_path):
    target = tmp_path / "a.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError), atomic_write(target, "w") as fh:
        fh.write("half")
        raise RuntimeError("stop")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]


def test_permissions_are_those_of_a_plain_open(tmp_path):
    plain = tmp_path / "plain.txt"
    plain.write_text("x")
    atomic_write_text(tmp_path / "atomic.txt", "x")
    assert (tmp_path / "atomic.txt").stat().st_mode == plain.stat().st_mode


def test_check_output(tmp_path):
    assert check_output(tmp_path / "a.json", (".json",)) == tmp_path / "a.json"
    with pytest.raises(mmm.OutputError, match="does not exist"):
        check_output(tmp_path / "no" / "a.json", (".json",))
    with pytest.raises(mmm.OutputError, match="unknown extension"):
        check_output(tmp_path / "a", (".json",))
    with pytest.raises(mmm.OutputError, match="directory"):
        check_output(tmp_path, (".json",))


def test_write_npz_is_deterministic_and_readable_by_numpy(tmp_path):
    arrays = {"b": np.arange(5.0), "a": np.eye(2), "s": np.array("text")}
    with open(tmp_path / "1.npz", "wb") as fh:
        write_npz(fh, arrays, compress=True)
    with open(tmp_path / "2.npz", "wb") as fh:
        write_npz(fh, dict(reversed(arrays.items())), compress=True)
    assert (tmp_path / "1.npz").read_bytes() == (tmp_path / "2.npz").read_bytes()
    with np.load(tmp_path / "1.npz", allow_pickle=False) as z:
        assert sorted(z.files) == ["a", "b", "s"]
        assert np.array_equal(z["a"], np.eye(2)) and str(z["s"]) == "text"
