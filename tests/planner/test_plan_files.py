"""The plan and simulation file schemas (docs/files.md), read with plain json / numpy / csv
(and pandas when installed), and byte-identical files for the same seed."""

from __future__ import annotations

import csv
import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

import mmm
from mmm.planner.plan_file import FORMAT_VERSION, UNITS, csv_columns, sidecar_of

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "urdf" / "paper_4dof.urdf"
FAST = {"optimizer": "ga", "generations": 5, "population": 16}


@pytest.fixture(scope="module")
def arm():
    return mmm.load(PAPER)


@pytest.fixture(scope="module")
def path():
    return mmm.paths.circle((0.8, 0.2), (1.0, 0.2), samples=15, duration=2.0)


@pytest.fixture(scope="module")
def plan(arm, path):
    return mmm.plan(arm, path, seed=3, **FAST)


def test_json_schema_with_plain_json(tmp_path, plan, arm):
    d = json.loads(plan.save(tmp_path / "p.json").read_text())
    assert d["format"] == "mmm-plan" and d["format_version"] == FORMAT_VERSION
    assert d["joint_names"] == list(arm.joint_names)
    assert d["n_samples"] == len(plan) and d["task_dim"] == 2
    assert d["arm_hash"] == arm.hash
    assert d["units"]["q"].startswith("rad") and d["units"]["t"] == "s"
    assert set(UNITS) <= set(d)  # every array is there, with its unit
    assert np.array(d["q"]).shape == (len(plan), arm.n_joints)
    assert np.array_equal(np.array(d["qd"]), plan.velocities)
    assert np.array_equal(np.array(d["t"]), plan.t)
    assert np.array_equal(np.array(d["points"]), plan.path.points)
    assert "planning_time_s" not in json.dumps(d)  # timings are not deterministic content


def test_npz_schema_with_plain_numpy(tmp_path, plan, arm):
    with np.load(plan.save(tmp_path / "p.npz"), allow_pickle=False) as z:
        meta = json.loads(str(z["meta"]))
        assert meta["joint_names"] == list(arm.joint_names)
        assert set(UNITS) | {"meta"} == set(z.files)
        assert np.array_equal(z["q"], plan.q) and np.array_equal(z["qd"], plan.velocities)
        assert z["branches"].dtype.kind == "i"


def test_csv_header_and_sidecar_with_numpy_and_csv(tmp_path, plan, arm):
    fn = plan.save(tmp_path / "p.csv")
    meta = json.loads(sidecar_of(fn).read_text())
    assert sidecar_of(fn).name == "p.meta.json" and meta["n_samples"] == len(plan)
    header = fn.read_text().splitlines()[0].split(",")
    names = list(arm.joint_names)
    assert header[: 1 + 2 * len(names)] == ["t", *names, *(f"{j}_vel" for j in names)]
    assert header[1 + 2 * len(names) : 3 + 2 * len(names)] == ["p_x", "p_y"]
    assert header == csv_columns(names, 2, plan.fitness_history.shape[1])
    g = np.genfromtxt(fn, delimiter=",", names=True)
    assert g.shape == (len(plan),)
    assert np.array_equal(g["t"], plan.t)
    for k, j in enumerate(names):
        assert np.array_equal(g[j], plan.q[:, k])
        assert np.array_equal(g[f"{j}_vel"], plan.velocities[:, k])
    assert np.array_equal(g["p_x"], plan.path.points[:, 0])
    rows = list(csv.DictReader(fn.open()))
    assert len(rows) == len(plan) and float(rows[4]["Ic"]) == plan.compensability[4]


@pytest.mark.skipif(importlib.util.find_spec("pandas") is None, reason="pandas not installed")
def test_csv_with_pandas(tmp_path, plan, arm):  # pragma: no cover - pandas is optional
    import pandas as pd

    df = pd.read_csv(plan.save(tmp_path / "p.csv"))
    assert list(df.columns[:3]) == ["t", *arm.joint_names[:2]]
    assert np.array_equal(df["joint1"].to_numpy(), plan.q[:, 0])


@pytest.mark.parametrize("ext", [".json", ".npz", ".csv"])
def test_same_seed_gives_byte_identical_files(tmp_path, arm, path, plan, ext):
    again = mmm.plan(arm, path, seed=3, **FAST)
    assert again.timings["planning_time_s"] > 0  # timed, but not written
    a, b = plan.save(tmp_path / f"a{ext}"), again.save(tmp_path / f"b{ext}")
    assert a.read_bytes() == b.read_bytes()
    if ext == ".csv":
        assert sidecar_of(a).read_bytes() == sidecar_of(b).read_bytes()
    other = mmm.plan(arm, path, seed=4, **FAST).save(tmp_path / f"c{ext}")
    assert other.read_bytes() != a.read_bytes()


def test_timings_only_on_request(tmp_path, plan):
    d = json.loads(plan.save(tmp_path / "t.json", timings=True).read_text())
    assert d["timings"]["planning_time_s"] == plan.timings["planning_time_s"]
    assert mmm.Plan.load(tmp_path / "t.json").timings == plan.timings


@pytest.mark.parametrize("ext", [".json", ".npz", ".csv"])
def test_round_trip_checks_the_arm(tmp_path, plan, arm, ext):
    back = mmm.Plan.load(plan.save(tmp_path / f"r{ext}"), arm=arm)
    assert back.joint_names == arm.joint_names
    assert np.array_equal(back.q, plan.q)
    assert np.array_equal(back.velocities, plan.velocities)


