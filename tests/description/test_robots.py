"""Robots by name: bundled arms, named compositions and example-robot-data robots, in the API
(``mmm.load``, ``mmm.compose``) and on the command line (``mmm list``, ``mmm info NAME``,
``mmm compose``, ``mmm plan NAME --population ...``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import load_example

import mmm
from mmm.cli import main
from mmm.description import bundled, resolve, robots

ROOT = Path(__file__).resolve().parents[2]
Q6 = np.array([0.3, -1.2, 1.6, 0.0, 0.9, -1.4])
WRIST = pin.SE3(pin.utils.rotate("y", -np.pi / 2), np.zeros(3))


def _ur5_example() -> mmm.Arm:
    return load_example("ur5").ur5_arm()


@pytest.mark.parametrize("name", ["paper_4dof", "paper_4dof.urdf", "spatial_6dof", "deluca_2link"])
def test_load_by_name_is_the_bundled_file(name):
    by_name = mmm.load(name)
    stem = name.removesuffix(".urdf")
    by_path = mmm.load(bundled(stem + ".urdf"))
    assert by_name.joint_names == by_path.joint_names
    assert by_name.urdf_xml == by_path.urdf_xml
    q = np.linspace(-1.0, 1.0, by_path.n_joints)
    np.testing.assert_array_equal(by_name.tip(q), by_path.tip(q))


def test_an_existing_file_wins_over_a_name(tmp_path, monkeypatch):
    xml = bundled("paper_4dof.urdf").read_text().replace('EI="4.725"', 'EI="9.0"', 1)
    (tmp_path / "paper_4dof").write_text(xml)
    monkeypatch.chdir(tmp_path)
    assert mmm.load("paper_4dof").flexible[0].EI == 9.0


def test_unknown_name_lists_the_names():
    with pytest.raises(mmm.MissingFileError, match=r"'papr_4dof' is neither .*'paper_4dof'"):
        mmm.load("papr_4dof")
    with pytest.raises(mmm.MissingFileError, match="does not exist"):
        mmm.load("no/such/arm.urdf")


def test_sidecar_by_bundled_name():
    plain = bundled("paper_4dof.urdf").read_text()
    start, end = plain.index("<mmm:arm"), plain.index("/>", plain.index("<mmm:arm")) + 2
    plain = plain[:start] + plain[end:]
    plain = "\n".join(line for line in plain.splitlines() if "<mmm:flexible" not in line)
    arm = mmm.load(plain, annotations="paper_4dof")
    ref = mmm.load("paper_4dof")
    assert [f.EI for f in arm.flexible] == [f.EI for f in ref.flexible]
    np.testing.assert_array_equal(arm.tip(np.ones(4)), ref.tip(np.ones(4)))


def test_compose_example_robot_data_by_name_resolves_meshes():
    arm = mmm.compose(
        "ur5", "micro_3dof", "wrist_1_joint", "ur5_flexible", replace=True, placement=WRIST
    )
    share = str(mmm.example_robot_data_dir())
    assert share in arm.description.package_dirs
    uris = [u.split('"')[0] for u in arm.urdf_xml.split('filename="package://')[1:]]
    assert uris and all(
        any((Path(d) / u).is_file() for d in arm.description.package_dirs) for u in uris
    )
    ref = _ur5_example()
    np.testing.assert_allclose(arm.tip(Q6), ref.tip(Q6), atol=1e-15)
    assert [f.EI for f in arm.flexible] == [f.EI for f in ref.flexible]


def test_named_composition_is_the_example():
    arm, ref = mmm.load("ur5_flexible"), _ur5_example()
    assert arm.joint_names == ref.joint_names
    np.testing.assert_allclose(arm.tip(Q6), ref.tip(Q6), atol=1e-15)
    np.testing.assert_allclose(arm.deflection_jacobian(Q6), ref.deflection_jacobian(Q6), atol=1e-12)


def test_robot_list_and_resolution():
    entries = {e.name: e for e in robots()}
    for name in ("paper_4dof", "spatial_6dof", "micro_3dof", "ur5_flexible", "ur5", "panda"):
        assert name in entries and entries[name].summary
    assert entries["ur5"].kind == "example-robot-data"
    assert resolve("ur5").path.name == "ur5_robot.urdf"
    assert resolve("ur5_flexible").composition is not None
    assert "ur5_robot" not in entries  # one line per robot


def test_cli_list_info_compose_and_plan_by_name(tmp_path, capsys):
    assert main(["list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    names = [line.split()[0] for line in lines if not line.startswith("(")]
    assert names == [e.name for e in robots(include_example_robot_data=False)]
    assert main(["list", "--all"]) == 0
    assert any(line.startswith("ur5 ") for line in capsys.readouterr().out.splitlines())

    assert main(["info", "paper_4dof"]) == 0
    out = capsys.readouterr().out
    assert "arm 'paper_4dof'" in out and "joint3" in out

    combined = tmp_path / "ur5_micro.urdf"
    argv = ["compose", "ur5", "micro_3dof", "wrist_1_joint", "--replace"]
    argv += ["--rpy", "0", repr(-np.pi / 2), "0", "--annotations", "ur5_flexible"]
    assert main([*argv, "--out", str(combined), "-q"]) == 0
    arm = mmm.load(combined)
    np.testing.assert_allclose(arm.tip(Q6), mmm.load("ur5_flexible").tip(Q6), atol=1e-12)
    # the output is checked before any work (one-line error, exit 2), written atomically
    capsys.readouterr()
    assert main([*argv, "--out", str(tmp_path / "no" / "x.urdf"), "-q"]) == 2
    assert main([*argv, "--out", str(tmp_path / "x.txt"), "-q"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert "folder" in err[0] and "does not exist" in err[0]
    assert "unknown extension '.txt' for a URDF" in err[1]
    assert not list(tmp_path.glob(".*.tmp"))

    plan = tmp_path / "p.json"
    argv = ["plan", "paper_4dof", "--circle", "0.8", "0.2", "--start", "1.0", "0.2"]
    argv += ["--samples", "6", "--optimizer", "ga", "--population", "12", "--generations", "5"]
    argv += ["--bits", "5", "--out", str(plan), "-q"]
    assert main(argv) == 0
    settings = mmm.Plan.load(plan).settings
    assert (settings["population"], settings["generations"], settings["bits"]) == (12, 5, 5)
    with pytest.raises(SystemExit) as exc:  # argparse refuses it: one line, exit 2
        main([*argv[:-3], "--population", "0", "--out", str(plan), "-q"])
    assert exc.value.code == 2
