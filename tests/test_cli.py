"""The ``mmm`` command line: help, subcommands, files, user errors (exit 2, one line)."""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import re
import subprocess
import sys
import uuid
from pathlib import Path

import numpy as np
import pytest

import mmm
from mmm.cli import build_parser, main

ROOT = Path(__file__).resolve().parents[1]
PAPER = str(ROOT / "urdf" / "paper_4dof.urdf")
CIRCLE = ["--circle", "0.8", "0.2", "--start", "1.0", "0.2"]
COMMANDS = ("info", "plan", "simulate", "view", "reproduce", "sweep")


def run(*argv, env=None, timeout=300):
    """The real console script, in a subprocess."""
    return subprocess.run(
        [sys.executable, "-c", "import sys; from mmm.cli import main; sys.exit(main())", *argv],
        capture_output=True,
        text=True,
        env=env,
        timeout=timeout,
    )


@pytest.fixture(scope="module")
def plan_file(tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "plan.json"
    assert (
        main(
            ["plan", PAPER, *CIRCLE, "--samples", "30", "--duration", "4", "--out", str(out), "-q"]
        )
        == 0
    )
    return out


@pytest.fixture(scope="module")
def other_arm_urdf(tmp_path_factory):
    """The paper arm with a stiffer link 1: another arm (another hash)."""
    xml = Path(PAPER).read_text().replace('EI="4.725"', 'EI="9.0"', 1)
    p = tmp_path_factory.mktemp("other") / "other.urdf"
    p.write_text(xml)
    return str(p)


# --------------------------------------------------------------------------------- help
@pytest.mark.parametrize("command", COMMANDS)
def test_every_subcommand_has_help_with_examples(command, capsys):
    with pytest.raises(SystemExit) as exc:
        main([command, "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert f"usage: mmm {command}" in out
    assert "examples:" in out and f"mmm {command} " in out.split("examples:")[1]


def test_top_level_help_lists_the_subcommands(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for command in COMMANDS:
        assert command in out
    assert main([]) == 2  # no command: help and a usage error


def test_console_script_entry_point():
    r = run("--version")
    assert r.returncode == 0 and mmm.__version__ in r.stdout
    parser = build_parser()
    assert parser.prog == "mmm"


# --------------------------------------------------------------------------------- info
def test_info_reports_joints_flexible_links_and_reach(capsys):
    arm = mmm.load(PAPER)
    assert main(["info", PAPER]) == 0
    out = capsys.readouterr().out
    for j in arm.joints:
        assert j.name in out
    for f in arm.flexible:
        assert f.link in out
    assert "4.725" in out and "0.243" in out
    r = arm.reach()
    assert f"[{r.micro_min:.4g}, {r.micro_max:.4g}] m" in out
    assert arm.hash[:16] in out
    line = next(x for x in out.splitlines() if "natural frequencies (Hz)" in x)
    shown = [float(x) for x in line.split(":")[1].split("[")[0].split(",")]
    expect = mmm.natural_frequencies(arm, arm.neutral())[: len(shown)] / (2 * np.pi)
    np.testing.assert_allclose(shown, expect, rtol=5e-3)


def test_info_with_sidecar(tmp_path, capsys):
    # the URDF without its <mmm:*> elements plus the bundled sidecar: the same arm
    import re

    plain = re.sub(r"<mmm:[^>]*/>", "", Path(PAPER).read_text())
    p = tmp_path / "plain.urdf"
    p.write_text(plain)
    assert main(["info", str(p), "--annotations", str(ROOT / "urdf" / "paper_4dof.toml")]) == 0
    assert "link1" in capsys.readouterr().out


# --------------------------------------------------------------------------------- plan
@pytest.mark.parametrize("ext", [".json", ".npz", ".csv"])
def test_plan_writes_hash_settings_and_version(tmp_path, ext):
    from mmm.planner import Plan

    out = tmp_path / f"plan{ext}"
    argv = [
        "plan",
        PAPER,
        *CIRCLE,
        "--samples",
        "20",
        "--duration",
        "1.5",
        "--a1",
        "1",
        "--a2",
        "0.5",
        "--lam",
        "2.5",
        "--seed",
        "3",
        "--out",
        str(out),
        "-q",
    ]
    assert main(argv) == 0
    plan = Plan.load(out)
    arm = mmm.load(PAPER)
    assert plan.arm_hash == arm.hash
    assert plan.mmm_version == mmm.__version__
    assert len(plan.q) == 20 and plan.path.duration == pytest.approx(1.5)
    np.testing.assert_allclose(plan.path.points[0], [1.0, 0.2])
    # the plan reaches its path: FK of the planned joints is the path
    tips = np.array([arm.tip(q) for q in plan.q])
    np.testing.assert_allclose(tips, plan.path.points, atol=1e-8)
    assert json.dumps(plan.settings)  # settings are recorded (JSON-able)


def test_plan_line_and_waypoints(tmp_path):
    from mmm.planner import Plan

    out = tmp_path / "line.json"
    assert (
        main(
            [
                "plan",
                PAPER,
                "--line",
                "0.7",
                "0.0",
                "0.9",
                "0.3",
                "--samples",
                "10",
                "--out",
                str(out),
                "-q",
            ]
        )
        == 0
    )
    np.testing.assert_allclose(Plan.load(out).path.points[[0, -1]], [[0.7, 0.0], [0.9, 0.3]])
    pts = tmp_path / "pts.csv"
    pts.write_text("0.7, 0.0\n0.8, 0.1\n0.9, 0.1\n")
    out2 = tmp_path / "wp.json"
    assert main(["plan", PAPER, "--waypoints", str(pts), "--out", str(out2), "-q"]) == 0
    np.testing.assert_allclose(Plan.load(out2).path.points, [[0.7, 0], [0.8, 0.1], [0.9, 0.1]])


def test_waypoints_with_a_header_line_and_a_plans_csv(tmp_path, capsys):
    """A CSV as spreadsheets write it (a header of column names) and a plan's own CSV
    (columns p_x, p_y among others) are waypoints files; damaged ones are one-line errors."""
    from mmm.planner import Plan

    pts = tmp_path / "pts.csv"
    pts.write_text("x,y  # metres\n0.7,0.0\n0.8,0.1\n0.9,0.1\n")
    out = tmp_path / "wp.json"
    assert main(["plan", PAPER, "--waypoints", str(pts), "--out", str(out), "-q"]) == 0
    first = Plan.load(out)
    np.testing.assert_allclose(first.path.points, [[0.7, 0], [0.8, 0.1], [0.9, 0.1]])
    as_csv = tmp_path / "plan.csv"
    assert main(["plan", PAPER, "--waypoints", str(pts), "--out", str(as_csv), "-q"]) == 0
    again = tmp_path / "again.json"
    assert main(["plan", PAPER, "--waypoints", str(as_csv), "--out", str(again), "-q"]) == 0
    np.testing.assert_allclose(Plan.load(again).path.points, first.path.points, atol=1e-15)
    capsys.readouterr()
    bad = {
        "a b\n0.7 0.0\n0.8 0.1\n": "its header ['a', 'b'] names none of them",
        "0.7 0.0\n0.8\n": "point 1 has 1 values, the first has 2",
        "x y\n0.7 0.0\nnan 0.1\n": "point 1 is [nan, 0.1]; expected finite",
    }
    for text, message in bad.items():
        pts.write_text(text)
        assert main(["plan", PAPER, "--waypoints", str(pts), "--out", str(out), "-q"]) == 2
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1, err


def test_plan_baseline_strategy(tmp_path):
    from mmm.planner import Plan

    out = tmp_path / "fixed.json"
    assert (
        main(
            [
                "plan",
                PAPER,
                *CIRCLE,
                "--samples",
                "10",
                "--strategy",
                "fixed",
                "--out",
                str(out),
                "-q",
            ]
        )
        == 0
    )
    assert Plan.load(out).strategy == "fixed"


def test_quiet_and_progress(tmp_path, capsys):
    out = tmp_path / "p.json"
    assert main(["plan", PAPER, *CIRCLE, "--samples", "10", "--out", str(out), "--quiet"]) == 0
    cap = capsys.readouterr()
    assert cap.out == "" and cap.err == ""
    assert main(["plan", PAPER, *CIRCLE, "--samples", "10", "--out", str(out)]) == 0
    cap = capsys.readouterr()
    assert "done in" in cap.err and "wrote" in cap.out


# --------------------------------------------------------------------------------- simulate
def test_simulate_writes_a_simulation(plan_file, tmp_path):
    from mmm.simulation import Simulation

    out = tmp_path / "sim.npz"
    assert (
        main(["simulate", PAPER, str(plan_file), "--strategy", "none", "--out", str(out), "-q"])
        == 0
    )
    sim = Simulation.load(out)
    assert sim.arm_hash == mmm.load(PAPER).hash
    assert sim.strategy == "none" and np.all(np.isfinite(sim.q))


def test_simulate_reports_what_was_compensated_and_the_verdict(plan_file, tmp_path, capsys):
    from mmm.simulation import Simulation

    out = tmp_path / "full.npz"
    assert main(["simulate", PAPER, str(plan_file), "--out", str(out)]) == 0
    text = capsys.readouterr()
    lines = (text.out + text.err).splitlines()
    sim = Simulation.load(out)
    comp = next(x for x in lines if x.startswith("compensation:"))
    r = sim.settings["compensated_modes"]
    assert f"the first {r} flexural mode(s)" in comp
    assert ("tracking error" in comp) == sim.settings["macro_error_cancelled"]
    verdict = next(x for x in lines if x.startswith("validity:"))
    assert verdict.startswith("validity: valid") == sim.valid


def test_simulate_longer_than_the_plan_needs_hold(plan_file, tmp_path, capsys):
    out = tmp_path / "long.npz"
    argv = ["simulate", PAPER, str(plan_file), "--strategy", "none", "--duration", "4.5"]
    assert main([*argv, "--out", str(out), "-q"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("mmm: error:") and "--hold" in err and len(err.splitlines()) == 1
    assert not out.exists()
    assert main([*argv, "--hold", "--out", str(out), "-q"]) == 0
    from mmm.simulation import Simulation

    assert Simulation.load(out).t[-1] == pytest.approx(4.5)


# --------------------------------------------------------------------------------- view
def test_view_html(plan_file, tmp_path, capsys):
    out = tmp_path / "out.html"
    assert main(["view", PAPER, str(plan_file), "--html", str(out), "--no-open"]) == 0
    assert out.is_file() and "MeshCat.Viewer" in out.read_text()
    assert str(out) in capsys.readouterr().out


def _tagged_processes(tag: str) -> list[int]:
    found = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            env = Path(f"/proc/{d}/environ").read_bytes()
        except OSError:
            continue
        if f"MMM_TEST_TAG={tag}".encode() in env:
            found.append(int(d))
    return found


def test_view_live_server_leaves_no_process(plan_file):
    """The live viewer serves, then stops its meshcat server: nothing survives the command."""
    tag = uuid.uuid4().hex
    env = dict(os.environ, MMM_TEST_TAG=tag)
    r = run("view", PAPER, str(plan_file), "--no-open", "--timeout", "1", env=env)
    assert r.returncode == 0, r.stderr
    assert "http://127.0.0.1:" in r.stdout
    assert _tagged_processes(tag) == []


# --------------------------------------------------------------------------------- reproduce
def test_reproduce_calls_the_reproduction(tmp_path, monkeypatch):
    if importlib.util.find_spec("mmm.reproduce") is None:
        pytest.skip("mmm.reproduce is not written yet (planner issue)")
    import mmm.reproduce

    calls = []
    monkeypatch.setattr(mmm.reproduce, "run", lambda out, **kw: calls.append((out, kw)))
    assert main(["reproduce", "--out", str(tmp_path / "r"), "--quick", "-q"]) == 0
    assert calls == [(tmp_path / "r", {"quick": True})]
    calls.clear()
    argv = ["reproduce", "--out", str(tmp_path / "r"), "--seed", "3", "--format", "svg", "-q"]
    assert main(argv) == 0
    assert calls == [(tmp_path / "r", {"seed": 3, "fmt": "svg"})]
    with pytest.raises(SystemExit):
        main(["reproduce", "--out", str(tmp_path / "r"), "--format", "gif"])


# --------------------------------------------------------------------------------- errors
def _bad_sidecar(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('[flexible.link1]\nEI = "stiff"\n')
    return str(p)


ERROR_CASES = {
    "missing URDF": lambda tmp, plan, other: ["info", str(tmp / "nope.urdf")],
    "missing plan": lambda tmp, plan, other: [
        "view",
        PAPER,
        str(tmp / "nope.json"),
        "--html",
        str(tmp / "x.html"),
    ],
    "unreachable path": lambda tmp, plan, other: [
        "plan",
        PAPER,
        "--circle",
        "1.1",
        "0.5",
        "--start",
        "1.1",
        "0.0",
        "--out",
        str(tmp / "p.json"),
    ],
    "malformed annotations": lambda tmp, plan, other: [
        "info",
        PAPER,
        "--annotations",
        _bad_sidecar(tmp),
    ],
    "plan for another arm (view)": lambda tmp, plan, other: [
        "view",
        other,
        str(plan),
        "--html",
        str(tmp / "x.html"),
    ],
    "plan for another arm (simulate)": lambda tmp, plan, other: [
        "simulate",
        other,
        str(plan),
        "--out",
        str(tmp / "s.npz"),
    ],
    "no path given": lambda tmp, plan, other: ["plan", PAPER, "--out", str(tmp / "p.json")],
    "bad waypoints": lambda tmp, plan, other: [
        "plan",
        PAPER,
        "--waypoints",
        str(plan),
        "--out",
        str(tmp / "p.json"),
    ],
}

EXPECTED = {
    "missing URDF": "does not exist",
    "missing plan": "does not exist",
    "unreachable path": "reach",
    "malformed annotations": "EI",
    "plan for another arm (view)": "hash",
    "plan for another arm (simulate)": "hash",
    "no path given": "--circle",
    "bad waypoints": "waypoints",
}


@pytest.mark.parametrize("case", sorted(ERROR_CASES))
def test_user_errors_exit_2_with_one_line(case, tmp_path, plan_file, other_arm_urdf, capsys):
    argv = ERROR_CASES[case](tmp_path, plan_file, other_arm_urdf)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("mmm: error: ") and EXPECTED[case] in err[0]
    assert "Traceback" not in err[0]
    # --debug shows the traceback instead
    with pytest.raises(mmm.MmmError):
        main([*argv, "--debug"])


def test_user_error_from_the_console_script(tmp_path):
    r = run("info", str(tmp_path / "nope.urdf"))
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and "Traceback" not in r.stderr
    r = run("info", str(tmp_path / "nope.urdf"), "--debug")
    assert r.returncode != 0 and "Traceback" in r.stderr


@pytest.mark.parametrize("exc", [mmm.InternalError("invariant broken"), ZeroDivisionError("x")])
def test_a_bug_exits_1_with_one_line_asking_for_a_report(monkeypatch, capsys, exc):
    """A broken invariant (or any unexpected exception) is mmm's bug, not the user's: exit
    status 1 (not 2) and one line that says so; --debug re-raises it."""
    import mmm.cli as cli

    def broken(args):
        raise exc

    monkeypatch.setattr(cli, "cmd_info", broken)
    assert main(["info", PAPER]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "internal error" in err[0] and "report" in err[0]
    assert type(exc).__name__ in err[0]
    with pytest.raises(type(exc)):
        main(["info", PAPER, "--debug"])


# --------------------------------------------------------------------------------- issue 14
def _help(argv, capsys) -> str:
    with pytest.raises(SystemExit) as exc:
        main([*argv, "--help"])
    assert exc.value.code == 0
    return capsys.readouterr().out


@pytest.mark.parametrize("command", COMMANDS)
def test_help_is_complete_sentences_with_defaults_and_choices(command, capsys):
    """Every option's help is a sentence (capital, final period); options with a default
    show it, options with choices list them."""
    text = " ".join(_help([command], capsys).split())
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    p = sub.choices[command]
    actions = {a.option_strings[-1]: a for a in p._actions if a.option_strings}
    for opt, action in actions.items():
        if action.help == argparse.SUPPRESS:
            continue
        h = " ".join(p._get_formatter()._expand_help(action).split())  # what --help prints
        assert h.split()[0] in text
        assert h[:1].isupper() and h.endswith("."), f"{command} {opt}: {h!r}"
        if action.choices:
            assert all(str(c) in h for c in action.choices), f"{command} {opt}: {h!r}"
        if action.default not in (None, False, argparse.SUPPRESS) and action.nargs != 0:
            assert "default" in h, f"{command} {opt} does not show its default: {h!r}"


def test_top_level_help_sentences_are_whole(capsys):
    text = _help([], capsys)
    lines = [x.strip() for x in text.split("COMMAND\n")[1].split("options:")[0].splitlines()]
    summaries = [x.split(None, 1)[1] for x in lines if x and x.split()[0] in COMMANDS]
    assert len(summaries) == len(COMMANDS)
    assert all(x.endswith(".") and x[0].isupper() for x in summaries), summaries


def test_info_tables_are_aligned(tmp_path, capsys):
    """A joint name longer than any column width still leaves every column aligned."""
    long = "a_joint_with_a_rather_long_name"
    xml = Path(PAPER).read_text().replace('"joint3"', f'"{long}"')
    xml = xml.replace('micro="joint3 joint4"', f'micro="{long} joint4"')
    urdf = tmp_path / "long.urdf"
    urdf.write_text(xml)
    assert main(["info", str(urdf)]) == 0
    out = capsys.readouterr().out.splitlines()
    start = out.index("joints:") + 1
    header, rule, *rows = out[start : start + 6]
    # every row has its cells where the rule's dashes are
    spans = [(m.start(), m.end()) for m in re.finditer(r"-+", rule)]
    for row in (header, *rows):
        for a, _ in spans[1:]:
            assert row[a - 2 : a] == "  ", f"column at {a} not aligned in {row!r}"
    assert any(long in r for r in rows)


def test_table_alignment_rule():
    from mmm.cli import table

    text = table(["name", "x"], [["a", 1.5], ["longer name", 22]]).splitlines()
    assert text[0] == "  name           x"
    assert text[1] == "  -----------  ---"
    assert text[2] == "  a            1.5"
    assert text[3] == "  longer name   22"
    assert len({len(x) for x in text}) == 1


def test_piped_progress_prints_periodic_lines_with_eta():
    import io

    from mmm import Progress

    stream = io.StringIO()
    p = Progress("work", stream=stream, interval=0.0)
    for k in range(1, 5):
        p(k, 4, f"step {k}")
    p.done()
    lines = stream.getvalue().splitlines()
    # the ETA is the rate since the first report: none on the first line, then one
    assert lines[0].startswith("work: 1/4 (25 %)") and "ETA" not in lines[0]
    assert "step 1" in lines[0]
    assert lines[1].startswith("work: 2/4 (50 %)") and "ETA" in lines[1]
    assert lines[3].startswith("work: 4/4 (100 %)") and "ETA" not in lines[3]
    assert lines[4].startswith("work: done in")
    quiet = io.StringIO()
    q = Progress("work", quiet=True, stream=quiet)
    q(1, 2)
    q.done()
    assert quiet.getvalue() == ""
    slow = io.StringIO()
    s = Progress("work", stream=slow, interval=3600.0)
    for k in range(1, 11):
        s(k, 10)
    assert len(slow.getvalue().splitlines()) == 2  # the first and the last only


def test_terminal_progress_is_a_tqdm_bar():
    import io

    from mmm import Progress

    class Tty(io.StringIO):
        def isatty(self):
            return True

    stream = Tty()
    p = Progress("work", stream=stream)
    p(3, 6, "half")
    assert p._bar is not None and p._bar.n == 3 and p._bar.total == 6
    p(6, 6)
    p.done()
    assert "work" in stream.getvalue() and "done in" in stream.getvalue()


def test_verbose_and_quiet_set_the_mmm_logger(tmp_path, capsys):
    import logging

    logger = logging.getLogger("mmm")
    out = tmp_path / "p.json"
    assert main(["plan", PAPER, *CIRCLE, "--samples", "5", "--out", str(out), "-v"]) == 0
    assert logger.level == logging.DEBUG
    assert main(["plan", PAPER, *CIRCLE, "--samples", "5", "--out", str(out), "-q"]) == 0
    assert logger.level == logging.ERROR
    assert main(["info", PAPER]) == 0
    assert logger.level == logging.WARNING
    capsys.readouterr()
    logging.getLogger("mmm.test").warning("a library message")
    assert "mmm.test: a library message" in capsys.readouterr().err
    handlers = [h for h in logger.handlers if getattr(h, "_mmm_cli", False)]
    assert len(handlers) == 1  # not one more per call


def test_view_passes_host_port_and_grid(tmp_path, monkeypatch, plan_file):
    import mmm.cli as cli

    seen = {}

    def fake_view(*args, **kw):
        seen.update(kw)
        return mmm.viewer.View("file:///x.html", exaggeration=1.0)

    monkeypatch.setattr(cli, "view", fake_view)
    argv = ["view", PAPER, str(plan_file), "--html", str(tmp_path / "v.html"), "--no-open"]
    assert main([*argv, "--no-grid", "--host", "0.0.0.0", "--port", "7345", "-q"]) == 0
    assert seen["grid"] is False and seen["host"] == "0.0.0.0" and seen["port"] == 7345
    assert main([*argv, "-q"]) == 0
    assert seen["grid"] is True and seen["host"] == "127.0.0.1" and seen["port"] is None
