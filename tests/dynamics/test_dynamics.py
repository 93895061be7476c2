"""Flexible dynamics against closed-form beam theory, Pinocchio's rigid model and itself."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import scipy.optimize
from conftest import ROOT
from reference_integrators import rk4_step

import mmm
from mmm.dynamics import FlexibleModel, deflection_map, measure_deflection

RHO_A, L, EI = 0.2, 0.5, 1.0


def _beam_arm(tip_mass=0.0, tip_izz=0.0, modes=2, EI_=EI):
    """A planar 2+2 arm whose link1 is a clamped beam when joint2.. are locked; everything
    outboard is massless except an optional payload fixed at link1's tip."""
    payload = ""
    if tip_mass > 0 or tip_izz > 0:
        payload = f"""
  <joint name="pl_mount" type="fixed"><parent link="link1"/><child link="payload"/>
    <origin xyz="{L} 0 0"/></joint>
  <link name="payload"><inertial><mass value="{tip_mass}"/>
    <inertia ixx="1e-9" ixy="0" ixz="0" iyy="1e-9" iyz="0" izz="{tip_izz}"/></inertial></link>"""
    m = RHO_A * L
    return mmm.load(
        f"""<robot name="beam" xmlns:mmm="urn:mmm:1">
  <mmm:arm macro="joint1 joint2" micro="joint3 joint4" division_frame="l2tip" tip_frame="tip"/>
  <link name="base"/>
  <joint name="joint1" type="revolute"><parent link="base"/><child link="link1"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <link name="link1"><mmm:flexible EI="{EI_}" rho_A="{RHO_A}" modes="{modes}"/>
    <inertial><origin xyz="{L / 2} 0 0"/><mass value="{m}"/>
    <inertia ixx="1e-9" ixy="0" ixz="0" iyy="{m * L**2 / 12}" iyz="0" izz="{m * L**2 / 12}"/>
    </inertial></link>{payload}
  <joint name="joint2" type="revolute"><parent link="link1"/><child link="link2"/>
    <origin xyz="{L} 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <link name="link2"/>
  <joint name="l2tip_mount" type="fixed"><parent link="link2"/><child link="l2tip"/>
    <origin xyz="0.3 0 0"/></joint>
  <link name="l2tip"/>
  <joint name="joint3" type="revolute"><parent link="l2tip"/><child link="link3"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <link name="link3"/>
  <joint name="joint4" type="revolute"><parent link="link3"/><child link="link4"/>
    <origin xyz="0.1 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <link name="link4"/>
  <joint name="tip_mount" type="fixed"><parent link="link4"/><child link="tip"/>
    <origin xyz="0.1 0 0"/></joint>
  <link name="tip"/>
</robot>"""
    )


def _tip_load_det(b, mu, j):
    """Clamped beam, tip mass mu = M/(rho_A L), tip inertia j = J/(rho_A L^3), b = beta L:
    determinant of the boundary conditions EI w''(L) = J w^2 w'(L), EI w'''(L) = -M w^2 w(L)
    for w = A (cosh - cos) + B (sinh - sin) (normalised)."""
    c, s, ch, sh = np.cos(b), np.sin(b), np.cosh(b), np.sinh(b)
    W = np.array([ch - c, sh - s])
    W1 = b * np.array([sh + s, ch - c])
    W2 = b**2 * np.array([ch + c, sh + s])
    W3 = b**3 * np.array([sh - s, ch + c])
    return np.linalg.det(np.array([W2 - j * b**4 * W1, W3 + mu * b**4 * W])) / (1 + b**6)


def _roots(fun, n, hi=12.0):
    bs = np.linspace(0.05, hi, 6000)
    v = np.array([fun(b) for b in bs])
    out = [
        scipy.optimize.brentq(fun, bs[i], bs[i + 1])
        for i in range(len(bs) - 1)
        if np.sign(v[i]) != np.sign(v[i + 1])
    ]
    return np.array(out[:n])


