"""mmm.reproduce: figures, summary.json, and the kinematic disturbance test of Fig. 5."""

from __future__ import annotations

import json

import numpy as np
import pytest

import mmm
from mmm import reproduce


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    summary = reproduce.run(out, quick=True)
    return out, summary


def test_figures_and_summary_written(quick_run):
    out, summary = quick_run
    pngs = sorted(out.glob("*.png"))
    assert len(pngs) >= 5
    for f in pngs:
        assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f.stat().st_size > 10_000
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk["figures"] == summary["figures"]
    assert set(summary["figures"].values()) <= {f.name for f in pngs}
    for claim in on_disk["claims"]:
        assert isinstance(claim["holds"], bool) and claim["evidence"]


def test_summary_numbers_are_the_figures_numbers(quick_run):
    _, s = quick_run
    for c, (a1, a2) in reproduce.CASES.items():
        case = s["fig1_fig2_fig3_cases"][c]
        assert (case["a1"], case["a2"]) == (a1, a2)
        ic = np.array(s["fig3_compensability"][c])
        assert case["mean_Ic"] == pytest.approx(ic.mean())
        assert case["min_Ic"] == pytest.approx(ic.min())
    # compensability-only maximises Ic sample by sample: never (much) below the others
    b = np.array(s["fig3_compensability"]["b"])
    for c in ("a", "c"):
        assert np.mean(b >= np.array(s["fig3_compensability"][c]) - 1e-12) > 0.9
    fixed = s["fig5_disturbance"]["strategies"]["fixed"]
    assert fixed["micro_adjustment_max_rad"] == 0.0
    assert fixed["tip_error_after_rms_m"] == fixed["tip_error_before_rms_m"]
    exact = s["fig5_disturbance"]["exact_compensation"]["strategies"]
    assert exact["full"]["tip_error_after_max_m"] < 1e-9


def test_literal_paper_path_refusal_recorded(quick_run, paper_arm):
    _, s = quick_run
    ref = s["paper_path_refused"]
    path = mmm.paths.circle(**reproduce.PAPER_CIRCLE, samples=120)
    dist = np.linalg.norm(path.points, axis=1)
    first = int(np.argmax(dist > 1.32))
    assert ref["index"] == first
    assert ref["missing_m"] == pytest.approx(dist[first] - 1.32)
    assert s["path"]["params"]["center"] == list(reproduce.REPRODUCTION_CIRCLE["center"])


def test_disturbance_test_orders(paper_arm):
    """The paper's one-step correction leaves a residual of second order in the deflection;
    the exact (iterated) one none."""
    path = mmm.paths.circle(**reproduce.REPRODUCTION_CIRCLE, samples=8)
    plan = mmm.plan(paper_arm, path, optimizer="ga", generations=20, population=48,
                    check_limits=False)  # fmt: skip
    small = reproduce.disturbance_test(paper_arm, plan, amplitude=1e-3)
    large = reproduce.disturbance_test(paper_arm, plan, amplitude=1e-2)
    nz = small["error_before"] > 1e-6
    r_small = small["error_after"][nz] / small["error_before"][nz]
    r_large = large["error_after"][nz] / large["error_before"][nz]
    assert np.all(r_small < 0.05)
    # residual / error grows linearly with the amplitude (second-order residual)
    assert np.median(r_large / r_small) == pytest.approx(10.0, rel=0.2)
    exact = reproduce.disturbance_test(paper_arm, plan, amplitude=1e-2, iterations=20)
    assert exact["error_after"].max() < 1e-10
