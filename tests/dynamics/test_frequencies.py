"""Locked-joint frequencies with error estimates and preload, against an independent FEM.

The reference is a Hermite (Euler-Bernoulli) beam finite-element model of the paper arm written
here from the URDF's numbers: both macro links as one clamped beam (joints locked, arm
stretched out along x), the elbow motor a point mass with its inertia at x = 0.5 m, the micro
arm, its motors and the payload one rigid body at the macro tip, and for gravity along the arm
the geometric stiffness of the axial force (tension of everything outboard) on every element
plus the pendulum stiffness ``g_a S`` of the tip body.  It shares nothing with mmm's segment
chain and assumed modes.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
import scipy.linalg
from conftest import ROOT

import mmm
from mmm.dynamics import FlexibleModel, frequency_report, static_equilibrium
from mmm.reproduce.scenario import paper_arm

EI, RHO_A, L = 4.725, 0.243, 0.5
ELBOW = (0.25, 7.8e-5)  # mass kg, izz kg m^2 at x = 0.5 m
# the rigid body at the macro tip: (mass, offset along x from the tip, izz about its centre)
TIP_BODIES = [
    (0.12, 0.0, 2.4e-5),
    (0.04, 0.08, 8.53e-5),
    (0.06, 0.16, 6.75e-6),
    (0.03, 0.24, 6.4e-5),
    (0.02, 0.32, 8e-7),
]


def paper_arm_fem(n_el: int = 20, g_axial: float = 0.0) -> np.ndarray:
    """Locked frequencies (Hz) of the stretched-out paper arm; ``g_axial`` (m/s^2) is gravity
    along the arm's outward axis (+: hanging, tension; -: standing up, compression)."""
    n = 2 * n_el  # elements over both links
    le = 2 * L / n
    nd = 2 * (n + 1)
    K = np.zeros((nd, nd))
    M = np.zeros((nd, nd))
    l = le
    ke = EI / l**3 * np.array(
        [[12, 6 * l, -12, 6 * l], [6 * l, 4 * l**2, -6 * l, 2 * l**2],
         [-12, -6 * l, 12, -6 * l], [6 * l, 2 * l**2, -6 * l, 4 * l**2]]
    )  # fmt: skip
    me = RHO_A * l / 420 * np.array(
        [[156, 22 * l, 54, -13 * l], [22 * l, 4 * l**2, 13 * l, -3 * l**2],
         [54, 13 * l, 156, -22 * l], [-13 * l, -3 * l**2, -22 * l, 4 * l**2]]
    )  # fmt: skip
    kg = np.array(
        [[36, 3 * l, -36, 3 * l], [3 * l, 4 * l**2, -3 * l, -(l**2)],
         [-36, -3 * l, 36, -3 * l], [3 * l, -(l**2), -3 * l, 4 * l**2]]
    ) / (30 * l)  # fmt: skip
    m_tip = sum(b[0] for b in TIP_BODIES)
    S_tip = sum(b[0] * b[1] for b in TIP_BODIES)
    J_tip = sum(b[2] + b[0] * b[1] ** 2 for b in TIP_BODIES)
    for e in range(n):
        x_mid = (e + 0.5) * le
        outboard = RHO_A * (2 * L - x_mid) + m_tip + (ELBOW[0] if x_mid < L else 0.0)
        P = g_axial * outboard  # tension, N
        s = slice(2 * e, 2 * e + 4)
        K[s, s] += ke + P * kg
        M[s, s] += me
    e_node = 2 * n_el  # the elbow node's w dof
    M[e_node, e_node] += ELBOW[0]
    M[e_node + 1, e_node + 1] += ELBOW[1]
    t = 2 * n
    M[t : t + 2, t : t + 2] += np.array([[m_tip, S_tip], [S_tip, J_tip]])
    K[t + 1, t + 1] += g_axial * S_tip
    w2 = scipy.linalg.eigh(K[2:, 2:], M[2:, 2:], eigvals_only=True)
    return np.sqrt(w2) / (2 * np.pi)


@pytest.fixture(scope="module")
def arm():
    return paper_arm()


def test_the_fem_itself_converges():
    # the reference must be converged where it is used: 10 and 20 elements per link agree
    assert np.allclose(paper_arm_fem(10)[:5], paper_arm_fem(20)[:5], rtol=2e-4)


