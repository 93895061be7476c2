"""Acceptance study of the followable-plans work: 8 random reachable circles of the paper arm.

Every strategy runs to the end with a valid verdict, ``full`` is at least 8x below ``none`` on
every circle, its worst RMS tip error is at most 1 mm and its median at most 0.3 mm; README's
table is the table of this run (``examples/random_circles.py`` prints it).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from mmm.reproduce import random_circles

README = Path(__file__).resolve().parents[2] / "README.md"
BEGIN, END = "<!-- random-circles:begin -->", "<!-- random-circles:end -->"


@pytest.fixture(scope="module")
def study(paper_arm):
    return random_circles.run(count=8, family_seed=0, plan_seed=0, arm=paper_arm)


def test_no_strategy_fails_on_a_reachable_circle(study):
    assert len(study.rows) == 8
    for row in study.rows:
        assert set(row.valid) == {c[0] for c in random_circles.COLUMNS}
        assert all(row.valid.values()), row
        assert all(np.isfinite(v) for v in row.rms_m.values())
        assert row.peak_deflection_m < 0.05  # well inside the small-deflection range


def test_full_compensation_is_8x_below_none_and_within_a_millimetre(study):
    ratio = study.ratio("none", "full")
    assert np.all(ratio >= 8.0), ratio
    full = study.column("full")
    assert np.max(full) <= 1e-3
    assert np.median(full) <= 0.3e-3
    # and better than both baselines everywhere
    assert np.all(full < study.column("fixed"))
    assert np.all(full < study.column("tip"))


def _readme_table() -> list[list[str]]:
    text = README.read_text()
    if BEGIN not in text or END not in text:
        pytest.fail(f"README.md lacks the random-circles table markers {BEGIN} ... {END}")
    block = text.split(BEGIN, 1)[1].split(END, 1)[0]
    rows = [line for line in block.splitlines() if line.startswith("| ")]
    return [[c.strip() for c in line.strip("|").split("|")] for line in rows[1:]]


def _numbers(cells: list[str]) -> list[float]:
    return [float(re.match(r"[-+0-9.e]+", c.strip("*")).group()) for c in cells]


def test_readme_table_is_this_run(study):
    ours = [
        [c.strip() for c in line.strip("|").split("|")] for line in study.markdown().splitlines()
    ]
    ours = ours[2:]  # header, rule
    theirs = _readme_table()
    assert len(theirs) == len(ours), "README's random-circles table has the wrong number of rows"
    for mine, readme in zip(ours, theirs, strict=True):
        assert mine[0] == readme[0]
        a, b = _numbers(mine[1:-1]), _numbers(readme[1:-1])
        # printed to 3 significant digits; allow for BLAS differences between machines
        np.testing.assert_allclose(a, b, rtol=0.03, err_msg=f"README row {readme[0]!r}")
        assert ("invalid" in " ".join(mine)) == ("invalid" in " ".join(readme))
