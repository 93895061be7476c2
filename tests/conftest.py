"""Shared fixtures: the bundled paper arm and paths to the repository's files."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import settings

import mmm

# Property tests explore deterministically: the same examples on every run and machine.
settings.register_profile("mmm", derandomize=True, deadline=None)
settings.load_profile("mmm")

ROOT = Path(__file__).resolve().parents[1]
PAPER_URDF = ROOT / "urdf" / "paper_4dof.urdf"


@pytest.fixture(scope="session")
def paper_arm() -> mmm.Arm:
    return mmm.load(PAPER_URDF)


@pytest.fixture(scope="session")
def paper_xml() -> str:
    return PAPER_URDF.read_text()
