"""README's speed figures are those of the committed benchmark outputs (benchmarks/results/).

The benchmarks print figures (no pass/fail); their outputs from the run quoted in README are
committed, and this test fails when README's Speed table or the sweep paragraph disagrees
with them.  To refresh: rerun the benchmark, save its output there, update README.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
README = (ROOT / "README.md").read_text()


def _speed_table() -> str:
    block = README.split("## Speed", 1)[1]
    return block.split("\n\n", 2)[1]


def _find(pattern: str, text: str) -> re.Match[str]:
    m = re.search(pattern, text)
    assert m, f"pattern {pattern!r} not found"
    return m


def test_plan_speed_row():
    out = (RESULTS / "plan_speed.txt").read_text()
    table = _speed_table()
    whole = _find(r"default whole-path plan .*?: ([\d.]+) s wall, ([\d.]+) s CPU", out)
    totals = _find(r"sum_k \(a2 Ie - a1 Ic\): ([-\d.]+), the GA's ([-\d.]+)", out)
    assert (
        f"| {whole.group(1)} s (wall = CPU); total objective {totals.group(1)} against the "
        f"paper's GA's {totals.group(2)}" in table
    )
    ga = _find(r"GA default \(pop 48, 4 islands\)\s+([\d.]+)\s+([\d.]+)\s+\d+\s+[\d,]+\s+([\d.]+)"
               r"\s+([\d.]+)", out)  # fmt: skip
    assert f"| {ga.group(1)} s; {float(ga.group(3)):.0f}x a per-candidate" in table
    assert f"{float(ga.group(4)):.1f}x less CPU than the exhaustive grid" in table
    assert "load average 0.70 at start" in out and "idle" in README.split("## Speed", 1)[1][:200]


def test_sim_speed_rows():
    out = (RESULTS / "sim_speed.txt").read_text()
    table = _speed_table()
    ext = _find(r"n_segments= 8 rk4-extrapolated:\s+([\d.]+)x real time .*?([\d.]+)x per CPU", out)
    rk4 = _find(r"n_segments= 8 rk4 \s*:\s+([\d.]+)x real time", out)
    assert f"{ext.group(1)}x real time ({ext.group(2)}x per CPU second)" in table
    assert f"{rk4.group(1)}x with exact RK4" in table
    levels = [
        _find(rf"{name}\s+\(n_segments=\s*\d+.*?:\s+([\d.]+)x real time \(wall\),\s+([\d.]+)x", out)
        for name in ("fast", "default", "fine")
    ]
    walls = ", ".join(f"{m.group(1)}x" for m in levels)
    cpus = ", ".join(f"{m.group(2)}x" for m in levels)
    assert f"{walls} real time ({cpus} per CPU second)" in table


def test_sweep_speed_paragraph():
    small = (RESULTS / "sweep_speed_24.txt").read_text()
    large = (RESULTS / "sweep_speed_100.txt").read_text()
    for out, n in ((small, 24), (large, 100)):
        m = _find(r"speed-up ([\d.]+)x; same table: True", out)
        assert f"{float(m.group(1)):.1f}x" in README, (n, m.group(1))
    docs = (ROOT / "docs" / "sweep.md").read_text()
    s = _find(r"serial:\s+([\d.]+) s wall", small)
    c = _find(r"local cluster, 2 workers:\s+([\d.]+) s wall", small)
    assert f"24 circles, serial {s.group(1)} s" in docs and f"local cluster {c.group(1)} s" in docs


def _robot_runs() -> tuple[dict[str, list[float]], dict[str, float], list[float], list[float]]:
    """plan_speed_robots.txt: per robot the full-path CPU ms of each run, the 5-sample figure,
    the limited / continuous ratios of the full runs and the load averages of every run."""
    out = (RESULTS / "plan_speed_robots.txt").read_text()
    full: dict[str, list[float]] = {}
    short: dict[str, float] = {}
    ratios, loads = [], []
    for run in out.split("$ python benchmarks/plan_speed.py")[1:]:
        loads += [float(x) for x in re.findall(r"load average (?:at end )?([\d.]+)", run)]
        rows = re.findall(r"^(\S.*?)\s+(\d+)\s+([\d.]+)\s+\w+Evaluator$", run, re.M)
        assert len(rows) == 4, run
        for name, samples, ms in rows:
            if int(samples) == 5:
                short[name] = float(ms)
            else:
                full.setdefault(name, []).append(float(ms))
        if all(int(s) != 5 for _, s, _ in rows):
            ratios.append(float(_find(r"limited / continuous: ([\d.]+)", run).group(1)))
    return full, short, ratios, loads


def test_robot_rows():
    """README's robot table: the 5-sample figure, then the median and range of the full runs."""
    full, short, ratios, loads = _robot_runs()
    block = README.split("## Speed", 1)[1].split("## Design studies", 1)[0]
    assert len(ratios) == 4 and all(len(v) == 4 for v in full.values())
    for name, row in (
        ("paper arm, continuous joints", "| paper arm, continuous joints, 20-sample circle |"),
        ("paper arm, limited revolute joints", "| paper arm, limited revolute joints (+-2.8 rad)"),
        ("spatial 3 + 3 arm", "| spatial 3 + 3 arm (`spatial_6dof`), 30-sample 3-D circle |"),
        ("UR5 example (ur5_flexible)", "| UR5 example (`ur5_flexible`), 30-sample 3-D circle |"),
    ):
        line = next(x for x in block.splitlines() if x.startswith(row))
        v = full[name]
        cells = f"| {short[name]:.0f} | {np.median(v):.0f} ({min(v):.0f}-{max(v):.0f})"
        assert cells in line, (line, cells)
    assert f"limited / continuous {min(ratios):.2f}-{max(ratios):.2f}" in block
    assert f"load average was {min(loads):.1f}-{max(loads):.1f}" in block
    assert (
        max(np.median(full["spatial 3 + 3 arm"]), np.median(full["UR5 example (ur5_flexible)"]))
        <= 50
    )


def test_industrial_plan_speed_sentence():
    """README's planning speed of the issue-12 examples against their benchmark output."""
    out = (RESULTS / "plan_speed_industrial.txt").read_text()
    ga = _find(r"whole UR5 macro \+ micro_3dof \(GA\)\s+\d+\s+([\d.]+)", out)
    pose = _find(r"boom \+ whole UR5, pose task \(plan_pose\)\s+\d+\s+([\d.]+)", out)
    plan = _find(r"boom \+ whole UR5, pose task \(mmm\.plan\)\s+\d+\s+([\d.]+)", out)
    load = _find(r"load average ([\d.]+) at start", out)
    text = " ".join(README.split())
    assert f"(GA) {ga.group(1)} ms" in text
    assert f"(`plan_pose`) {pose.group(1)} ms" in text
    assert f"batched `PoseEvaluator`) {plan.group(1)} ms" in text
    assert f"load average {load.group(1)} at start" in text


def test_self_motion_gain_sentence():
    """docs/redundancy.md's redundant-micro self-motion gain against its benchmark output."""
    out = (RESULTS / "self_motion_gain.txt").read_text()
    m = _find(r"gain: median ([-\d.]+) %, max ([-\d.]+) %", out)
    doc = " ".join((ROOT / "docs" / "redundancy.md").read_text().split())
    assert f"gain median {m.group(1)} %, max {m.group(2)} %" in doc
