"""Reference integrators for the tests, written on the flexible model's *checked public* API
(``mass``, ``bias``, ``forward_dynamics``), independent of the hot path of
:class:`mmm.dynamics.Stepper`."""

from __future__ import annotations

import numpy as np


def rk4_step(fm, x, xd, f, h, frozen_mass: bool = False):
    """One classical RK4 step of ``fm`` under the generalized force ``f`` (nx,) held over ``h``.

    ``frozen_mass``: factor ``M`` once at the start of the step and reuse it in the four stages
    (the bias, spring and damping forces are evaluated at every stage); its local error has an
    ``h^2 |dM/dt|`` term, so it is first order in ``h``.
    """
    n = fm.nx
    f = np.asarray(f, dtype=float)
    if frozen_mass:
        M = fm.mass(x)

        def acc(y):
            rhs = f - fm.K @ y[:n] - fm.D @ y[n:] - fm.bias(y[:n], y[n:])
            return np.linalg.solve(M, rhs)
    else:

        def acc(y):
            return fm.forward_dynamics(y[:n], y[n:], f[: fm.n_joints], f_ext=_extra(fm, f))

    y = np.concatenate((x, xd))
    k1 = np.concatenate((xd, acc(y)))
    y2 = y + (0.5 * h) * k1
    k2 = np.concatenate((y2[n:], acc(y2)))
    y3 = y + (0.5 * h) * k2
    k3 = np.concatenate((y3[n:], acc(y3)))
    y4 = y + h * k3
    k4 = np.concatenate((y4[n:], acc(y4)))
    y = y + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
    return y[:n], y[n:]


def _extra(fm, f):
    """The part of the generalized force ``f`` beyond the joint torques (modal forces)."""
    extra = np.array(f, dtype=float)
    extra[: fm.n_joints] = 0.0
    return extra