def test_locked_frequencies_1_to_4_and_the_estimate_covers_the_truncated_model(arm):
    fem = paper_arm_fem(20)[:4]
    rep = frequency_report(arm, arm.neutral())  # the URDF's 2 modes per link, n_s = 20
    # the refined estimate is within 0.5 % of the FEM on all four
    assert np.all(np.abs(rep.reference_hz - fem) / fem < 0.005)
    # the truncated model's own error is covered by its estimate (the 4th is ~28 % high)
    actual = np.abs(rep.hz - fem) / fem
    assert np.all(rep.error >= actual)
    assert actual[3] > 0.2 and not rep.converged[3] and np.all(rep.converged[:3])
    # natural_frequencies drops what the estimate does not vouch for
    w = mmm.natural_frequencies(arm, arm.neutral())
    assert np.allclose(w, rep.omega[:3])
    # three modes per link resolve the fourth: 47 Hz, not 60
    w3 = mmm.natural_frequencies(arm, arm.neutral(), modes=3) / (2 * np.pi)
    assert len(w3) >= 4
    assert np.all(np.abs(w3[:4] - fem) / fem < 0.005)


@pytest.mark.parametrize("g_axial", [-9.81, 9.81])  # standing up, hanging
def test_preloaded_first_frequency_in_both_gravity_poses(arm, g_axial):
    fem = paper_arm_fem(20, g_axial)[0]
    # q = 0: the arm along world x; gravity along -x stands it up, along +x hangs it
    rep = frequency_report(arm, arm.neutral(), gravity=(g_axial, 0.0, 0.0))
    assert rep.preloaded
    assert abs(rep.hz[0] - fem) / fem < 0.005
    # and the preload matters: more than 15 % away from the unloaded 0.898 Hz
    unloaded = frequency_report(arm, arm.neutral()).hz[0]
    assert abs(rep.hz[0] - unloaded) / unloaded > 0.15


def test_preloaded_frequencies_are_the_models_own_linearisation(arm):
    # an independent second computation: finite differences of the model's forward dynamics
    # about its static equilibrium (gravity across the arm: the links sag), joints held by
    # the torques that hold them
    g = np.array([0.0, -9.81, 0.0])
    fm = FlexibleModel(arm, n_segments=8, gravity=g)
    q = np.array([0.3, 0.6, -0.4, 0.2])
    eq = static_equilibrium(fm, q)
    assert eq.residual < 1e-9
    n, nm = fm.n_joints, fm.n_modes
    x0 = eq.state
    zero = np.zeros(fm.nx)

    # the modal rows of M xdd = -K x - h: with joints locked, xdd_d = -M_dd^-1 r_d(delta)
    def r(delta):
        x = x0.copy()
        x[n:] = delta
        return (fm.K @ x + fm.bias(x, zero))[n:]

    assert np.abs(r(eq.delta)).max() < 1e-9
    h = 1e-6
    Kfd = np.column_stack(
        [(r(eq.delta + h * e) - r(eq.delta - h * e)) / (2 * h) for e in np.eye(nm)]
    )
    w_fd = np.sqrt(scipy.linalg.eigh(0.5 * (Kfd + Kfd.T), eq.mass, eigvals_only=True))
    w = fm.natural_frequencies(q, preload=True)
    assert np.allclose(w, w_fd, rtol=1e-6)
    # sagging changes them, so the test can fail
    assert not np.allclose(w, fm.natural_frequencies(q), rtol=1e-3)


def test_static_sag_of_a_cantilever_matches_beam_theory():
    # link 1 of a 2+2 arm whose outboard links are massless: a clamped beam with a payload
    from test_dynamics import EI as EI_b
    from test_dynamics import RHO_A as RHO_b
    from test_dynamics import L as L_b
    from test_dynamics import _beam_arm

    m_tip = 0.05
    arm = _beam_arm(tip_mass=m_tip, tip_izz=1e-9, modes=4)
    g = 0.05  # m/s^2: a small sag, where the linear cantilever formulas hold
    fm = FlexibleModel(arm, n_segments=40, gravity=[0.0, -g, 0.0])
    eq = static_equilibrium(fm, arm.neutral())
    tip = eq.delta.sum()  # each mode is scaled to a unit tip deflection
    w, P = RHO_b * g, m_tip * g
    theory = -(w * L_b**4 / (8 * EI_b) + P * L_b**3 / (3 * EI_b))
    assert abs(tip - theory) / abs(theory) < 0.01


