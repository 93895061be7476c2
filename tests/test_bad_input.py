"""A table of bad inputs: each gives exit status 2 (CLI) or an ``MmmError`` (API), with a
one-line message that names the culprit.  (Issue 13, "Trustworthy files and errors".)"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import re
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import mmm
from mmm.cli import main
from mmm.files import array_checksum, atomic_write, check_output
from mmm.planner.plan_file import ARRAYS, sidecar_of

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "urdf" / "paper_4dof.urdf"
SIDECAR = ROOT / "urdf" / "paper_4dof.toml"
CIRCLE = ["--circle", "0.8", "0.2", "--start", "1.0", "0.2"]


# ---------------------------------------------------------------------------------- files
@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Any]:
    d = tmp_path_factory.mktemp("bad")
    xml = PAPER.read_text()
    plain = re.sub(r"<mmm:[^>]*/>", "", xml)
    f: dict[str, Any] = {"dir": d}

    def write(name: str, content: str | bytes) -> str:
        p = d / name
        if isinstance(content, bytes):
            p.write_bytes(content)
        else:
            p.write_text(content)
        return str(p)

    f["plain"] = write("plain.urdf", plain)
    f["binary_urdf"] = write("binary.urdf", b"\x89PNG\r\n\x1a\n\x00\x00\xff\xfe" * 20)
    f["latin1_urdf"] = write(
        "latin1.urdf",
        xml.replace("<robot", "<!-- bras flexible, réalisé -->\n<robot").encode("latin-1"),
    )
    f["heavy"] = write(
        "heavy.urdf", xml.replace('<mass value="0.1215"/>', '<mass value="heavy"/>', 1)
    )
    f["nan_izz"] = write("nan_izz.urdf", xml.replace('izz="2.531e-3"', 'izz="nan"', 1))
    f["neg_mass"] = write(
        "neg_mass.urdf", xml.replace('<mass value="0.1215"/>', '<mass value="-1"/>', 1)
    )
    f["html"] = write("page.urdf", "<!DOCTYPE html><html><body><p>not a robot</p></body></html>")
    f["empty_urdf"] = write("empty.urdf", "")
    f["ei_underscore"] = write("ei_us.urdf", xml.replace('EI="4.725"', 'EI="4_725"', 1))
    f["ei_text"] = write("ei_text.urdf", xml.replace('EI="4.725"', 'EI="stiff"', 1))
    f["modes_float"] = write("modes.urdf", xml.replace('modes="2"', 'modes="2.5"', 1))
    f["damping_big"] = write("damping.urdf", xml.replace('damping="0.02"', 'damping="1.5"', 1))
    f["ei_nan"] = write("ei_nan.urdf", xml.replace('EI="4.725"', 'EI="nan"', 1))
    side = SIDECAR.read_text()
    f["binary_toml"] = write("binary.toml", b"\x00\xff\xfe\x00 binary" * 10)
    f["flex_scalar"] = write("flex_scalar.toml", "flexible = 3\n")
    f["flex_entry"] = write("flex_entry.toml", "[flexible]\nlink1 = 3\n")
    f["ei_true"] = write("ei_true.toml", side.replace("EI = 4.725", "EI = true", 1))
    f["ei_string"] = write("ei_string.toml", side.replace("EI = 4.725", 'EI = "4.725"', 1))
    f["ei_nan_toml"] = write("ei_nan.toml", side.replace("EI = 4.725", "EI = nan", 1))
    f["modes_2_0"] = write("modes.toml", side.replace("modes = 2", "modes = 2.0", 1))
    f["bad_toml"] = write("bad.toml", "[arm\nmacro = 1\n")
    f["unknown_table"] = write("unknown.toml", "[robot]\nname = 'x'\n")
    f["txt_sidecar"] = write("sidecar.txt", side)
    f["other_urdf"] = write("other.urdf", xml.replace('EI="4.725"', 'EI="9.0"', 1))

    # plans: a real one, and damaged copies of it
    arm = mmm.load(PAPER)
    path = mmm.paths.circle((0.8, 0.2), (1.0, 0.2), samples=12, duration=2.0)
    plan = mmm.plan(arm, path, seed=0, optimizer="ga", generations=4, population=16)
    f["plan"] = plan
    f["json"] = str(plan.save(d / "plan.json"))
    f["npz"] = str(plan.save(d / "plan.npz"))
    f["csv"] = str(plan.save(d / "plan.csv"))
    good = json.loads(Path(f["json"]).read_text())

    def dump(name: str, obj: Any, fix: bool = False) -> str:
        if fix:  # a consistent file: checksum recomputed over the (edited) arrays
            obj["checksum"] = array_checksum({k: np.asarray(obj[k]) for k in ARRAYS}, ARRAYS)
        return write(name, json.dumps(obj))

    f["list_plan"] = write("list.json", "[1, 2, 3]")
    f["null_plan"] = write("null.json", "null")
    f["empty_plan"] = write("empty.json", "")
    f["truncated_json"] = write("trunc.json", Path(f["json"]).read_text()[:500])
    f["no_hash"] = dump("no_hash.json", {k: v for k, v in good.items() if k != "arm_hash"})
    short = dict(good, q=[row[:3] for row in good["q"]])
    f["short_q"] = dump("short_q.json", short)
    nan_q = json.loads(json.dumps(good))
    nan_q["q"][3][1] = float("nan")
    f["nan_q"] = dump("nan_q.json", nan_q)
    edited = json.loads(json.dumps(good))
    edited["q"][5][0] += 1e-3
    f["edited_q"] = dump("edited_q.json", edited)
    off = json.loads(json.dumps(good))
    off["q"][5][0] += 0.05
    f["off_path"] = dump("off_path.json", off, fix=True)
    branches = json.loads(json.dumps(good))
    branches["branches"][2][0] = 0
    f["bad_branch"] = dump("branch.json", branches, fix=True)
    f["old_format"] = dump(
        "old.json", {k: v for k, v in good.items() if k not in ("format_version",)}
    )
    f["future_format"] = dump("future.json", dict(good, format_version=3))
    f["sim_format"] = dump("simfmt.json", dict(good, format="mmm-simulation"))
    f["plan_dir"] = str(d / "a_plan_dir.json")
    Path(f["plan_dir"]).mkdir()
    f["txt_plan"] = write("plan.txt", "t,q\n0,1\n")
    f["binary_json"] = write("binary.json", b"\xff\xfe\x00\x01" * 50)
    # 3-D points for a planar arm: a consistent file, made for the right arm
    p3 = mmm.Path(
        np.column_stack([path.points, np.zeros(len(path))]), path.t, "waypoints", path.params
    )
    dp3 = np.column_stack([plan.division_points, np.zeros(len(path))])
    f["points_3d"] = str(
        dataclasses.replace(plan, path=p3, division_points=dp3).save(d / "p3.json")
    )
    lines = Path(f["csv"]).read_text().splitlines(keepends=True)
    f["csv_header_only"] = write("header_only.csv", lines[0])
    Path(sidecar_of(f["csv_header_only"])).write_text(Path(sidecar_of(f["csv"])).read_text())
    f["csv_cut"] = write("cut.csv", "".join(lines[:8]))
    Path(sidecar_of(f["csv_cut"])).write_text(Path(sidecar_of(f["csv"])).read_text())
    f["csv_swapped"] = write("swapped.csv", "".join([lines[0], lines[2], lines[1], *lines[3:]]))
    Path(sidecar_of(f["csv_swapped"])).write_text(Path(sidecar_of(f["csv"])).read_text())
    f["csv_no_sidecar"] = write("lonely.csv", "".join(lines))
    raw = Path(f["npz"]).read_bytes()
    f["npz_truncated"] = write("trunc.npz", raw[: len(raw) // 2])
    f["npz_empty"] = write("empty.npz", b"")
    f["other_plan"] = str(
        mmm.plan(
            mmm.load(f["other_urdf"]), path, seed=0, optimizer="ga", generations=3, population=16
        ).save(d / "other_plan.json")
    )
    # a short simulation file and damaged copies
    sim = mmm.simulate(arm, plan, dt=2e-3, duration=0.2)
    f["sim"] = str(sim.save(d / "sim.npz"))
    raw = Path(f["sim"]).read_bytes()
    f["sim_truncated"] = write("sim_trunc.npz", raw[: len(raw) // 3])
    f["sim_other_arm"] = str(dataclasses.replace(sim, arm_hash="0" * 64).save(d / "sim_other.npz"))
    f["waypoints_bad"] = write("points.txt", "0.8 0.2\nhello world\n")
    f["existing_file"] = write("results.txt", "not a folder")
    f["outdir"] = str(d / "out_is_a_dir.json")
    Path(f["outdir"]).mkdir()
    return f


# ---------------------------------------------------------------------------------- the table
def _plan_with(kwargs: dict[str, Any], f: dict[str, Any]) -> Any:
    return mmm.plan(mmm.load(PAPER), f["plan"].path, optimizer="grid", **kwargs)


def _simulate_argv(key: str, f: dict[str, Any]) -> list[str]:
    return ["simulate", str(PAPER), f[key], "--out", str(f["dir"] / "s.npz")]


# (id, argv builder, key words of the one-line message)
CLI: list[tuple[str, Callable[[dict[str, Any]], list[str]], list[str]]] = [
    # URDF files
    ("binary-urdf", lambda f: ["info", f["binary_urdf"]], ["not UTF-8", "binary.urdf"]),
    ("latin1-urdf", lambda f: ["info", f["latin1_urdf"]], ["not UTF-8", "latin1.urdf"]),
    ("mass-heavy", lambda f: ["info", f["heavy"]], ["link1", "mass", "heavy", "not numeric"]),
    ("izz-nan", lambda f: ["info", f["nan_izz"]], ["link1", "izz", "finite"]),
    ("mass-negative", lambda f: ["info", f["neg_mass"]], ["link1", "mass", ">= 0"]),
    ("html-as-urdf", lambda f: ["info", f["html"]], ["page.urdf", "robot"]),
    ("empty-urdf", lambda f: ["info", f["empty_urdf"]], ["empty.urdf"]),
    ("urdf-is-dir", lambda f: ["info", str(f["dir"])], ["directory"]),
    (
        "urdf-missing",
        lambda f: ["info", str(f["dir"] / "nope.urdf")],
        ["nope.urdf", "does not exist"],
    ),
    ("EI-underscore", lambda f: ["info", f["ei_underscore"]], ["EI", "4_725", "not a number"]),
    ("EI-text", lambda f: ["info", f["ei_text"]], ["EI", "stiff", "not a number"]),
    ("EI-nan", lambda f: ["info", f["ei_nan"]], ["EI", "finite"]),
    ("modes-2.5", lambda f: ["info", f["modes_float"]], ["modes", "integer"]),
    ("damping-1.5", lambda f: ["info", f["damping_big"]], ["damping", "[0, 1)"]),
    # sidecars
    (
        "binary-sidecar",
        lambda f: ["info", f["plain"], "--annotations", f["binary_toml"]],
        ["binary.toml", "not UTF-8"],
    ),
    (
        "flexible-not-table",
        lambda f: ["info", f["plain"], "--annotations", f["flex_scalar"]],
        ["[flexible]", "table"],
    ),
    (
        "flexible-entry-not-table",
        lambda f: ["info", f["plain"], "--annotations", f["flex_entry"]],
        ["[flexible.link1]", "table"],
    ),
    (
        "EI-true",
        lambda f: ["info", f["plain"], "--annotations", f["ei_true"]],
        ["EI", "True", "not a number"],
    ),
    (
        "EI-quoted",
        lambda f: ["info", f["plain"], "--annotations", f["ei_string"]],
        ["EI", "not a number"],
    ),
    (
        "EI-nan-toml",
        lambda f: ["info", f["plain"], "--annotations", f["ei_nan_toml"]],
        ["EI", "finite"],
    ),
    (
        "modes-2.0",
        lambda f: ["info", f["plain"], "--annotations", f["modes_2_0"]],
        ["modes", "integer"],
    ),
    (
        "bad-toml",
        lambda f: ["info", f["plain"], "--annotations", f["bad_toml"]],
        ["not valid TOML"],
    ),
    (
        "unknown-table",
        lambda f: ["info", f["plain"], "--annotations", f["unknown_table"]],
        ["[robot]", "valid"],
    ),
    (
        "sidecar-txt",
        lambda f: ["info", f["plain"], "--annotations", f["txt_sidecar"]],
        [".txt", ".toml"],
    ),
    (
        "sidecar-missing",
        lambda f: ["info", f["plain"], "--annotations", str(f["dir"] / "none.toml")],
        ["none.toml", "does not exist"],
    ),
    # plan files given to simulate
    *[
        (
            f"plan-{key}",
            functools.partial(_simulate_argv, key),
            words,
        )
        for key, words in [
            ("list_plan", ["list.json", "top level is list"]),
            ("null_plan", ["null.json", "null"]),
            ("empty_plan", ["empty.json", "empty"]),
            ("truncated_json", ["trunc.json", "not valid JSON", "truncated"]),
            ("no_hash", ["no_hash.json", "lacks 'arm_hash'"]),
            ("short_q", ["short_q.json", "'q'", "shape"]),
            ("nan_q", ["nan_q.json", "'q'", "NaN"]),
            ("edited_q", ["edited_q.json", "checksum"]),
            ("off_path", ["off_path.json", "off its path", "sample 5"]),
            ("bad_branch", ["branch.json", "branches", "+1 and -1"]),
            ("old_format", ["old.json", "format version 1", "mmm plan"]),
            ("future_format", ["future.json", "format version 3"]),
            ("sim_format", ["simfmt.json", "mmm-simulation", "--sim"]),
            ("plan_dir", ["a_plan_dir.json", "directory"]),
            ("txt_plan", ["plan.txt", "valid extensions"]),
            ("binary_json", ["binary.json", "not UTF-8"]),
            ("points_3d", ["p3.json", "3-D points", "2-D task space"]),
            ("csv_header_only", ["header_only.csv", "0 data rows", "12 samples"]),
            ("csv_cut", ["cut.csv", "7 data rows", "truncated"]),
            ("csv_swapped", ["swapped.csv", "checksum"]),
            ("csv_no_sidecar", ["lonely.csv", "lonely.meta.json", "does not exist"]),
            ("npz_truncated", ["trunc.npz", "not a readable .npz"]),
            ("npz_empty", ["empty.npz", "not a readable .npz"]),
            ("other_plan", ["fingerprint", "--force"]),
        ]
    ],
    # simulation files given to view
    (
        "view-sim-plan-json",
        lambda f: [
            "view",
            str(PAPER),
            f["json"],
            "--sim",
            f["json"],
            "--html",
            str(f["dir"] / "v.html"),
            "--no-open",
        ],
        ["plan", "PLAN argument"],
    ),
    (
        "view-sim-plan-npz",
        lambda f: [
            "view",
            str(PAPER),
            "--sim",
            f["npz"],
            "--html",
            str(f["dir"] / "v.html"),
            "--no-open",
        ],
        ["plan file", "PLAN argument"],
    ),
    (
        "view-sim-truncated",
        lambda f: [
            "view",
            str(PAPER),
            "--sim",
            f["sim_truncated"],
            "--html",
            str(f["dir"] / "v.html"),
            "--no-open",
        ],
        ["sim_trunc.npz", "not a readable .npz"],
    ),
    (
        "view-sim-other-arm",
        lambda f: [
            "view",
            str(PAPER),
            "--sim",
            f["sim_other_arm"],
            "--html",
            str(f["dir"] / "v.html"),
            "--no-open",
        ],
        ["simulation", "another arm"],
    ),
    (
        "view-html-txt",
        lambda f: ["view", str(PAPER), "--html", str(f["dir"] / "page.txt"), "--no-open"],
        ["--html", ".txt", ".html"],
    ),
    # arguments
    (
        "seed-negative",
        lambda f: ["plan", str(PAPER), *CIRCLE, "--seed", "-1", "--out", "x.json"],
        ["--seed", "'-1'", ">= 0"],
    ),
    (
        "seed-float",
        lambda f: ["plan", str(PAPER), *CIRCLE, "--seed", "1.5", "--out", "x.json"],
        ["--seed", "1.5"],
    ),
    (
        "seed-underscore",
        lambda f: ["plan", str(PAPER), *CIRCLE, "--seed", "1_0", "--out", "x.json"],
        ["--seed", "1_0"],
    ),
    (
        "samples-1",
        lambda f: ["plan", str(PAPER), *CIRCLE, "--samples", "1", "--out", "x.json"],
        ["--samples", ">= 2"],
    ),
    (
        "a1-nan",
        lambda f: ["plan", str(PAPER), *CIRCLE, "--a1", "nan", "--out", "x.json"],
        ["--a1", "nan"],
    ),
    (
        "a1-negative",
        lambda f: ["plan", str(PAPER), *CIRCLE, "--a1", "-1", "--out", "x.json"],
        ["--a1", ">= 0"],
    ),
    (
        "lam-zero",
        lambda f: ["plan", str(PAPER), *CIRCLE, "--lam", "0", "--out", "x.json"],
        ["--lam", "> 0"],
    ),
    (
        "lam-underscore",
        lambda f: ["plan", str(PAPER), *CIRCLE, "--lam", "2_5", "--out", "x.json"],
        ["--lam", "2_5"],
    ),
    (
        "lam-complex",
        lambda f: ["plan", str(PAPER), *CIRCLE, "--lam", "1+2j", "--out", "x.json"],
        ["--lam", "1+2j"],
    ),
    (
        "duration-negative",
        lambda f: ["plan", str(PAPER), *CIRCLE, "--duration", "-1", "--out", "x.json"],
        ["duration", "> 0"],
    ),
    (
        "duration-text",
        lambda f: ["plan", str(PAPER), *CIRCLE, "--duration", "soon", "--out", "x.json"],
        ["duration", "auto"],
    ),
    (
        "turns-zero",
        lambda f: ["plan", str(PAPER), *CIRCLE, "--turns", "0", "--out", "x.json"],
        ["--turns", "> 0"],
    ),
    (
        "circle-text",
        lambda f: [
            "plan",
            str(PAPER),
            "--circle",
            "0.8",
            "x",
            "--start",
            "1",
            "0.2",
            "--out",
            "x.json",
        ],
        ["--circle", "'x'"],
    ),
    (
        "max-velocity-0",
        lambda f: ["plan", str(PAPER), *CIRCLE, "--max-velocity", "0", "--out", "x.json"],
        ["--max-velocity", "> 0"],
    ),
    (
        "no-path",
        lambda f: ["plan", str(PAPER), "--out", str(f["dir"] / "x.json")],
        ["exactly one path"],
    ),
    (
        "circle-no-start",
        lambda f: ["plan", str(PAPER), "--circle", "0.8", "0.2", "--out", str(f["dir"] / "x.json")],
        ["--start"],
    ),
    (
        "line-3-numbers",
        lambda f: [
            "plan",
            str(PAPER),
            "--line",
            "0.6",
            "0.1",
            "0.7",
            "--out",
            str(f["dir"] / "x.json"),
        ],
        ["--line", "4", "got 3"],
    ),
    (
        "waypoints-bad",
        lambda f: [
            "plan",
            str(PAPER),
            "--waypoints",
            f["waypoints_bad"],
            "--out",
            str(f["dir"] / "x.json"),
        ],
        ["points.txt", "not a list of points"],
    ),
    (
        "out-missing-folder",
        lambda f: ["plan", str(PAPER), *CIRCLE, "--out", str(f["dir"] / "no" / "x.json")],
        ["--out", "folder", "does not exist"],
    ),
    (
        "out-extension",
        lambda f: ["plan", str(PAPER), *CIRCLE, "--out", str(f["dir"] / "x.txt")],
        ["--out", ".txt", ".json"],
    ),
    (
        "out-directory",
        lambda f: ["plan", str(PAPER), *CIRCLE, "--out", f["outdir"]],
        ["--out", "directory"],
    ),
    (
        "sim-out-json",
        lambda f: ["simulate", str(PAPER), f["json"], "--out", str(f["dir"] / "s.json")],
        ["--out", ".npz"],
    ),
    (
        "dt-zero",
        lambda f: ["simulate", str(PAPER), f["json"], "--dt", "0", "--out", "s.npz"],
        ["--dt", "> 0"],
    ),
    (
        "dt-inf",
        lambda f: ["simulate", str(PAPER), f["json"], "--dt", "inf", "--out", "s.npz"],
        ["--dt", "inf"],
    ),
    (
        "dt-longer-than-plan",
        lambda f: [
            "simulate",
            str(PAPER),
            f["json"],
            "--dt",
            "5",
            "--out",
            str(f["dir"] / "s.npz"),
        ],
        ["--dt", "steps"],
    ),
    (
        "duration-needs-hold",
        lambda f: [
            "simulate",
            str(PAPER),
            f["json"],
            "--duration",
            "6",
            "--out",
            str(f["dir"] / "s.npz"),
        ],
        ["--duration", "--hold"],
    ),
    (
        "duration-out-of-memory",
        lambda f: [
            "simulate",
            str(PAPER),
            f["json"],
            "--duration",
            "1e6",
            "--hold",
            "--out",
            str(f["dir"] / "s.npz"),
        ],
        ["GB", "memory", "available"],
    ),
    (
        "exaggeration-negative",
        lambda f: ["view", str(PAPER), "--exaggeration", "-1"],
        ["--exaggeration", ">= 0"],
    ),
    (
        "reproduce-out-file",
        lambda f: ["reproduce", "--out", f["existing_file"]],
        ["--out", "results.txt", "folder"],
    ),
    (
        "unknown-strategy",
        lambda f: ["simulate", str(PAPER), f["json"], "--strategy", "best", "--out", "s.npz"],
        ["--strategy", "best"],
    ),
]


def run_cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    try:
        status = main(argv)
    except SystemExit as exc:  # argparse
        status = int(exc.code or 0)
    return status, capsys.readouterr().err


@pytest.mark.parametrize(("argv", "words"), [c[1:] for c in CLI], ids=[c[0] for c in CLI])
def test_cli_bad_input_exits_2_with_one_line(files, capsys, argv, words):
    status, err = run_cli(argv(files), capsys)
    lines = [line for line in err.splitlines() if line.strip()]
    assert status == 2, err
    assert len(lines) == 1, err
    assert "error" in lines[0] and "Traceback" not in err
    for w in words:
        assert w in lines[0], (w, lines[0])


# ---------------------------------------------------------------------------------- API
API: list[tuple[str, Callable[[dict[str, Any]], Any], type[Exception], list[str]]] = [
    ("load-list", lambda f: mmm.Plan.load(f["list_plan"]), mmm.PlanFileError, ["list"]),
    ("load-null", lambda f: mmm.Plan.load(f["null_plan"]), mmm.PlanFileError, ["null"]),
    ("load-truncated-npz", lambda f: mmm.Plan.load(f["npz_truncated"]), mmm.PlanFileError, ["npz"]),
    ("load-cut-csv", lambda f: mmm.Plan.load(f["csv_cut"]), mmm.PlanFileError, ["truncated"]),
    (
        "load-no-sidecar",
        lambda f: mmm.Plan.load(f["csv_no_sidecar"]),
        mmm.MissingFileError,
        ["meta.json"],
    ),
    (
        "load-off-path",
        lambda f: mmm.Plan.load(f["off_path"], arm=mmm.load(PAPER)),
        mmm.ArmMismatchError,
        ["off its path"],
    ),
    (
        "verify-other-arm",
        lambda f: f["plan"].verify(mmm.load(f["other_urdf"])),
        mmm.ArmMismatchError,
        ["fingerprint"],
    ),
    (
        "sim-load-plan",
        lambda f: mmm.Simulation.load(f["npz"]),
        mmm.SimulationFileError,
        ["plan file"],
    ),
    ("sim-load-json", lambda f: mmm.Simulation.load(f["json"]), mmm.SimulationFileError, ["PLAN"]),
    (
        "sim-save-json",
        lambda f: mmm.Simulation.load(f["sim"]).save(f["dir"] / "s.json"),
        mmm.SimulationError,
        [".npz"],
    ),
    (
        "plan-save-txt",
        lambda f: f["plan"].save(f["dir"] / "p.txt"),
        mmm.PlanFileError,
        ["valid extensions"],
    ),
    (
        "save-missing-folder",
        lambda f: f["plan"].save(f["dir"] / "no" / "p.json"),
        mmm.OutputError,
        ["does not exist"],
    ),
    ("save-onto-directory", lambda f: f["plan"].save(f["outdir"]), mmm.OutputError, ["directory"]),
    (
        "warm-start-string",
        lambda f: mmm.plan(mmm.load(PAPER), f["plan"].path, optimizer="ga", warm_start="no"),
        mmm.InputError,
        ["warm_start", "True or False"],
    ),
    (
        "tip-complex",
        lambda f: mmm.load(PAPER).tip(np.array([0.1 + 1j, 0.2, 0.3, 0.4])),
        mmm.InputError,
        ["complex"],
    ),
    ("tip-text", lambda f: mmm.load(PAPER).tip(["a", "b", "c", "d"]), mmm.InputError, ["text"]),
    (
        "tip-bool",
        lambda f: mmm.load(PAPER).tip([True, False, True, False]),
        mmm.InputError,
        ["boolean"],
    ),
    (
        "check-output-ext",
        lambda f: check_output(f["dir"] / "x.pdf", (".json",)),
        mmm.OutputError,
        [".pdf", ".json"],
    ),
    (
        "atomic-write-mode",
        lambda f: atomic_write(f["dir"] / "x", "a").__enter__(),
        mmm.InputError,
        ["mode"],
    ),
    (
        "sidecar-EI-true",
        lambda f: mmm.load(f["plain"], annotations=f["ei_true"]),
        mmm.AnnotationError,
        ["EI"],
    ),
    (
        "view-fps-zero",
        lambda f: mmm.view(mmm.load(PAPER), f["plan"], html=f["dir"] / "v.html", fps=0),
        mmm.InputError,
        ["fps", "> 0"],
    ),
    (
        "sidecar-is-dir",
        lambda f: mmm.load(f["plain"], annotations=f["dir"]),
        mmm.AnnotationError,
        ["directory"],
    ),
    *[
        (f"plan-{name}", functools.partial(_plan_with, {key: value}), mmm.InputError, [key])
        for name, key, value in [
            ("a1-text", "a1", "1"),
            ("a1-bool", "a1", True),
            ("a1-complex", "a1", 1 + 2j),
            ("lam-dict", "lam", {}),
            ("seed-text", "seed", "x"),
            ("seed-float", "seed", 1.5),
            ("seed-bool", "seed", True),
        ]
    ],
    (
        "path-duration-complex",
        lambda f: mmm.paths.circle((0.8, 0.2), (1.0, 0.2), duration=2j),
        mmm.PathError,
        ["duration"],
    ),
    (
        "path-center-complex",
        lambda f: mmm.paths.circle(np.array([0.8 + 1j, 0.2]), (1.0, 0.2)),
        mmm.PathError,
        ["center", "real"],
    ),
    (
        "path-turns-text",
        lambda f: mmm.paths.circle((0.8, 0.2), (1.0, 0.2), turns="1"),
        mmm.PathError,
        ["turns"],
    ),
    (
        "simulate-dt-text",
        lambda f: mmm.simulate(mmm.load(PAPER), f["plan"], dt="0.001"),
        mmm.SimulationError,
        ["dt", "str"],
    ),
    ("plan-load-int", lambda f: mmm.Plan.load(3), mmm.PlanFileError, ["file name"]),
    (
        "view-exaggeration-text",
        lambda f: mmm.view(mmm.load(PAPER), html=f["dir"] / "v.html", exaggeration="2"),
        mmm.InputError,
        ["exaggeration", "str"],
    ),
    (
        "simulate-dt-longer-than-plan",
        lambda f: mmm.simulate(mmm.load(PAPER), f["plan"], dt=5.0),
        mmm.SimulationError,
        ["dt", "sample"],
    ),
    (
        "simulate-duration-memory",
        lambda f: mmm.simulate(mmm.load(PAPER), f["plan"], duration=1e6, extend="hold"),
        mmm.OutputError,
        ["GB", "memory"],
    ),
]


@pytest.mark.parametrize(("call", "error", "words"), [c[1:] for c in API], ids=[c[0] for c in API])
def test_api_bad_input_raises_mmm_error(files, call, error, words):
    with pytest.raises(error) as info:
        call(files)
    assert isinstance(info.value, mmm.MmmError)
    message = str(info.value)
    assert "\n" not in message
    for w in words:
        assert w in message, (w, message)


def test_the_table_is_large_enough():
    assert len(CLI) + len(API) >= 60
    # docs/cli.md says "a table of more than 100 cases"
    assert len(CLI) + len(API) > 100
    assert "more than 100 cases" in (ROOT / "docs" / "cli.md").read_text()


def test_force_uses_another_arms_plan_with_a_warning(files, capsys):
    out = files["dir"] / "forced.npz"
    argv = ["simulate", str(PAPER), files["other_plan"], "--dt", "2e-3", "--duration", "0.1"]
    status, err = run_cli([*argv, "--force", "--out", str(out), "-q"], capsys)
    assert status == 0, err
    assert "warning" in err and "--force" in err
    assert mmm.Simulation.load(out).arm_hash == mmm.load(PAPER).hash


def test_out_is_checked_before_planning(files, capsys, monkeypatch):
    """A bad --out fails before the (possibly long) planning starts."""
    import mmm.cli as cli

    def boom(*a, **k):
        raise AssertionError("planning started")

    monkeypatch.setattr(cli, "make_plan", boom)
    monkeypatch.setattr(cli, "_load_arm", boom)
    status, err = run_cli(
        ["plan", str(PAPER), *CIRCLE, "--out", str(files["dir"] / "x.xlsx")], capsys
    )
    assert status == 2 and "planning started" not in err


def _closed_stdout_run(*argv: str) -> subprocess.CompletedProcess[bytes]:
    """The real console script with a stdout whose reader is already gone."""
    r, w = os.pipe()
    os.close(r)
    try:
        return subprocess.run(
            [sys.executable, "-c", "import sys; from mmm.cli import main; sys.exit(main())", *argv],
            stdout=w,
            stderr=subprocess.PIPE,
            timeout=300,
        )
    finally:
        os.close(w)


def test_a_closed_stdout_ends_quietly_with_status_0(tmp_path):
    r = _closed_stdout_run("info", str(PAPER))  # mmm info ARM | head -1
    assert r.returncode == 0 and r.stderr == b"", r.stderr.decode()
    out = tmp_path / "p.json"
    argv = ["plan", str(PAPER), *CIRCLE, "--samples", "8", "--optimizer", "grid", "--out", str(out)]
    r = _closed_stdout_run(*argv)  # mmm plan ... | true: the plan is written, status 0
    assert r.returncode == 0, r.stderr.decode()
    assert "Traceback" not in r.stderr.decode() and "BrokenPipe" not in r.stderr.decode()
    assert len(mmm.Plan.load(out, arm=mmm.load(PAPER))) == 8
