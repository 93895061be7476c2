"""Docs that stay true: README's numbers from a run are checked against the run.

``docs/img/reproduce/summary.json`` is written by ``mmm reproduce --out docs/img/reproduce``
(with the figures README shows).  Every number README quotes from it is rebuilt here from the
summary, formatted as README prints it, and looked for in README: regenerate the summary
without updating README (or edit a number by hand) and this test fails, naming the number.
The stale copies of these tables that docs/planning.md and docs/dynamics.md used to carry are
gone (a test keeps them out).
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from conftest import ROOT

SUMMARY = ROOT / "docs" / "img" / "reproduce" / "summary.json"
README = ROOT / "README.md"


@pytest.fixture(scope="module")
def summary() -> dict:
    return json.loads(SUMMARY.read_text())


@pytest.fixture(scope="module")
def readme() -> str:
    return README.read_text()


def _mm(x: float) -> str:
    return f"{1e3 * x:.3g} mm"


def expected_claims(s: dict) -> list[str]:
    """README's claims-table evidence, rebuilt from the summary (same order as its rows)."""
    c = s["fig1_fig2_fig3_cases"]
    d = s["fig5_disturbance"]["strategies"]
    x = s["fig5_disturbance"]["exact_compensation"]["strategies"]
    below = re.match(r"(\d+) of (\d+)", s["claims"][2]["evidence"]).groups()
    settle = np.array(s["fig4_settle_generation"])
    gens = len(next(iter(s["fig4_fitness"].values()))["best"])
    return [
        f"mean Ic: (1,1) {c['a']['mean_Ic']:.4g}, (1,0) {c['b']['mean_Ic']:.4g}, "
        f"(0,1) {c['c']['mean_Ic']:.4g}",
        f"{c['a']['mean_Ic']:.4g} vs {c['c']['mean_Ic']:.4g}",
        f"{below[0]} of {below[1]} samples",
        "total joint motion: "
        + ", ".join(
            f"({k}) {c[v]['total_joint_motion_rad']:.3g} rad"
            for k, v in (("1,1", "a"), ("1,0", "b"), ("0,1", "c"))
        ),
        f"median generation of the final best: {np.median(settle):.0f} of {gens}",
        f"tip error RMS {_mm(d['fixed']['tip_error_after_rms_m'])} (fixed) vs "
        f"{_mm(d['full']['tip_error_after_rms_m'])} (full scheme, one step)",
        f"one-step residual RMS {_mm(d['tip']['tip_error_after_rms_m'])} vs "
        f"{_mm(d['full']['tip_error_after_rms_m'])}",
        f"max micro rate {x['tip']['micro_adjustment_rate_max_rad_s']:.3g} vs "
        f"{x['full']['micro_adjustment_rate_max_rad_s']:.3g} rad/s; max adjustment "
        f"{x['tip']['micro_adjustment_max_rad']:.3g} vs {x['full']['micro_adjustment_max_rad']:.3g} rad",
        f"exact compensation: residual {x['full']['tip_error_after_rms_m']:.1g} m with at most "
        f"{x['full']['micro_adjustment_max_rad']:.3g} rad",
    ]


def expected_simulation(s: dict) -> list[str]:
    """README's closed-loop table rows and the ratios of the paragraph below it."""
    sims = s["simulation"]["strategies"]
    rows = []
    for v in sims.values():
        corr = v["micro_correction_rms_rad"]
        rows.append(
            f"| {1e3 * v['tip_error_rms_m']:.2f} mm | {1e3 * v['tip_error_max_m']:.2f} mm | "
            f"{'0' if corr == 0 else f'{corr:.3f} rad'} |"
        )
    w = s["simulation"]["whole_path_full"]
    rows.append(f"| {1e3 * w['tip_error_rms_m']:.2f} mm | {1e3 * w['tip_error_max_m']:.2f} mm | "
                f"{w['micro_correction_rms_rad']:.3f} rad |")  # fmt: skip
    full = sims["full"]["tip_error_rms_m"]
    for k in ("none", "fixed", "tip"):
        rows.append(f"{sims[k]['tip_error_rms_m'] / full:.0f}x below `{k}`")
    return rows


def test_claims_table_matches_summary(summary, readme):
    missing = [e for e in expected_claims(summary) if e not in readme]
    assert not missing, f"README disagrees with {SUMMARY.name}: not found {missing}"


def test_claims_verdicts_match_summary(summary, readme):
    """The "holds here?" column says yes/no as summary.json's claims do, row by row."""
    section = readme.split("| the paper's claim |")[1].split("\n\n")[0]
    rows = [r for r in section.splitlines()[2:] if r.startswith("|")]
    verdicts = [r.split("|")[2].strip().strip("*") for r in rows]
    assert verdicts == ["yes" if c["holds"] else "no" for c in summary["claims"]]


def test_simulation_table_matches_summary(summary, readme):
    missing = [e for e in expected_simulation(summary) if e not in readme]
    assert not missing, f"README disagrees with {SUMMARY.name}: not found {missing}"


