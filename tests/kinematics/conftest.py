"""Fixtures of the yaw-pitch-pitch tests: both bundled arms of that form, random configurations."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

import mmm


@pytest.fixture(scope="module", params=["spatial_6dof", "ur5_flexible"])
def ypp_arm(request) -> mmm.Arm:
    """The bundled arms whose macro and micro are both yaw-pitch-pitch."""
    return mmm.load(request.param)


def _random_q(arm: mmm.Arm, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(arm.lower), arm.lower, -np.pi)
    hi = np.where(np.isfinite(arm.upper), arm.upper, np.pi)
    return rng.uniform(np.maximum(lo, -2.5), np.minimum(hi, 2.5), (n, arm.n_joints))


@pytest.fixture(scope="session")
def random_q() -> Callable[[mmm.Arm, int, int], np.ndarray]:
    """``random_q(arm, n, seed)``: n joint vectors uniform within the limits and +-2.5 rad."""
    return _random_q
