"""Dynamics of a spatial arm (two bending planes per flexible link): energy conservation."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from reference_integrators import rk4_step

import mmm
from mmm.dynamics import FlexibleModel

ROOT = Path(__file__).resolve().parents[2]


def test_spatial_energy_conserved_torque_free_undamped():
    """Torque-free, undamped: the total energy drift vanishes with the RK4 step like h^4 (the
    continuous model conserves energy; the drift is the integrator's)."""
    xml = (ROOT / "urdf" / "spatial_6dof.urdf").read_text().replace('damping="0.02"', 'damping="0"')
    arm = mmm.load(xml)
    fm = FlexibleModel(arm, n_segments=4)
    assert fm.n_modes == 2 * 2 * 2  # 2 links x 2 planes x 2 modes
    delta = np.array([0.004, -0.003, 0.002, 0.001, 0.003, 0.002, -0.001, 0.0005])
    x0 = fm.state([0.3, 0.4, -0.9, 0.2, 0.6, -1.0], delta)
    xd0 = np.concatenate([[0.6, -0.5, 0.8, 1.5, -1.0, 2.0], np.zeros(fm.n_modes)])
    e0 = fm.energy(x0, xd0)
    assert e0.elastic > 0 and e0.kinetic > 0
    drift = []
    for h in (4e-5, 2e-5):
        x, xd = x0, xd0
        for _ in range(round(0.02 / h)):
            x, xd = rk4_step(fm, x, xd, np.zeros(fm.nx), h)
        drift.append(abs(fm.energy(x, xd).total / e0.total - 1))
    assert drift[1] < 1e-4
    assert drift[0] / drift[1] > 10  # RK4: global error ~ h^4 (16)
    # out-of-plane (plane 2) coordinates moved: the planes are coupled through the motion
    assert np.abs(x[arm.n_joints :] - x0[arm.n_joints :]).max() > 1e-4


def test_spatial_planes_have_their_own_stiffness():
    """EI_z scales only the second plane's frequencies: with every joint locked, doubling
    EI_z leaves the plane-1 frequencies and multiplies plane-2 ones by sqrt(2) when the planes
    decouple (an arm straight along x with pitch axes along y: plane 1 = vertical bending)."""
    xml = (ROOT / "urdf" / "spatial_6dof.urdf").read_text()
    stiff = xml.replace('EI="199"', 'EI="199" EI_z="398"')
    q = np.zeros(6)
    w1 = np.sort(FlexibleModel(mmm.load(xml), n_segments=6).natural_frequencies(q))
    w2 = np.sort(FlexibleModel(mmm.load(stiff), n_segments=6).natural_frequencies(q))
    # the soft arm's frequencies come in equal pairs (one per plane); the stiff arm keeps
    # one of each pair and multiplies the other by sqrt(2)
    np.testing.assert_allclose(w1[::2], w1[1::2], rtol=1e-9)
    expected = np.sort(np.concatenate([w1[::2], np.sqrt(2) * w1[::2]]))
    np.testing.assert_allclose(w2, expected, rtol=1e-9)