def test_reproduce_timing_states_the_run_and_the_machine(summary, readme):
    m = re.search(r"`mmm reproduce --out figures` \((\d+) s wall [^)]*\)", readme)
    assert m, "README must state how long mmm reproduce took"
    assert int(m.group(1)) == round(summary["wall_time_s"])
    assert "2-core" in m.group(0) and "load" in m.group(0)


def test_summary_is_the_run_of_the_shown_figures(summary):
    folder = SUMMARY.parent
    for name in summary["figures"].values():
        assert (folder / name).is_file(), name
    assert (folder / summary["simulation"]["figure"]).is_file()
    assert summary["quick"] is False and summary["seed"] == 0


def test_no_stale_copies_of_the_results_tables():
    """docs/ points at README's tables instead of copying numbers that drift."""
    planning = (ROOT / "docs" / "planning.md").read_text()
    dynamics = (ROOT / "docs" / "dynamics.md").read_text()
    assert "mean Ic: a " not in planning and "| claim (paper) |" not in planning
    assert "| strategy | tip error rms (mm)" not in dynamics
    spatial = (ROOT / "docs" / "spatial.md").read_text()
    assert "| compensation (paper scheme) |" not in spatial


def test_ur5_table_matches_its_run(readme):
    """README's UR5 table against the committed ``examples/ur5.py`` run."""
    s = json.loads((ROOT / "docs" / "img" / "ur5" / "summary.json").read_text())
    e = s["tip_error"]
    rows = {
        "compensation (endpoint law, the default)": e["full"],
        "no compensation": e["none"],
        "compensation + Fig. 5 sinusoid (5 mm / 5 mrad, 3 Hz)": e["full+sinusoid"],
        "no compensation + Fig. 5 sinusoid": e["none+sinusoid"],
    }
    for label, v in rows.items():
        row = f"| {label} | {_mm(v['rms_m'])} | {_mm(v['max_m'])} |"
        assert row in readme, f"README's UR5 row disagrees with the run: expected {row}"
    assert f"{_mm(e['none']['rms_m'])[:-3]} to {_mm(e['full']['rms_m'])}" in readme
    assert (
        f"({_mm(e['none+sinusoid']['rms_m'])[:-3]} -> {_mm(e['full+sinusoid']['rms_m'])})" in readme
    )
    assert f"({s['samples']} samples, 2 s)" in readme
    t = s["timings_s"]
    assert f"took {t['total']:.0f} s, {t['plan']:.0f} s of it planning" in readme


def test_ur5_macro_table_matches_its_run(readme):
    """README's whole-UR5-macro table (issue 12) against the committed examples/ur5_macro.py
    run."""
    s = json.loads((ROOT / "docs" / "img" / "ur5_macro" / "summary.json").read_text())
    e = s["tip_error"]
    mm = lambda v: f"{1e3 * v:.3g} mm"  # noqa: E731
    for label, key in (
        ("compensation (endpoint law, the default)", "full"),
        ("no compensation", "none"),
    ):
        row = f"| {label} | {mm(e[key]['rms_m'])} | {mm(e[key]['max_m'])} |"
        assert row in readme, f"README's whole-UR5 row disagrees with the run: expected {row}"
    assert f"{s['plan_ms_per_sample_cpu']:.0f} ms CPU\nper sample" in readme
    g = s["first_sample_self_motion"]
    assert f"{100 * g['gain_median']:.1f} % (median)" in readme
    assert f"{100 * g['gain_max']:.1f} % (max)" in readme
    assert s["within_joint_limits"] and s["max_plan_tip_error_m"] < 1e-9


def test_ur5_boom_table_matches_its_run(readme):
    """README's boom + whole-UR5 (pose task) table against the committed
    examples/ur5_micro_boom.py run."""
    s = json.loads((ROOT / "docs" / "img" / "ur5_boom" / "summary.json").read_text())
    e = s["tip_error"]
    f = lambda v: f"{1e3 * v:.3g}"  # noqa: E731
    c = s["closed_loop"]
    for label, v in (
        ("closed loop, 6-D compensation", c["full"]),
        ("closed loop, no compensation", c["none"]),
        ("closed loop with gravity, 6-D compensation", c["full, gravity"]),
        ("closed loop with gravity, no compensation", c["none, gravity"]),
        ("static sag, no compensation", e["none"]),
        ("static sag, one-step compensation (eq. 11 in 6-D)", e["one-step"]),
        ("static sag, iterated compensation", e["iterated"]),
    ):
        p, o = v["position_m"], v["orientation_rad"]
        row = (
            f"| {label} | {f(p['rms'])} mm | {f(p['max'])} mm | {f(o['rms'])} mrad | "
            f"{f(o['max'])} mrad |"
        )
        assert row in readme, f"README's boom row disagrees with the run: expected {row}"
    assert f"{s['plan_ms_per_sample_cpu']:.0f} ms CPU per sample" in readme
    sim = s["simulation"]
    assert f"{1e3 * sim['dt_s']:g} ms control period, {sim['substeps']} substeps" in readme
    assert s["max_plan_position_error_m"] < 1e-6 and s["max_plan_orientation_error_rad"] < 1e-6