def _omega(bL, rho_A=RHO_A, length=L, EI_=EI):
    return bL**2 * np.sqrt(EI_ / (rho_A * length**4))


def test_clamped_free_frequencies():
    # clamped-free: 1 + cos b cosh b = 0
    bL = _roots(lambda b: 1 + np.cos(b) * np.cosh(b), 2)
    assert np.allclose(bL, [1.8751, 4.6941], atol=1e-4)
    fm = FlexibleModel(_beam_arm(), n_segments=40)
    w = fm.basis.links[0].omega
    assert np.all(np.abs(w / _omega(bL) - 1) < 0.005)


@pytest.mark.parametrize("mu, j", [(1.0, 0.0), (1.0, 0.05), (0.5, 0.2)])
def test_tip_mass_and_inertia_frequencies(mu, j):
    arm = _beam_arm(tip_mass=mu * RHO_A * L, tip_izz=j * RHO_A * L**3)
    bL = _roots(lambda b: _tip_load_det(b, mu, j), 2)
    if j == 0:
        assert np.allclose(bL, [1.2479, 4.0311], atol=1e-4)  # docs/design.md, reference values
    fm = FlexibleModel(arm, n_segments=40)
    w = fm.basis.links[0].omega
    assert np.all(np.abs(w / _omega(bL) - 1) < 0.01)


def test_deluca_siciliano_clamped_mass_frequencies():
    arm = mmm.load(ROOT / "urdf" / "deluca_2link.urdf")
    fm = FlexibleModel(arm, n_segments=40, tip_load="lumped")
    f = np.concatenate([lm.frequencies_hz for lm in fm.basis.links])
    assert np.all(np.abs(f / np.array([0.48, 1.80, 2.18, 15.91]) - 1) < 0.01)
    # and against the tip-load frequency equation with the loads computed here
    m_h2, J_h2, m2, m_p, J_p = 1.0, 0.1, RHO_A * L, 0.1, 5e-4
    M1 = m_h2 + m2 + m_p
    J1 = J_h2 + RHO_A * L**3 / 3 + m_p * L**2 + J_p
    for k, (M, J) in enumerate([(M1, J1), (m_p, J_p)]):
        bL = _roots(lambda b, M=M, J=J: _tip_load_det(b, M / (RHO_A * L), J / (RHO_A * L**3)), 2)
        assert np.all(np.abs(fm.basis.links[k].omega / _omega(bL) - 1) < 0.01)


def _static_tip(fm, force=None, moment=None):
    """Static modal deflection of link1 (joints locked) under a tip force / moment: K d = f."""
    seg = fm.segments
    x0 = fm.state(fm.arm.neutral())
    qp = fm.segment_configuration(x0)
    J = pin.computeJointJacobian(seg.model, seg.data, qp, seg.links[0].tip_joint)
    pin.forwardKinematics(seg.model, seg.data, qp)
    R = seg.data.oMi[seg.links[0].tip_joint].rotation
    w = np.zeros(6)  # wrench in the tip joint's local frame
    if force is not None:
        w[:3] = R.T @ force
    if moment is not None:
        w[3:] = R.T @ moment
    f = fm.T.T @ (J.T @ w)
    nq = fm.n_joints
    d = np.linalg.solve(fm.K[nq:, nq:], f[nq:])
    return measure_deflection(fm, fm.state(fm.arm.neutral(), d))


@pytest.mark.parametrize("modes, tol_w, tol_slope", [(2, 0.01, 0.04), (4, 0.002, 0.01)])
def test_static_tip_force(modes, tol_w, tol_slope):
    P = 1e-3  # small: linear regime
    fm = FlexibleModel(_beam_arm(modes=modes), n_segments=40)
    d = _static_tip(fm, force=np.array([0.0, P, 0.0]))
    assert abs(d.eps[0] / (P * L**3 / (3 * EI)) - 1) < tol_w
    assert abs(d.alpha[0] / (P * L**2 / (2 * EI)) - 1) < tol_slope


