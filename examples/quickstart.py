"""Quick start: load the paper arm, deflect it, compensate, measure compensability.

Run: python examples/quickstart.py
"""

from pathlib import Path

import numpy as np

import mmm

ROOT = Path(__file__).resolve().parents[1]
arm = mmm.load(ROOT / "urdf" / "paper_4dof.urdf")
print(arm)

q = np.array([0.3, -0.5, 0.8, 0.4])  # rad, macro joints first
eps, alpha = [1e-3, 0.0], [0.0, 2e-3]  # m, rad: measured tip deflection and slope per link
print("tip (rigid)     :", arm.tip(q))
print("tip (deflected) :", arm.tip(q, eps=eps, alpha=alpha))

one = arm.compensate(q, eps=eps, alpha=alpha)  # the paper's one-step correction (eq. 11)
exact = arm.compensate(q, eps=eps, alpha=alpha, iterations=10)
print(
    f"tip error {one.error_before:.3e} m -> one step {one.residual:.3e} m -> "
    f"iterated {exact.residual:.1e} m"
)
print("micro correction (rad):", exact.delta_micro)
print("compensability Ic (eq. 32):", arm.compensability(q))

# split inverse kinematics: put the division point at p_M and the tip at p (eqs. 14-18)
sol = arm.ik(p=[0.8, 0.3], p_M=[0.7, 0.15], branch=(1, -1))
print("split IK q:", sol.q, "residual", sol.residual, "m")
