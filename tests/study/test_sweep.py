"""Design studies: spec checks, arm variants, serial = cluster, recorded failures, resume."""

from __future__ import annotations

import json
import os

import numpy as np
import pandas as pd
import pytest

import mmm
from mmm.cli import main
from mmm.study import (
    TIMING_COLUMNS,
    SweepSpec,
    arm_xml,
    load_spec,
    plot_strategies,
    read_table,
    sweep,
    write_table,
)

REACHABLE = {"center": [0.7, 0.3], "start": [0.7, 0.1], "samples": 30, "duration": 3.0}
UNREACHABLE = {"center": [1.5, 0.0], "start": [1.5, 0.2], "samples": 30, "duration": 3.0}


def small_spec(**paths):
    return {
        "study": {"name": "small"},
        "arms": [{"urdf": "paper_4dof"}],
        "paths": paths or {"kind": "circles", "circles": [REACHABLE, UNREACHABLE]},
        "simulation": {"strategies": ["none", "full"]},
    }


def _deterministic(df):
    return df[[c for c in df.columns if c not in TIMING_COLUMNS]]


# ------------------------------------------------------------------------------ spec
BAD_SPECS = {
    "unknown section": ({"arms": [{"urdf": "paper_4dof"}], "pathz": {}}, "unknown section"),
    "no arms": ({"paths": {"kind": "circles", "circles": [REACHABLE]}}, "[[arms]]"),
    "arm without urdf": ({"arms": [{}], "paths": {"kind": "circles"}}, "urdf"),
    "unknown arm key": ({"arms": [{"urdf": "x", "mass": 1}], "paths": {}}, "unknown key"),
    "bad override": (
        {"arms": [{"urdf": "x", "overrides": {"stiffness": 1}}], "paths": {}},
        "stiffness",
    ),
    "mass without link": (
        {"arms": [{"urdf": "x", "overrides": {"mass": 1}}], "paths": {}},
        "mass@<link>",
    ),
    "bad path kind": ({"arms": [{"urdf": "x"}], "paths": {"kind": "spiral"}}, "spiral"),
    "circles without entries": ({"arms": [{"urdf": "x"}], "paths": {"kind": "circles"}}, "circles"),
    "bad strategy": (
        {**small_spec(), "simulation": {"strategies": ["all"]}},
        "strategy 'all'",
    ),
    "bad metric": ({**small_spec(), "metrics": ["speed"]}, "unknown metric"),
    "metrics inside [simulation]": (
        {**small_spec(), "simulation": {"strategies": ["full"], "metrics": ["valid"]}},
        "put 'metrics' before the first [table]",
    ),
    "unknown simulation option": (
        {**small_spec(), "simulation": {"strategies": ["full"], "gain": 2}},
        "fields of mmm.SimulationOptions",
    ),
    "empty list": ({**small_spec(), "planner": {"a1": []}}, "non-empty list"),
    "bad sample": ({**small_spec(), "study": {"sample": 0}}, "positive integer"),
}


@pytest.mark.parametrize("case", list(BAD_SPECS))
def test_bad_specs_are_refused_with_what_is_wrong(case):
    data, words = BAD_SPECS[case]
    with pytest.raises(mmm.InputError) as e:
        SweepSpec.from_dict(data).tasks()
    assert words in str(e.value) and "\n" not in str(e.value)