def test_static_tip_moment_converges_with_modes():
    Mz = 1e-3
    errs = []
    for modes in (2, 4, 8):
        fm = FlexibleModel(_beam_arm(modes=modes), n_segments=40)
        d = _static_tip(fm, moment=np.array([0.0, 0.0, Mz]))
        errs.append(abs(d.alpha[0] / (Mz * L / EI) - 1))
        assert abs(d.eps[0] / (Mz * L**2 / (2 * EI)) - 1) < 0.05
    assert errs[0] > errs[1] > errs[2]
    assert errs[0] > 0.1 and errs[2] < 0.06  # docs/design.md: 2 modes recover 80 % of the slope


def _paper_xml(**replace):
    xml = (ROOT / "urdf" / "paper_4dof.urdf").read_text()
    for a, b in replace.items():
        xml = xml.replace(a, b)
    return xml


def test_rigid_reduction_is_pinocchio_exactly():
    xml = _paper_xml(**{'<mmm:flexible EI="4.725" rho_A="0.243" modes="2" damping="0.02"/>': ""})
    arm = mmm.load(xml)
    assert not arm.flexible
    fm = FlexibleModel(arm)
    assert fm.n_modes == 0 and fm.nx == arm.n_joints
    rng = np.random.default_rng(1)
    for _ in range(5):
        q, v, tau = rng.normal(size=(3, arm.n_joints))
        qp = arm.to_pin(q)
        M = pin.crba(arm.model, arm.data, qp).copy()
        h = pin.nonLinearEffects(arm.model, arm.data, qp, v).copy()
        a = pin.aba(arm.model, arm.data, qp, v, tau).copy()
        assert np.allclose(fm.mass(q), M, rtol=1e-13, atol=1e-15)
        assert np.allclose(fm.bias(q, v), h, rtol=1e-13, atol=1e-15)
        assert np.allclose(fm.forward_dynamics(q, v, tau), a, rtol=1e-10, atol=1e-12)


def test_joint_block_equals_rigid_arm_when_straight():
    arm = mmm.load(ROOT / "urdf" / "paper_4dof.urdf")
    fm = FlexibleModel(arm)
    q = np.array([0.3, -0.8, 1.1, 0.4])
    M = fm.mass(fm.state(q))[: arm.n_joints, : arm.n_joints]
    Mrig = pin.crba(arm.model, arm.data, arm.to_pin(q))
    # the URDF link inertials are rods up to their rounding (izz 2.531e-3 vs m L^2/12)
    assert np.allclose(M, Mrig, atol=1e-6)
    assert np.allclose(fm.mass(fm.state(q)), fm.mass(fm.state(q)).T)


