"""Open-loop integration: the default scheme conserves what the torque-free arm conserves."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import mmm
from mmm.dynamics import FlexibleModel, Stepper
from mmm.reproduce.scenario import paper_arm


def _torque_free_momentum_drift(fm: FlexibleModel, stepper: Stepper, seconds: float) -> float:
    """Largest change of the angular momentum about joint 1, ``(M(x) xd)[0]`` (kg m^2/s):
    exactly conserved torque-free without gravity (q1 is cyclic, every other force internal)."""
    rng = np.random.default_rng(7)
    # spinning at up to 1 rad/s per joint, links released straight (they bend under the
    # centrifugal and Coriolis loads)
    x = fm.state(rng.uniform(-1, 1, fm.n_joints))
    xd = np.concatenate([rng.uniform(-1, 1, fm.n_joints), np.zeros(fm.n_modes)])
    y = np.concatenate([x, xd])
    f = np.zeros(fm.nx)
    p0 = (fm.mass(x) @ xd)[0]
    drift = 0.0
    for k in range(round(seconds / stepper.h)):
        y = stepper.step(y, f)
        if k % 50 == 49:
            p = (fm.mass(y[: fm.nx]) @ y[fm.nx :])[0]
            drift = max(drift, abs(p - p0))
    return drift


@pytest.fixture(scope="module")
def fm():
    return FlexibleModel(paper_arm(), n_segments=8)


def test_open_loop_default_conserves_angular_momentum(fm):
    stepper = Stepper(fm, 1e-3)  # the open-loop default
    assert stepper.method == "rk4"
    drift = _torque_free_momentum_drift(fm, stepper, 2.0)
    assert drift < 1e-8


def test_extrapolated_scheme_warns_open_loop_and_drifts(fm):
    with pytest.warns(mmm.IntegratorWarning, match="closed_loop"):
        stepper = Stepper(fm, 1e-3, "rk4-extrapolated")
    drift = _torque_free_momentum_drift(fm, stepper, 2.0)
    # why it is the closed-loop default only: orders of magnitude worse than RK4 open loop
    exact = _torque_free_momentum_drift(fm, Stepper(fm, 1e-3), 2.0)
    assert drift > 1e3 * exact and drift > 1e-9
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        Stepper(fm, 1e-3, "rk4-extrapolated", closed_loop=True)  # inside a loop: no warning
