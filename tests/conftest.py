"""Shared fixtures: the bundled paper arm, the yaw-pitch-pitch arms and random configurations
of them, and paths to the repository's files."""

from __future__ import annotations

import importlib.util
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING

import pytest
from hypothesis import settings

if TYPE_CHECKING:  # imported in the fixtures: tests that parse the sources need no dependency
    import numpy as np

    import mmm

# Property tests explore deterministically: the same examples on every run and machine.
settings.register_profile("mmm", derandomize=True, deadline=None)
settings.load_profile("mmm")

ROOT = Path(__file__).resolve().parents[1]
PAPER_URDF = ROOT / "urdf" / "paper_4dof.urdf"


def load_example(name: str) -> ModuleType:
    """``examples/<name>.py`` as a module (its arm builders and constants), without running
    its ``main``."""
    spec = importlib.util.spec_from_file_location(name, ROOT / "examples" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="session")
def paper_arm() -> mmm.Arm:
    import mmm

    return mmm.load(PAPER_URDF)


@pytest.fixture(scope="session")
def paper_xml() -> str:
    return PAPER_URDF.read_text()


@pytest.fixture(scope="module", params=["spatial_6dof", "ur5_flexible"])
def ypp_arm(request) -> mmm.Arm:
    """The bundled arms whose macro and micro are both yaw-pitch-pitch."""
    import mmm

    return mmm.load(request.param)


def _random_q(arm: mmm.Arm, n: int, seed: int) -> np.ndarray:
    import numpy as np

    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(arm.lower), arm.lower, -np.pi)
    hi = np.where(np.isfinite(arm.upper), arm.upper, np.pi)
    return rng.uniform(np.maximum(lo, -2.5), np.minimum(hi, 2.5), (n, arm.n_joints))


@pytest.fixture(scope="session")
def random_q() -> Callable[[mmm.Arm, int, int], np.ndarray]:
    """``random_q(arm, n, seed)``: n joint vectors uniform within the limits and +-2.5 rad."""
    return _random_q
