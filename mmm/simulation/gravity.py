"""Gravity feed-forward of the closed loop: the links' static sag along the plan.

Under gravity the links sag (on the paper arm up to 0.1 m at the macro tip, stretched out
horizontally).  Three terms compensate it (docs/dynamics.md, "Gravity"):

* the run starts from the static equilibrium at the first reference sample (not from straight
  links, which would drop and ring);
* the macro feed-forward carries gravity on the *flexible* model: the computed torque uses the
  rigid model's gravity, and ``torque`` adds the difference to the joint gravity torques of
  the sagging arm, ``g_q(q, delta_s(q)) - g_rigid(q)``;
* the micro cancels the static sag whole: the modal filter of the endpoint law keeps the
  compensated modes only, and ``deflection`` (the sag's ``[eps; alpha]``) gives the part of it
  the filter drops back as a feed-forward;
* the exact (Newton) part of the correction aims at the desired tip minus the sag's axial
  foreshortening (``tip_offset``), which the deflection coordinates do not carry.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from scipy.interpolate import CubicSpline

from ..dynamics import measured_deflection, planar_tip_map, segment_tips, static_equilibrium
from ..kinematics.pose import compensate_pose, tip_pose

if TYPE_CHECKING:
    from ..dynamics import FlexibleModel
    from .control import ComputedTorque

__all__ = ["StaticSag", "static_sag"]


@dataclass(frozen=True)
class StaticSag:
    """The links' static equilibrium under gravity at every control step.

    Attributes:
        delta: modal coordinates of the sag (T, n_modes), m.
        deflection: its ``[eps; alpha]`` (T, n_deflection), m and rad.
        torque: joint torques to add to the rigid computed torque (T, n_joints), N m.
        tip_offset: the sagging segment model's tip minus ``arm.tip(q, eps, alpha)`` of its
            measured deflection (T, task_dim), m: the beams' axial foreshortening (second
            order in the sag, about 6 mm at 70 mm of sag), which ``[eps; alpha]`` does not
            carry.
        q: the joint angles the sag is solved at (T, n_joints), rad: the reference, with the
            micro at its static compensation when ``compensate`` (the micro's weight moves
            with it and changes the sag).
        tip_gain: ``d tip_offset / d [eps; alpha]`` at the sag (T, task_dim, n_deflection),
            m/m and m/rad: the foreshortening of a deflection about the sag is first order
            in it (``2 eps_s eps``).
    """

    delta: np.ndarray
    deflection: np.ndarray
    torque: np.ndarray
    tip_offset: np.ndarray
    q: np.ndarray
    tip_gain: np.ndarray


def static_sag(
    fm: FlexibleModel,
    torque: ComputedTorque,
    q_ref: np.ndarray,
    every: int = 20,
    compensate: bool = False,
    rounds: int = 10,
) -> StaticSag:
    """The static sag along the reference ``q_ref`` (T, n_joints) rad, solved every ``every``
    control steps (:func:`~mmm.dynamics.static_equilibrium`, joints locked) and interpolated
    in between by a cubic spline.

    Args:
        fm: the flexible model (its gravity is the run's).
        torque: the computed-torque law on the rigid model (same gravity).
        q_ref: the reference joint angles at every control step (T, n_joints), rad.
        every: control steps between two equilibrium solves.
        compensate: solve the sag with the micro at its exact static compensation (a fixed
            point: sag, compensation of it, sag at the compensated micro, until the micro
            moves by less than 1e-10 rad).
        rounds: most rounds of that fixed point.

    Returns:
        The :class:`StaticSag`.

    Raises:
        ModelError: no static equilibrium at some sample (the links buckle).
    """
    T, n = q_ref.shape
    arm = fm.arm
    idx = np.unique(np.r_[np.arange(0, T, every), T - 1])
    seg = fm.segments
    out = {
        "delta": np.zeros((len(idx), fm.n_modes)),
        "deflection": np.zeros((len(idx), arm.n_deflection)),
        "torque": np.zeros((len(idx), n)),
        "tip_offset": np.zeros((len(idx), arm.task_dim)),
        "q": np.zeros((len(idx), n)),
        "tip_gain": np.zeros((len(idx), arm.task_dim * arm.n_deflection)),
    }
    zero = np.zeros(n)
    micro = arm.micro_idx
    fast = planar_tip_map(fm, arm.plane)

    def tips(X: np.ndarray) -> np.ndarray:
        return fast(X) if fast is not None else segment_tips(fm, X)

    for j, k in enumerate(idx):
        q = q_ref[k].copy()
        target = arm.tip(q_ref[k])
        # a pose-task arm's micro also holds the plan's tool rotation
        rotation = tip_pose(arm, q_ref[k]).rotation if arm.task == "pose" else None
        change = np.inf
        for _ in range(rounds + 1):
            eq = static_equilibrium(fm, q)
            x = eq.state
            defl, tip = _offset(fm, x, tips)
            if not compensate or change < 1e-10:
                break
            eps, alpha = arm.split_deflection(defl)
            if rotation is not None:  # 6-D
                goal = pin.SE3(rotation, target - tip)
                q_new = compensate_pose(
                    arm, q_ref[k], eps, alpha, iterations=20, target=goal, micro_start=q[micro]
                ).q
            else:
                q_new = arm.compensate(
                    q_ref[k], eps, alpha, iterations=20, micro_start=q[micro], warn=False,
                    target=target - tip,
                ).q  # fmt: skip
            change = float(np.max(np.abs(q_new[micro] - q[micro])))
            q[micro] = q_new[micro]
        g = fm.TT @ pin.computeGeneralizedGravity(seg.model, seg.data, fm.segment_configuration(x))
        out["delta"][j] = eq.delta
        out["deflection"][j] = defl
        out["torque"][j] = g[:n] - torque(x[:n], zero, zero)
        out["tip_offset"][j] = tip
        out["q"][j] = x[:n]
        if compensate:
            out["tip_gain"][j] = _tip_gain(fm, x, tips).reshape(-1)
    steps = np.arange(T)
    shape = (T, arm.task_dim, arm.n_deflection)
    if len(idx) < 4:  # too few solves for a spline

        def interp(v: np.ndarray) -> np.ndarray:
            return np.stack([np.interp(steps, idx, v[:, i]) for i in range(v.shape[1])], 1)

        res = {name: interp(v) for name, v in out.items()}
    else:  # a C2 interpolation: the micro's feed-forward differentiates it twice
        res = {name: CubicSpline(idx, v, axis=0)(steps) for name, v in out.items()}
    res["tip_gain"] = res["tip_gain"].reshape(shape)
    return StaticSag(**res)


def _offset(
    fm: FlexibleModel, x: np.ndarray, tips: Callable[[np.ndarray], np.ndarray]
) -> tuple[np.ndarray, np.ndarray]:
    """Measured deflection and foreshortening tip offset of the state ``x``."""
    arm = fm.arm
    n = arm.n_joints
    d = np.asarray(measured_deflection(fm, x)).reshape(-1)
    eps, alpha = arm.split_deflection(d)
    return d, tips(x[None])[0] - arm.tip(x[:n], eps, alpha)


def _tip_gain(
    fm: FlexibleModel, x: np.ndarray, tips: Callable[[np.ndarray], np.ndarray], h: float = 1e-6
) -> np.ndarray:
    """``d tip_offset / d [eps; alpha]`` at ``x`` (task_dim, n_deflection), by central
    differences over the modal coordinates and the measurement's Jacobian."""
    n = fm.n_joints
    cols_d, cols_p = [], []
    for i in range(fm.n_modes):
        e = np.zeros_like(x)
        e[n + i] = h
        d1, p1 = _offset(fm, x + e, tips)
        d0, p0 = _offset(fm, x - e, tips)
        cols_d.append((d1 - d0) / (2 * h))
        cols_p.append((p1 - p0) / (2 * h))
    return np.column_stack(cols_p) @ np.linalg.pinv(np.column_stack(cols_d))