def test_large_EI_reproduces_the_rigid_arm():
    xml = _paper_xml(**{'EI="4.725"': 'EI="47250"', 'damping="0.02"': 'damping="0.0"'})
    arm = mmm.load(xml)
    fm = FlexibleModel(arm, n_segments=4)
    q0 = np.array([0.2, 0.5, -0.4, 0.3])
    tau = np.array([0.3, 0.1, 0.01, 0.002])
    x, xd = fm.state(q0), np.zeros(fm.nx)
    f = np.zeros(fm.nx)
    f[: arm.n_joints] = tau
    h, n = 1e-5, 5000  # 50 ms
    for _ in range(n):
        x, xd = rk4_step(fm, x, xd, f, h)
    qr_ang, vr_ang = q0.copy(), np.zeros(arm.n_joints)
    for _ in range(n // 10):  # rigid reference, RK4 on Pinocchio ABA

        def acc(qa, va):
            return pin.aba(arm.model, arm.data, arm.to_pin(qa), va, tau)

        k1 = acc(qr_ang, vr_ang)
        k2 = acc(qr_ang + 5 * h * vr_ang, vr_ang + 5 * h * k1)
        k3 = acc(qr_ang + 5 * h * (vr_ang + 5 * h * k1), vr_ang + 5 * h * k2)
        k4 = acc(qr_ang + 10 * h * (vr_ang + 5 * h * k2), vr_ang + 10 * h * k3)
        qr_ang = qr_ang + 10 * h / 6 * (
            vr_ang + 2 * (vr_ang + 5 * h * k1) + 2 * (vr_ang + 5 * h * k2) + vr_ang + 10 * h * k3
        )
        vr_ang = vr_ang + 10 * h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    moved = np.abs(qr_ang - q0).max()
    assert moved > 1e-3
    assert np.abs(x[: arm.n_joints] - qr_ang).max() < 1e-3 * moved
    assert np.abs(x[arm.n_joints :]).max() < 1e-6


def test_energy_conserved_torque_free_undamped():
    arm = mmm.load(_paper_xml(**{'damping="0.02"': 'damping="0.0"'}))
    fm = FlexibleModel(arm, n_segments=6)
    x = fm.state([0.3, -0.6, 0.9, 0.2], [0.01, 0.001, -0.008, 0.0005])
    xd = np.concatenate([[0.5, -0.8, 1.0, 2.0], np.zeros(fm.n_modes)])
    e0 = fm.energy(x, xd).total
    f = np.zeros(fm.nx)
    h = 5e-5  # the tightest setting: RK4's energy error scales as h^5 here
    for _ in range(round(2.0 / h)):
        x, xd = rk4_step(fm, x, xd, f, h)
    e1 = fm.energy(x, xd).total
    assert abs(e1 - e0) / abs(e0) < 1e-6


def test_mass_and_bias_against_finite_differences_of_energy():
    # d/dt (dL/dxd) - dL/dx = M xdd + h + K x: check h via the Lagrangian's derivatives
    arm = mmm.load(ROOT / "urdf" / "paper_4dof.urdf")
    fm = FlexibleModel(arm, n_segments=6)
    rng = np.random.default_rng(3)
    x = fm.state(rng.normal(size=4), 0.01 * rng.normal(size=fm.n_modes))
    xd = rng.normal(size=fm.nx)
    eps = 1e-6

    def T_kin(x_, xd_):
        return 0.5 * xd_ @ fm.mass(x_) @ xd_

    dT_dx = np.array(
        [(T_kin(x + eps * e, xd) - T_kin(x - eps * e, xd)) / (2 * eps) for e in np.eye(fm.nx)]
    )
    dM_dt = sum(
        xd[i] * (fm.mass(x + eps * e) - fm.mass(x - eps * e)) / (2 * eps)
        for i, e in enumerate(np.eye(fm.nx))
    )
    h_fd = dM_dt @ xd - dT_dx
    assert np.allclose(fm.bias(x, xd), h_fd, atol=1e-7)


def test_measurement_matches_arm_tip_to_second_order():
    arm = mmm.load(ROOT / "urdf" / "paper_4dof.urdf")
    fm = FlexibleModel(arm)
    q = np.array([0.3, -0.5, 0.7, 0.2])
    errs = []
    for s in (1e-2, 5e-3, 2.5e-3):
        d = s * np.array([1.0, 0.2, -0.7, 0.1])
        x = fm.state(q, d)
        D = measure_deflection(fm, x)
        assert np.allclose(D.vector(), deflection_map(fm) @ d, atol=5 * s**2)
        seg = fm.segments
        pin.framesForwardKinematics(seg.model, seg.data, fm.segment_configuration(x))
        tip = arm.to_task(seg.data.oMf[seg.tip_frame].translation)
        err = np.linalg.norm(tip - arm.tip(q, D.eps, D.alpha))
        assert err < 0.05 * np.linalg.norm(tip - arm.tip(q))
        errs.append(err)
    assert 3.0 < errs[0] / errs[1] < 5.0 and 3.0 < errs[1] / errs[2] < 5.0


def test_natural_frequencies():
    arm = mmm.load(ROOT / "urdf" / "paper_4dof.urdf")
    w = mmm.natural_frequencies(arm, arm.neutral())
    # the URDF's two modes per link: the fourth frequency is not converged and is dropped
    assert w.shape == (3,) and np.all(np.diff(w) > 0) and w[0] > 0
    w20 = FlexibleModel(arm, n_segments=20).natural_frequencies(arm.neutral())
    assert np.allclose(w, w20[:3])
    # stiffness x 4 doubles every frequency
    stiff = mmm.load(_paper_xml(**{'EI="4.725"': 'EI="18.9"'}))
    assert np.allclose(mmm.natural_frequencies(stiff, arm.neutral()), 2 * w, rtol=1e-9)


@pytest.mark.parametrize(
    "attr", ['modes="0"', 'EI="0"', 'EI="-1"', 'modes="1.5"'], ids=["modes0", "EI0", "EIneg", "m"]
)
def test_bad_annotations_rejected_at_load(attr):
    key = "modes" if attr.startswith("modes") else "EI"
    old = 'modes="2"' if key == "modes" else 'EI="4.725"'
    with pytest.raises(mmm.AnnotationError, match=key):
        mmm.load(_paper_xml(**{old: attr}))


def test_bad_model_input():
    arm = mmm.load(ROOT / "urdf" / "paper_4dof.urdf")
    with pytest.raises(mmm.MmmError, match="n_segments"):
        FlexibleModel(arm, n_segments=0)
    with pytest.raises(mmm.MmmError, match="modes=2"):
        FlexibleModel(arm, n_segments=1)
    fm = FlexibleModel(arm)
    with pytest.raises(mmm.MmmError, match="expected"):
        fm.mass(np.zeros(3))
    with pytest.raises(mmm.MmmError, match="tip_load"):
        FlexibleModel(arm, tip_load="x")


def test_spatial_arm_bends_in_two_planes():
    xml = (ROOT / "urdf" / "spatial_6dof.urdf").read_text().replace('damping="0.02"', 'damping="0"')
    arm = mmm.load(xml)
    fm = FlexibleModel(arm, n_segments=6)
    assert fm.n_modes == sum(2 * f.modes for f in arm.flexible)
    assert {(lm.link, lm.plane) for lm in fm.basis.links} == {
        (f.link, p) for f in arm.flexible for p in (0, 1)
    }
    q = np.array([0.3, -0.5, 0.7, 0.2, 0.1, 0.4])
    errs = []
    for s in (1e-2, 5e-3):
        d = s * np.linspace(1.0, -0.5, fm.n_modes)
        x = fm.state(q, d)
        D = measure_deflection(fm, x)
        assert D.eps.shape == (2, 2) and D.alpha.shape == (2, 2)
        assert np.allclose(D.vector(), deflection_map(fm) @ d, atol=5 * s**2)
        seg = fm.segments
        pin.framesForwardKinematics(seg.model, seg.data, fm.segment_configuration(x))
        tip = seg.data.oMf[seg.tip_frame].translation
        errs.append(np.linalg.norm(tip - arm.tip(q, D.eps, D.alpha)))
        assert errs[-1] < 0.05 * np.linalg.norm(tip - arm.tip(q))
    assert 3.0 < errs[0] / errs[1] < 5.0
    # torque-free, undamped: energy conserved (stiff: the bare micro joints are light)
    x = fm.state(q, 1e-3 * np.ones(fm.n_modes))
    xd = np.concatenate([0.5 * np.ones(arm.n_joints), np.zeros(fm.n_modes)])
    e0 = fm.energy(x, xd).total
    for _ in range(2000):
        x, xd = rk4_step(fm, x, xd, np.zeros(fm.nx), 1e-5)
    assert abs(fm.energy(x, xd).total / e0 - 1) < 1e-6