def test_spec_files(tmp_path):
    with pytest.raises(mmm.MissingFileError):
        load_spec(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[arms\nurdf=")
    with pytest.raises(mmm.InputError, match="not valid TOML"):
        load_spec(bad)


def test_the_product_and_a_seeded_sample():
    spec = SweepSpec.from_dict(
        {
            "arms": [{"urdf": "paper_4dof", "overrides": {"EI": [4.0, 5.0, 6.0]}}],
            "paths": {"kind": "random_circles", "count": 4, "seed": 1},
            "planner": {"a2": [0.5, 1.0]},
            "simulation": {"strategies": ["none", "tip", "full"], "feedforward": [False, True]},
        }
    )
    tasks = spec.tasks()
    assert len(tasks) == 3 * 4 * 2
    assert all(len(t.runs) == 3 * 2 for t in tasks)
    assert len({t.task_id for t in tasks}) == len(tasks)
    sub = SweepSpec.from_dict(_as_dict(spec, sample=5))
    picked = sub.tasks()
    assert len(picked) == 5 and {t.task_id for t in picked} <= {t.task_id for t in tasks}
    again = SweepSpec.from_dict(_as_dict(spec, sample=5)).tasks()
    assert [t.task_id for t in again] == [t.task_id for t in picked]


def _as_dict(spec, sample):
    return {
        "study": {"sample": sample, "seed": 3},
        "arms": spec.arms,
        "paths": spec.paths,
        "planner": spec.planner,
        "simulation": spec.simulation,
    }


def test_a_circle_keeps_its_identity_in_a_larger_family(paper_arm):
    a = SweepSpec.from_dict(small_spec(kind="random_circles", count=2, seed=0)).tasks()
    b = SweepSpec.from_dict(small_spec(kind="random_circles", count=3, seed=0)).tasks()
    assert [t.task_id for t in a] == [t.task_id for t in b[:2]]
    # and the circles themselves agree (random_circles draws them one after the other)
    two = mmm.paths.random_circles(paper_arm, 2, 0)
    three = mmm.paths.random_circles(paper_arm, 3, 0)
    for p, q in zip(two, three[:2], strict=True):
        np.testing.assert_array_equal(p.points, q.points)


# ------------------------------------------------------------------------------ arm variants
def test_overrides_change_exactly_what_they_name():
    base = mmm.load("urdf/paper_4dof.urdf")
    stiff = mmm.load(arm_xml("paper_4dof", {"EI@link1": 9.45}))
    assert stiff.flexible[0].EI == pytest.approx(9.45)
    assert stiff.flexible[1].EI == pytest.approx(base.flexible[1].EI)
    assert stiff.hash != base.hash
    heavy = mmm.load(arm_xml("paper_4dof", {"mass@tip": 0.04}))
    i = heavy.model.getFrameId("tip")
    body_b = base.model.inertias[base.model.frames[i].parentJoint]
    body_h = heavy.model.inertias[heavy.model.frames[i].parentJoint]
    # the tip body gained 0.02 kg (the payload doubled), nothing else changed
    assert body_h.mass - body_b.mass == pytest.approx(0.02)
    with pytest.raises(mmm.InputError, match="no <mmm:flexible> on link 'link3'"):
        arm_xml("paper_4dof", {"EI@link3": 1.0})
    with pytest.raises(mmm.InputError, match="positive mass"):
        arm_xml("paper_4dof", {"mass@tip": -1.0})
    with pytest.raises(mmm.MissingFileError, match="neither a file nor a robot name"):
        arm_xml("no_such_arm", {})
    with pytest.raises(mmm.MissingFileError, match="give a URDF path or a bundled arm"):
        arm_xml("ur5_flexible", {})  # a named composition: no URDF file to vary


# ------------------------------------------------------------------------------ running
@pytest.fixture(scope="module")
def serial():
    return sweep(small_spec(), scheduler="serial", progress=False)


def test_failed_tasks_are_rows_with_their_one_line_error(serial):
    df = serial.table
    assert len(df) == 4 and serial.ran == 2 and serial.skipped == 0
    bad = df[df["path.center"] == json.dumps(UNREACHABLE["center"])]
    good = df[df["path.center"] == json.dumps(REACHABLE["center"])]
    assert len(bad) == 2 and len(good) == 2
    assert all(e.startswith("UnreachableError:") and "\n" not in e for e in bad["error"])
    assert bad["tip_error_rms_m"].isna().all()
    assert (good["error"] == "").all() and good["valid"].all()
    full = good[good["strategy"] == "full"].iloc[0]
    none = good[good["strategy"] == "none"].iloc[0]
    assert full["tip_error_rms_m"] < none["tip_error_rms_m"]
    assert serial.failed_rows == 2


def test_a_local_cluster_gives_the_serial_table(serial):
    par = sweep(small_spec(), workers=2, progress=False)
    assert par.scheduler == "local" and par.workers == 2
    pd.testing.assert_frame_equal(_deterministic(par.table), _deterministic(serial.table))


def test_an_existing_scheduler_runs_the_same_code_path(serial):
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, host="127.0.0.1",
                      dashboard_address="127.0.0.1:0", silence_logs=40) as cluster:  # fmt: skip
        remote = sweep(small_spec(), scheduler=cluster.scheduler_address, progress=False)
    assert remote.scheduler == cluster.scheduler_address and remote.workers == 1
    pd.testing.assert_frame_equal(_deterministic(remote.table), _deterministic(serial.table))


@pytest.mark.parametrize("ext", [".parquet", ".csv"])
def test_a_resumed_run_does_not_recompute_finished_tasks(tmp_path, ext, capsys):
    out = tmp_path / f"study{ext}"
    first = sweep(small_spec(kind="random_circles", count=1, seed=0, samples=30, duration=3.0),
                  out, scheduler="serial", progress=False)  # fmt: skip
    assert first.ran == 1
    seen = []
    spec = small_spec(kind="random_circles", count=2, seed=0, samples=30, duration=3.0)
    capsys.readouterr()
    second = sweep(spec, out, scheduler="serial", progress=True, on_row=seen.append)
    assert second.ran == 1 and second.skipped == 1
    # progress through the shared mmm.Progress (piped here: plain lines), of the tasks to run
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith("sweep of 1 tasks: 1/1 (100 %)") and "failed rows" in err[0], err
    assert err[1].startswith("sweep of 1 tasks: done in"), err
    assert {r["task_index"] for r in seen} == {1}  # only the new task ran
    table = read_table(out)
    assert len(table) == 4
    # the first task's rows are the stored ones, timings included (not rerun)
    old = first.table
    np.testing.assert_array_equal(
        table.loc[table["task_index"] == 0, "planning_time_s"].to_numpy(),
        old["planning_time_s"].to_numpy(),
    )
    third = sweep(spec, out, scheduler="serial", progress=True)
    assert third.ran == 0 and third.skipped == 2
    assert capsys.readouterr().err == ""  # nothing to run, nothing to report


def test_a_failed_write_leaves_the_previous_table(tmp_path, monkeypatch):
    out = tmp_path / "t.csv"
    df = pd.DataFrame({"task_id": ["a"], "task_index": [0], "run_index": [0], "error": [""]})
    write_table(df, out)
    before = out.read_bytes()
    umask = os.umask(0)
    os.umask(umask)
    assert out.stat().st_mode & 0o777 == 0o666 & ~umask  # an ordinary file, not mkstemp's 0600

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(pd.DataFrame, "to_csv", boom)
    with pytest.raises(OSError):
        write_table(df.assign(task_id=["b"]), out)
    assert out.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["t.csv"]  # no temporary left behind


def test_out_is_checked_before_any_work(tmp_path):
    with pytest.raises(mmm.OutputError, match=r"'\.xlsx' for a study table; valid: \.csv"):
        sweep(small_spec(), tmp_path / "t.xlsx", scheduler="serial")
    with pytest.raises(mmm.OutputError, match="does not exist"):
        sweep(small_spec(), tmp_path / "missing" / "t.csv", scheduler="serial")
    with pytest.raises(mmm.OutputError, match="is a directory"):
        sweep(small_spec(), tmp_path, scheduler="serial")
    assert not list(tmp_path.iterdir())  # nothing written


def test_strategy_boxplots(serial, tmp_path):
    fig = plot_strategies(serial.table, filename=tmp_path / "box.png")
    ax = fig.axes[0]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["none", "full"]
    assert (tmp_path / "box.png").stat().st_size > 0


def test_cli_sweep(tmp_path, capsys):
    spec = tmp_path / "s.toml"
    spec.write_text(
        '[study]\nname = "cli"\n[[arms]]\nurdf = "paper_4dof"\n'
        '[paths]\nkind = "circles"\n[[paths.circles]]\ncenter = [0.7, 0.3]\n'
        "start = [0.7, 0.1]\nsamples = 30\nduration = 3.0\n"
        '[simulation]\nstrategies = ["none"]\n'
    )
    out = tmp_path / "r.csv"
    assert main(["sweep", str(spec), "--out", str(out), "--serial", "--figure",
                 str(tmp_path / "f.png"), "--markdown"]) == 0  # fmt: skip
    text = capsys.readouterr()
    assert "1 tasks (1 run, 0 already in" in text.out + text.err
    assert "| `none` | 1 | 0 | 0 |" in text.out
    assert len(read_table(out)) == 1 and (tmp_path / "f.png").exists()
    assert main(["sweep", str(spec), "--out", str(tmp_path / "r.txt"), "--serial"]) == 2
    assert "unknown extension '.txt' for a study table; valid: .csv, .parquet" in (
        capsys.readouterr().err
    )


def test_readme_sweep_table_is_the_committed_study():
    """README's robustness table is strategy_table of the committed study table (made by the
    command README shows)."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    csv = root / "docs" / "img" / "sweep" / "robustness.csv"
    text = (root / "README.md").read_text()
    begin, end = "<!-- sweep:begin -->", "<!-- sweep:end -->"
    assert begin in text and end in text, "README lacks the sweep table markers"
    block = text.split(begin, 1)[1].split(end, 1)[0].strip()
    from mmm.study import strategy_table

    table = read_table(csv)
    assert block == strategy_table(table)
    assert len(table) == 800 and set(table["strategy"]) == {"none", "fixed", "tip", "full"}