def test_simulation_schema_with_plain_numpy(tmp_path, plan, arm):
    sim = mmm.simulate(arm, plan, dt=2e-3, duration=0.1)
    assert "samples" in repr(sim) and len(repr(sim)) < 200  # a short repr
    with np.load(sim.save(tmp_path / "s.npz"), allow_pickle=False) as z:
        meta = json.loads(str(z["meta"]))
        assert meta["format"] == "mmm-simulation" and meta["format_version"] == 2
        assert meta["joint_names"] == list(arm.joint_names)
        assert meta["n_samples"] == len(sim.t) == len(z["t"])
        assert meta["units"]["tau"].startswith("N m")
        assert np.array_equal(z["q"], sim.q)
    back = mmm.Simulation.load(tmp_path / "s.npz")
    assert back.joint_names == arm.joint_names and np.array_equal(back.tip, sim.tip)
    assert back.tip_error_rms == sim.tip_error_rms


def test_docs_show_the_csv_header_mmm_writes(arm):
    text = (ROOT / "docs" / "files.md").read_text()
    assert ",".join(csv_columns(list(arm.joint_names), 2, 0)) in text
    for key in UNITS:
        assert f"`{key}`" in text, key


def test_short_reprs(plan):
    for r in (repr(plan), repr(plan.path)):
        assert len(r) < 120 and "array" not in r and "\n" not in r
    assert "15 samples" in repr(plan.path)


def test_memory_estimate_bounds_the_real_result(plan, arm):
    from mmm.simulation.result import check_memory, memory_estimate

    sim = mmm.simulate(arm, plan, dt=2e-3, duration=0.2)
    real = sum(np.asarray(getattr(sim, k)).nbytes for k in mmm.Simulation._ARRAYS)
    n_modes = sim.modal.shape[1]
    est = memory_estimate(len(sim.t), arm.n_joints, n_modes, arm.n_deflection, arm.task_dim)
    assert real <= est <= 20 * real
    assert memory_estimate(2 * len(sim.t), arm.n_joints, n_modes, 4, 2) == 2 * memory_estimate(
        len(sim.t), arm.n_joints, n_modes, 4, 2
    )
    assert check_memory(100, 4, 4, 4, 2, available=10**9) == memory_estimate(100, 4, 4, 4, 2)
    with pytest.raises(mmm.OutputError, match="GB"):
        check_memory(10**9, 4, 4, 4, 2, available=10**9)


def test_a_plan_made_without_joint_names_round_trips(tmp_path, plan, arm):
    import dataclasses

    bare = dataclasses.replace(plan, joint_names=())
    back = mmm.Plan.load(bare.save(tmp_path / "bare.csv"), arm=arm)
    assert back.joint_names == ("q0", "q1", "q2", "q3")
    renamed = dataclasses.replace(plan, joint_names=("a", "b", "c", "d"))
    with pytest.raises(mmm.ArmMismatchError, match="joints"):
        mmm.Plan.load(renamed.save(tmp_path / "renamed.json"), arm=arm)


@pytest.fixture(scope="module")
def pose_plan():
    """A spatial plan whose path carries a tip orientation per sample (a pose path)."""
    import dataclasses

    from scipy.spatial.transform import Rotation

    arm = mmm.load("spatial_6dof")
    path = mmm.paths.circle([0.5, 0.2, 0.4], [0.6, 0.2, 0.4], samples=5, duration=6.0)
    plan = mmm.plan(arm, path, seed=0, check_limits=False)
    R = Rotation.from_rotvec(np.random.default_rng(1).normal(0, 1, (5, 3))).as_matrix()
    return dataclasses.replace(plan, path=plan.path.with_orientations(R))


@pytest.mark.parametrize("ext", [".json", ".npz", ".csv"])
def test_pose_paths_keep_their_orientations(tmp_path, pose_plan, ext):
    """Orientations round-trip exactly in every format; position plans do not get the key."""
    fn = tmp_path / f"pose{ext}"
    pose_plan.save(fn)
    back = mmm.Plan.load(fn)
    np.testing.assert_array_equal(back.path.orientations, pose_plan.path.orientations)
    np.testing.assert_array_equal(back.q, pose_plan.q)
    meta = (
        json.loads((sidecar_of(fn) if ext == ".csv" else fn).read_text()) if ext != ".npz" else None
    )
    if meta is not None:
        assert meta["has_orientations"] is True and "orientations" in meta["units"]


def test_pose_csv_columns_read_with_plain_csv(tmp_path, pose_plan):
    fn = tmp_path / "pose.csv"
    pose_plan.save(fn)
    rows = list(csv.DictReader(fn.read_text().splitlines()))
    R = np.array([[float(r[f"R_{i}{j}"]) for i in range(3) for j in range(3)] for r in rows])
    np.testing.assert_array_equal(R.reshape(-1, 3, 3), pose_plan.path.orientations)
    names = list(rows[0])
    assert names.index("R_00") == names.index("p_z") + 1


def test_damaged_orientations_are_refused(tmp_path, pose_plan):
    """An edited orientation breaks the checksum; a non-rotation is named."""
    fn = tmp_path / "pose.json"
    pose_plan.save(fn)
    d = json.loads(fn.read_text())
    d["orientations"][2][0][0] += 1e-3
    fn.write_text(json.dumps(d))
    with pytest.raises(mmm.PlanFileError, match="row 2 is not a rotation"):
        mmm.Plan.load(fn)
    d["orientations"][2][0][0] -= 1e-3
    d["orientations"][3] = np.diag([1.0, -1.0, -1.0]).tolist()  # a rotation, but edited
    fn.write_text(json.dumps(d))
    with pytest.raises(mmm.PlanFileError, match="checksum"):
        mmm.Plan.load(fn)
