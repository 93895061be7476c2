"""Joint angles to a Pinocchio configuration in few numpy calls (the hot-path ``to_pin``)."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import pinocchio as pin

from ..description.model import JointInfo

__all__ = ["configuration_map"]


def configuration_map(
    joints: Sequence[JointInfo], model: pin.Model
) -> Callable[[np.ndarray], np.ndarray]:
    """``q -> `` Pinocchio configuration of ``model`` (continuous joints as (cos, sin) pairs):
    ``q0 + P [cos q; sin q; q]``, unchecked.

    Args:
        joints: the arm's joints, base to tip (their ``kind`` and ``idx_q``).
        model: a Pinocchio model of the arm's chain (the arm's model or a copy of it).

    Returns:
        A function of the joint angles ``q`` (n_joints,) rad giving the configuration
        (model.nq,).
    """
    n = len(joints)
    if model.nq == 2 * n and all(
        jt.kind == "continuous" and jt.idx_q == 2 * i for i, jt in enumerate(joints)
    ):
        # [cos q0, sin q0, cos q1, ...] = cos(q[idx] - [0, pi/2, 0, pi/2, ...])
        idx = np.repeat(np.arange(n), 2)
        off = np.tile([0.0, 0.5 * np.pi], n)
        return lambda q: np.cos(q[idx] - off)
    q0 = pin.neutral(model)
    P = np.zeros((model.nq, 3 * n))
    for i, jt in enumerate(joints):
        if jt.kind == "continuous":
            q0[jt.idx_q : jt.idx_q + 2] = 0.0
            P[jt.idx_q, i] = 1.0
            P[jt.idx_q + 1, n + i] = 1.0
        else:
            q0[jt.idx_q] = 0.0
            P[jt.idx_q, 2 * n + i] = 1.0
    return lambda q: q0 + P.dot(np.concatenate((np.cos(q), np.sin(q), q)))
