"""The accuracy levels meet their stated tolerance on the paper arm's locked frequencies."""

from __future__ import annotations

import numpy as np
import pytest

import mmm
from mmm.dynamics import ACCURACY, FlexibleModel, accuracy_level, frequency_report
from mmm.reproduce.scenario import paper_arm

CONFIGURATIONS = [np.zeros(4), np.array([0.5, 1.2, -0.8, 0.4]), np.array([-1.0, 2.0, 1.5, -1.0])]


@pytest.mark.parametrize("name", list(ACCURACY))
def test_level_meets_its_tolerance(name):
    arm = paper_arm()
    level = accuracy_level(name)
    fm = FlexibleModel(arm, n_segments=level.n_segments, modes=level.modes(arm))
    k = level.frequencies
    for q in CONFIGURATIONS:
        # the reference: two more modes per link than the level, Richardson in n_s = 20, 40
        ref = frequency_report(arm, q, modes=(level.modes(arm) or 2) + 1).reference[:k]
        err = np.abs(fm.natural_frequencies(q)[:k] - ref) / ref
        assert np.all(err < level.tolerance), (name, q, err)
        if name == "default":  # a tolerance that bites: the default is not 'fine'
            assert err.max() > ACCURACY["fine"].tolerance


def test_unknown_level():
    with pytest.raises(mmm.ModelError, match="accuracy"):
        accuracy_level("best")
    with pytest.raises(mmm.SimulationError, match="accuracy"):
        mmm.simulation.SimulationOptions(accuracy="best")
