"""Shared fixtures: the bundled paper arm and paths to the repository's files."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import pytest
from hypothesis import settings

if TYPE_CHECKING:  # imported in the fixtures: tests that parse the sources need no dependency
    import mmm

# Property tests explore deterministically: the same examples on every run and machine.
settings.register_profile("mmm", derandomize=True, deadline=None)
settings.load_profile("mmm")

ROOT = Path(__file__).resolve().parents[1]
PAPER_URDF = ROOT / "urdf" / "paper_4dof.urdf"


@pytest.fixture(scope="session")
def paper_arm() -> mmm.Arm:
    import mmm

    return mmm.load(PAPER_URDF)


@pytest.fixture(scope="session")
def paper_xml() -> str:
    return PAPER_URDF.read_text()
