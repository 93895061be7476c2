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


def test_fig4_settle_generation_over_all_samples(quick_run):
    """Fig. 4b's data: one settle generation per sample, the first generation whose best
    equals the final best (checked against the stored fitness histories of two samples)."""
    _, s = quick_run
    settle = np.array(s["fig4_settle_generation"])
    assert settle.shape == (s["path"]["samples"],)
    for i, hist in s["fig4_fitness"].items():
        best = np.array(hist["best"])
        g = settle[int(i)]
        assert best[g - 1] <= best[-1] + 1e-15 and (g == 1 or best[g - 2] > best[-1] + 1e-15)
    np.testing.assert_array_equal(
        reproduce.settle_generations([[3.0, 2.0, 2.0, 1.0], [1.0, 1.0, 1.0, 1.0]]), [4, 1]
    )


def test_fig5_is_sampled_finely(paper_arm):
    """At ``rate`` Hz the test runs on the finer grid, joint angles interpolated: at the plan's
    own times it gives the plan-sample result exactly."""
    path = mmm.paths.circle(**reproduce.REPRODUCTION_CIRCLE, samples=9, duration=4.0,
                            time_law="constant")  # fmt: skip
    plan = mmm.plan(paper_arm, path, optimizer="ga", generations=10, population=48,
                    check_limits=False)  # fmt: skip
    coarse = reproduce.disturbance_test(paper_arm, plan)
    fine = reproduce.disturbance_test(paper_arm, plan, rate=200.0)
    assert len(fine["t"]) == 801 and fine["t"][-1] == pytest.approx(4.0)
    every = fine["t"][::100]  # 0, 0.5, ..., 4 s: the plan's sample times
    np.testing.assert_allclose(every, plan.t)
    np.testing.assert_allclose(fine["error_before"][::100], coarse["error_before"], rtol=1e-12)
    # the 2 Hz sinusoid, resolved: the error's peaks reach its envelope between samples
    assert fine["error_before"].max() > coarse["error_before"].max()
    with pytest.raises(mmm.InputError, match="rate"):
        reproduce.disturbance_test(paper_arm, plan, rate=0.0)


@pytest.mark.parametrize("fmt", ["svg", "pdf"])
def test_figure_formats_and_progress(tmp_path, fmt):
    """``fmt`` picks the figure files' format; ``progress`` is called once per step, in order,
    up to its total."""
    calls = []
    s = reproduce.run(tmp_path, quick=True, fmt=fmt, progress=lambda d, t, w: calls.append((d, t)))
    for name in s["figures"].values():
        assert name.endswith(f".{fmt}") and (tmp_path / name).stat().st_size > 1000
    head = (tmp_path / s["figures"]["fig1"]).read_bytes()[:200]
    assert head.startswith(b"%PDF-") if fmt == "pdf" else b"<svg" in head
    assert [d for d, _ in calls] == list(range(1, len(calls) + 1))
    assert calls[-1][0] == calls[-1][1]
    with pytest.raises(mmm.InputError, match="gif"):
        reproduce.run(tmp_path, quick=True, fmt="gif")