def test_bad_arguments(arm):
    with pytest.raises(mmm.ModelError, match="tolerance"):
        frequency_report(arm, arm.neutral(), tolerance=-1)
    with pytest.raises(mmm.ModelError, match="gravity"):
        frequency_report(arm, arm.neutral(), gravity=(1.0, 2.0))
    with pytest.raises(mmm.ModesError, match="modes"):
        frequency_report(arm, arm.neutral(), modes=0)


def test_stated_frequencies_in_readme_and_urdf_are_the_codes(arm):
    # README and the URDF comment quote the locked frequencies; they must be these
    # the refined estimates with three modes per link (all four converged)
    rep = frequency_report(arm, arm.neutral(), modes=3)
    assert np.all(rep.converged[:4])
    w = rep.reference_hz[:4]
    expected = [f"{w[0]:.2f}", f"{w[1]:.1f}", f"{w[2]:.1f}", f"{w[3]:.1f}"]
    phrase = f"{expected[0]}, {expected[1]}, {expected[2]} and {expected[3]} Hz"
    for path in ("README.md", "urdf/paper_4dof.urdf", "docs/dynamics.md"):
        text = (ROOT / path).read_text()
        text = re.sub(r"\s+", " ", text)
        assert phrase in text, f"{path} does not state {phrase}"


def test_joints_free_hub_beam_against_the_frequency_equation():
    # joint 1 free with a hub inertia J_h (its rotor), link 1 a free beam on it, nothing
    # outboard: (J_h b^3 / (rho_A L^3)) (1 + cos b cosh b) + (sin b cosh b - cos b sinh b) = 0
    from scipy.optimize import brentq
    from test_dynamics import EI as EI_b
    from test_dynamics import RHO_A as RHO_b
    from test_dynamics import L as L_b
    from test_dynamics import _beam_arm

    J_h = RHO_b * L_b**3
    arm = _beam_arm(modes=4)

    def det(b):
        return (J_h * b**3 / (RHO_b * L_b**3)) * (1 + np.cos(b) * np.cosh(b)) + (
            np.sin(b) * np.cosh(b) - np.cos(b) * np.sinh(b)
        )

    grid = np.linspace(0.5, 8.0, 400)
    vals = det(grid)
    roots = [
        brentq(det, a, b)
        for a, b, va, vb in zip(grid[:-1], grid[1:], vals[:-1], vals[1:], strict=True)
        if va * vb < 0
    ]
    theory = np.array(roots[:2]) ** 2 * np.sqrt(EI_b / (RHO_b * L_b**4))
    fm = FlexibleModel(arm, n_segments=40, rotor_inertia=[J_h, 1.0, 1.0, 1.0])
    w = fm.natural_frequencies(arm.neutral(), joints="macro-free")[:2]
    assert np.allclose(w, theory, rtol=0.01)
    # locked, the same beam is clamped: lower (clamped-free b = 1.875 < 2.01)
    assert fm.natural_frequencies(arm.neutral())[0] < 0.9 * w[0]


def test_joints_free_truncation_is_flagged():
    # De Luca & Siciliano's arm, macro joints free: the URDF's modes put the fourth frequency
    # 48 % high, and the report says so; more modes per link converge it
    arm = mmm.load(ROOT / "urdf" / "deluca_2link.urdf")
    rep = frequency_report(arm, arm.neutral(), joints="macro-free")
    assert np.all(rep.converged[:3]) and not rep.converged[3]
    rep4 = frequency_report(arm, arm.neutral(), joints="macro-free", modes=4)
    assert rep4.converged[3]
    assert abs(rep4.reference[3] - rep.reference[3]) / rep4.reference[3] < 0.005
    with pytest.raises(mmm.ModelError, match="singular"):
        frequency_report(arm, arm.neutral(), joints="free")
    with pytest.raises(mmm.ModelError, match="joints"):
        frequency_report(arm, arm.neutral(), joints="loose")


def test_buckling_and_collapse_are_errors():
    from test_dynamics import _paper_xml

    soft = mmm.load(_paper_xml(**{'EI="4.725"': 'EI="0.05"'}))
    # standing up, the straight arm is an equilibrium whose stiffness is not positive
    with pytest.raises(mmm.ModelError, match="buckle"):
        frequency_report(soft, soft.neutral(), gravity=(-9.81, 0.0, 0.0))
    # across the arm, it sags beyond any small-deflection model
    fm = FlexibleModel(soft, n_segments=8, gravity=[0.0, -9.81, 0.0])
    with pytest.raises(mmm.ModelError, match="equilibrium"):
        static_equilibrium(fm, soft.neutral())
