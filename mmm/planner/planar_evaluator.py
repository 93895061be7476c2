"""The closed-form planar objective: the planner's hot path for a planar 2R + 2R arm.

All of the split IK, the Jacobians, ``Ic`` and ``Ie`` in closed form on complex numbers (a 2-D
vector is one complex number, a rotation one product), about 40-80 numpy calls per batch
whatever its size (docs/planning.md measures it).  Its ``Ic`` is tested against the reference
:func:`mmm.kinematics.compensability_from_jacobians` (through :meth:`mmm.Arm.compensability`)
and its ``Ie`` against :meth:`mmm.Arm.energy`.
"""

from __future__ import annotations

import weakref
from typing import TYPE_CHECKING, cast

import numpy as np

from ..errors import InputError, InternalError
from ..kinematics import solve_two_link
from ..linalg import wrap_angle as wrap
from .objective import Evaluation, Evaluator, Fitness, Previous

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from ..kinematics import Arm, PlanarChain, TwoLink
    from .region import Region

__all__ = ["PlanarEvaluator"]

_TWO_PI = 2 * np.pi

# per-arm cache of the per-genome lookup tables (a weak key: it lives as long as the arm)
_TABLES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _genome_table_cache(arm: Arm) -> dict:
    return _TABLES.setdefault(arm, {})


def _c(v: np.ndarray) -> complex:
    return complex(v[0], v[1])


def _angle(z: np.ndarray) -> np.ndarray:
    return np.arctan2(z.imag, z.real)


class PlanarEvaluator(Evaluator):
    """Closed-form batched objective for a planar 2R macro + 2R micro (the paper's arm).

    Vectors of the plane are complex numbers ``x + i y`` in the plane coordinates of
    :attr:`mmm.Arm.plane`; branches are the elbow signs (docs/design.md, "Joints and task
    space").

    Attributes:
        arm: the arm.
        chain: its :class:`~mmm.kinematics.PlanarChain` (geometry at ``q = 0``).
        macro: closed-form model of the macro (joints 0, 1).
        micro: closed-form model of the micro (joints 2, 3).
    """

    @staticmethod
    def unsupported(arm: Arm) -> str | None:
        """Why this evaluator cannot handle ``arm``.

        Args:
            arm: the arm.

        Returns:
            A short reason, or ``None`` when the evaluator handles ``arm``: a planar arm with
            at least one flexible link, a planar 2R macro on joints 0, 1 and a planar 2R micro
            on joints 2, 3 starting at the division point (revolute joint limits are
            honoured: a candidate is legal when its branch's angles are within them).
        """
        if arm.plane is None:
            return "the arm is spatial"
        if not arm.flexible:
            return "the arm has no flexible link (Ic is infinite)"
        macro, micro = arm.two_link
        if macro is None or micro is None:
            return "a sub-arm is not a planar 2R arm"
        ch = arm.planar_chain
        if ch is None:
            return "the arm is spatial"
        if np.linalg.norm(ch.r0[micro.joints[0]] - ch.div0) > 1e-9:
            return "the micro's first joint is not at the division point"
        if macro.joints != (0, 1) or micro.joints != (2, 3) or arm.n_joints != 4:
            return "the chain is not macro joints 0, 1 then micro joints 2, 3"
        return None

    def __init__(self, arm: Arm) -> None:
        """The closed-form evaluator of ``arm``.

        Args:
            arm: a planar 2R + 2R arm (see :meth:`unsupported`).

        Raises:
            InputError: ``arm`` is not one this evaluator handles (:meth:`unsupported`).
            InternalError: the closed form's assumptions on ``S`` and ``P`` do not hold.
        """
        why = self.unsupported(arm)
        if why:
            raise InputError(f"PlanarEvaluator cannot handle arm {arm.name!r}: {why}")
        self.arm = arm
        macro, micro = arm.two_link
        ch = arm.planar_chain
        if macro is None or micro is None or ch is None:
            raise InternalError(
                f"PlanarEvaluator: arm {arm.name!r} passed unsupported() without a planar "
                "chain and two closed-form 2R sub-arms"
            )
        self.chain: PlanarChain = ch
        self.macro: TwoLink = macro
        self.micro: TwoLink = micro
        self.base = _c(ch.r0[0])
        self.a, self.b = macro.a, macro.b
        self.am, self.bm = micro.a, micro.b
        self.cM = (macro.a**2 - macro.b**2) / 2.0
        self.cm = (micro.a**2 - micro.b**2) / 2.0
        self.cab = np.array([[self.cM], [self.cm]])
        self.aa = np.array([[macro.a**2], [micro.a**2]])
        # link directions at q = 0: joint 0 -> 1 and joint 1 -> division point
        seg = [ch.r0[1] - ch.r0[0], ch.div0 - ch.r0[1]]
        lengths = [macro.a, macro.b]
        c3, c4 = ch.costs
        # S and P as linear maps of the rows of B (see terms): c2 for sum w^2 c^2, c0 for
        # sum w^2 |c|^2.  The eps column n_i = u_i kappa_i (u_i the unit link direction),
        # rotated by -90 deg like every other column.
        c2 = np.zeros((2, 8), dtype=complex)
        c0 = np.zeros((2, 8))
        for i, k in enumerate(int(j) for j in ch.flex_joint):
            kappa = -1j * _c(ch.flex_n0[i]) / (_c(seg[k]) / np.linalg.norm(seg[k]))
            we2, wa2 = ch.eps_weight[i] ** 2, ch.alpha_weight[i] ** 2
            c2[0, 1 + k] += we2 * kappa**2 / lengths[k] ** 2  # eps: (v_k / |v_k|)^2 kappa^2
            c0[0, 0] += we2  # |n_i|^2 = 1 (row 0 of B is ones)
            row = 7 if k == 0 else 6  # alpha column: tip minus the link's tip (x or dm)
            c2[0, row] += wa2
            c0[0, row] += wa2
        c2[1, 6], c2[1, 4] = 1 / c3**2, 1 / c4**2  # micro columns: dm and v4
        c0[1, 6], c0[1, 4] = 1 / c3**2, 1 / c4**2
        self.c2, self.c0 = c2, c0
        self.kweights = arm.weights.astype(float)
        # revolute limits narrower than a turn: a joint angle w (wrapped) is legal when
        # (w - lo) mod 2 pi <= span, and its physical value is lo + (w - lo) mod 2 pi
        limited = [j.kind == "revolute" and j.upper - j.lower < 2 * np.pi for j in arm.joints]
        self.limited = np.array(limited)
        self.has_limits = bool(self.limited.any())
        self.lo = np.array(
            [j.lower if m else 0.0 for j, m in zip(arm.joints, limited, strict=True)]
        )
        self.span = np.array(
            [
                j.upper - j.lower + 1e-12 if m else np.inf
                for j, m in zip(arm.joints, limited, strict=True)
            ]
        )
        # per-genome tables (see _genome_tables), shared by every evaluator of this arm
        self._tables = _genome_table_cache(arm)
        # fitness_function treats rows 1, 2, 5, 7 (v1, v2, d, x) as the p-dependent ones and
        # needs P free of them, and S's |c|^2 sum free of all but x
        if abs(c2[1, [1, 2, 5, 7]]).any() or c0[1, [1, 2, 5, 7]].any() or c0[0, [1, 2, 5]].any():
            raise InternalError("P or S's |c|^2 sum depends on a macro row")
        if abs(c2[0, 5]):
            raise InternalError("S depends on the base -> division point row")

    @staticmethod
    def sides(branches: ArrayLike) -> np.ndarray:
        """Complex elbow sides for IK branches (+-1): ``-1j * branch``.

        Args:
            branches: IK branches, each +1 or -1 (any shape).

        Returns:
            Complex sides ``s = -1j * branch`` (same shape).
        """
        return -1j * np.asarray(branches, dtype=float)

    def within_limits(
        self, q: np.ndarray, rows: slice | list[int] | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Joint limits on wrapped joint angles.

        Args:
            q: joint angles, rad, wrapped into (-pi, pi], shape (k, ...) with ``k`` the
                joints ``rows`` (default all four) on the first axis.
            rows: which joints the first axis of ``q`` holds.

        Returns:
            ``(q_rep, legal)``: the angles with limited joints moved into their range by whole
            turns (shape of ``q``), and ``legal`` (``q.shape[1:]``): every limited joint within
            its limits.
        """
        r = slice(None) if rows is None else rows
        shape = (-1,) + (1,) * (q.ndim - 1)
        lo, span, lim = self.lo[r].reshape(shape), self.span[r].reshape(shape), self.limited[r]
        d = np.mod(q - lo, 2 * np.pi)
        legal = np.all(d <= span, axis=0)
        q_rep = np.where(lim.reshape(shape), lo + d, q)
        return q_rep, legal

    def _prev_angles(self, prev: Previous) -> np.ndarray:
        """The previous sample's joint angles (4,), rad, limited joints within their range."""
        if prev.q is not None:
            q = wrap(np.asarray(prev.q, dtype=float))
        else:
            z = np.conj(np.asarray(prev.cache)[:, 0]) * self._zero_orientations()[:, 0]
            q = self.chain.signs * _angle(z)
        return self.within_limits(q[:, None])[0][:, 0]

    def _limited_dq(self, Z: np.ndarray, dq: np.ndarray, prev: Previous) -> np.ndarray:
        """Energy differences (4, n) with limited joints' differences taken between physical
        angles (within limits, not wrapped), from the relative orientations ``Z`` (4, n)."""
        q = self.chain.signs[:, None] * _angle(Z * self._zero_orientations())
        q_rep = self.within_limits(q)[0]
        rows = np.flatnonzero(self.limited)
        dq[rows] = q_rep[rows] - self._prev_angles(prev)[rows, None]
        return dq

    def previous(self, q_prev: ArrayLike) -> Previous:
        """The :class:`Previous` of a configuration: its four relative link orientations.

        Args:
            q_prev: joint angles (4,), rad.

        Returns:
            ``Previous(q_prev, cache)`` with ``cache`` (4, 1) complex: the conjugates of the
            unit relative link orientations, for the wrapped joint differences of eq. (33).

        Raises:
            InputError: ``q_prev`` is not a valid joint vector of the arm.
        """
        q_prev = self.arm.check_q(q_prev, "q_prev")
        pts = self.chain.points(q_prev)
        P = [_c(x) for x in pts.joints] + [_c(pts.tip)]
        v = [P[k + 1] - P[k] for k in range(4)]
        z = [v[0]] + [v[k] * np.conj(v[k - 1]) for k in (1, 2, 3)]
        return Previous(q_prev, np.array([np.conj(x) / abs(x) for x in z])[:, None])

    def terms(
        self, p: complex, pM: np.ndarray, sides: np.ndarray, prev: Previous | None
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """(Ic, Ie / lam) for complex division points ``pM`` (n,) and complex elbow sides
        ``sides`` (2, n) (macro, micro; see :meth:`sides`).

        Both sub-arm IKs (eqs. 17-18) in one pass on (2, n) arrays: for a 2R arm from ``o``
        to ``t`` with links ``a``, ``b``, ``d = t - o`` and the elbow at ``o + d (u + s h)``,
        ``u = 1/2 + (a^2 - b^2) / (2 |d|^2)``, ``h = sqrt(a^2 / |d|^2 - u^2)``, ``s = +-i``.

        Args:
            p: task point as a complex number, m.
            pM: division points (n,) complex, m.
            sides: complex elbow sides (2, n) (macro, micro), from :meth:`sides`.
            prev: the previous sample (``None``: no energy term).

        Returns:
            ``(ic, ie)``: ``Ic`` of eq. (32) (n,) (``nan`` where a joint is out of its
            limits) and ``Ie / lam`` of eq. (33) (n,) rad^2 (``None`` when ``prev`` is
            ``None``).
        """
        B = self._geometry(p, pM, sides)
        ic = self._ic(B)
        Zr = B[1:5] * B[0:4].conj()
        if self.has_limits:
            q = self.chain.signs[:, None] * _angle(Zr * self._zero_orientations())
            ic = np.where(self.within_limits(q)[1], ic, np.nan)
        if prev is None:
            return ic, None
        # wrapped joint differences: angle of (relative link orientation) / (previous one)
        Z = Zr * prev.cache
        dq = np.arctan2(Z.imag, Z.real)
        if self.has_limits:
            dq = self._limited_dq(Zr, dq, prev)
        return ic, self.kweights @ (dq * dq)

    def _geometry(self, p: complex, pM: np.ndarray, sides: np.ndarray) -> np.ndarray:
        """Rows 1, v1 (base->e), v2 (e->pM), v3 (pM->w), v4 (w->p), d (base->pM), dm (pM->p),
        x (e->p) of both sub-arm IKs (complex, (8, n))."""
        n = pM.shape[0]
        B = np.empty((8, n), dtype=complex)
        B[0] = 1.0
        D = B[5:7]
        np.subtract(pM, self.base, out=B[5])
        np.subtract(p, pM, out=B[6])
        r2 = (D * D.conj()).real
        u = 0.5 + self.cab / r2
        h = np.sqrt(np.maximum(self.aa / r2 - u * u, 0.0))
        np.multiply(D, u + sides * h, out=B[1:5:2])
        np.subtract(D, B[1:5:2], out=B[2:5:2])
        np.add(B[6], B[2], out=B[7])
        return B

    def _ic(self, B: np.ndarray) -> np.ndarray:
        """Ic of eq. (32) in closed form.

        With ``Jt = T_m Jm^-1 Jd T_delta^-1``, the eigenvalues of ``Jt Jt^T`` are those of
        ``S P^-1`` (``S = Jd W^2 Jd^T``, ``P = Jm T_m^-2 Jm^T``), the roots of
        ``det(S - lambda P) = 0``; so ``Ic = 1 / lambda_max = 2 det P / (tau + sqrt(tau^2 -
        4 det P det S))`` with ``tau = S11 P22 + S22 P11 - 2 S12 P12``.  A 2x2 ``sum_j w_j^2
        c_j c_j^T`` is held as ``(sum w^2 |c|^2, sum w^2 c^2)`` (complex ``c``), which makes
        both linear in the rows of ``B`` squared and turns determinants and ``tau`` into
        complex products.  All columns may be rotated together (here by -90 deg), which
        changes no eigenvalue.  ``Ic -> 0`` as the micro becomes singular (``det P -> 0``).
        """
        sq = self.c2 @ (B * B)  # (2, n): sum w^2 c^2 for S and P
        ab = self.c0 @ (B * B.conj()).real  # (2, n): sum w^2 |c|^2
        det = ab * ab - (sq * sq.conj()).real  # 4 det S, 4 det P
        tau = ab[0] * ab[1] - (sq[0] * sq[1].conj()).real  # 2 tau
        d_p = det[1]
        return d_p / (tau + np.sqrt(np.maximum(tau * tau - det[0] * d_p, 0.0)) + 1e-300)

    def _genome_tables(self, region: Region) -> dict:
        """Per-genome constants of ``region``'s encoding (cached per cell layout): everything
        that depends only on the cell's offset ``p_M - p`` and the branch bits, not on ``p``.

        The micro's IK (``p_M -> p``) and with it ``P`` (det, the ``|c|^2`` and ``c^2`` sums),
        the micro-only parts of ``S`` and the micro joint's ``z4`` are the same for every task
        point; only the macro's IK depends on ``p``.  Tables are indexed by genome (all
        ``2^genome_bits`` codes, legal or not).
        """
        g = region.geometry
        key = (region.bits, region.dim, region.branch_bits, g.micro_min, g.micro_max)
        hit = self._tables.get(key)
        if hit is not None:
            return hit
        nbr = region.n_branches
        rel = region.centres - region.point
        off = np.repeat(rel[:, 0] + 1j * rel[:, 1], nbr)  # (no BLAS call: it wakes threads)
        sides = self.sides(region.branches_of(np.arange(len(off))).T)  # (2, n_genomes)
        dm = -off  # pM -> p
        with np.errstate(divide="ignore", invalid="ignore"):
            r2 = (dm * dm.conj()).real
            u = 0.5 + self.cm / r2
            h = np.sqrt(np.maximum(self.am**2 / r2 - u * u, 0.0))
        v3 = dm * (u + sides[1] * h)
        v4 = dm - v3
        rows = {0: np.ones_like(off), 3: v3, 4: v4, 6: dm}  # the p-independent rows of B
        sq: list[np.ndarray] = [
            np.sum([self.c2[s, r] * x * x for r, x in rows.items()], axis=0) for s in (0, 1)
        ]
        ab: list[np.ndarray] = [
            np.sum([self.c0[s, r] * (x * x.conj()).real for r, x in rows.items()], axis=0)
            for s in (0, 1)
        ]
        t = {
            "off": off,
            "neg_branch": (-region.branches_of(np.arange(len(off)))[:, 0]).astype(float),
            "v3": v3,
            "v4": v4,
            "sq_s": sq[0],
            "ab_s": ab[0],
            "sq_p_conj": sq[1].conj(),
            "ab_p": ab[1],
            "det_p": ab[1] * ab[1] - (sq[1] * sq[1].conj()).real,  # 4 det P
        }
        self._tables[key] = t
        return t

    #: largest number of genomes (2^genome_bits) given per-genome lookup tables (~150 B each)
    TABLE_LIMIT = 1 << 18

    def _plain_fitness(
        self, region: Region, prev: Previous | None, a1: float, a2: float, lam: float
    ) -> Fitness:
        """:meth:`fitness_function` without lookup tables (for very fine grids)."""
        p = complex(region.point[0], region.point[1])
        use_e = prev is not None and a2 != 0

        def fitness(genomes: np.ndarray) -> np.ndarray:
            pts = region.division_points(genomes)
            sides = self.sides(region.branches_of(genomes).T)
            ic, ie = self.terms(p, pts[:, 0] + 1j * pts[:, 1], sides, prev if use_e else None)
            # ie is None exactly when not use_e (terms got no previous sample)
            g = -a1 * ic if ie is None else a2 * lam * ie - a1 * ic
            return np.where(np.isnan(ic), np.inf, g)

        return fitness

    def fitness_function(
        self, region: Region, prev: Previous | None, a1: float, a2: float, lam: float
    ) -> Fitness:
        """A callable genomes (n,) -> G (n,) for the GA (the hot path).

        The same closed form as :meth:`terms`, arranged for small batches (whose cost is
        numpy's per-call overhead): per-genome lookup tables (:meth:`_genome_tables`) replace
        the micro IK and the micro-only terms, the macro IK and the joint-angle chain are
        computed on 1-D arrays and one reused (6, n) buffer; about 40 numpy calls per batch.
        Regions with more than ``TABLE_LIMIT`` genomes (over 8 bits per coordinate) skip the
        tables (their memory) and use :meth:`terms` directly.

        Args:
            region: the task point's discretised division region.
            prev: the previous sample (``None`` for the first: no energy term).
            a1: weight of ``Ic`` (eq. 32).
            a2: weight of ``Ie`` (eq. 33).
            lam: energy scale of ``Ie``.

        Returns:
            A function mapping genomes (n,) int64 to ``G = a2 Ie - a1 Ic`` (n,).
        """
        if (1 << region.genome_bits) > self.TABLE_LIMIT:
            return self._plain_fitness(region, prev, a1, a2, lam)
        t = self._genome_tables(region)
        off, nbranch, v3t, v4t = t["off"], t["neg_branch"], t["v3"], t["v4"]
        sq_s, ab_s, sq_pc, ab_p, det_p = (
            t[k] for k in ("sq_s", "ab_s", "sq_p_conj", "ab_p", "det_p")
        )
        # scalars as 0-d arrays: numpy's scalar-operand path costs ~0.5 us more per call
        pb = np.array(complex(region.point[0], region.point[1]) - self.base)  # base -> p
        cM, aM2 = np.array(self.cM), np.array(self.a**2)
        has_cM = self.cM != 0
        half, quarter, zero, tiny = np.array(0.5), np.array(0.25), np.array(0.0), np.array(1e-300)
        k_sq = np.array([self.c2[0, 1], self.c2[0, 2], 0.0, 0.0, self.c2[0, 7]])
        k_ab = np.array(self.c0[0, 7])
        scale_ab = float(k_ab) != 1.0
        use_e = prev is not None and a2 != 0
        cache = prev.cache if use_e and prev is not None else None
        ka = a2 * lam * self.kweights  # fold a2 * lam into the joint weights
        neg_a1 = np.array(-float(a1))
        a1_is_1 = float(a1) == 1.0
        buffers: dict = {}
        has_lim = self.has_limits
        if has_lim:
            # q_k in [lo, hi] <=> the relative orientation Z_k (|Z_k| = the two link lengths)
            # turned back by the range's middle has a real part >= cos(half range) |Z_k|
            lim_rows = np.flatnonzero(self.limited)
            sg = self.chain.signs[lim_rows]
            mid = self.lo[lim_rows] + 0.5 * (self.span[lim_rows] - 1e-12)
            half = 0.5 * (self.span[lim_rows] - 1e-12)
            lengths = np.array([self.a, self.a * self.b, self.b * self.am, self.am * self.bm])
            lim_c = (self._zero_orientations()[lim_rows, 0] * np.exp(-1j * sg * mid))[:, None]
            lim_cos = (np.cos(half) * lengths[lim_rows] * (1 - 1e-12) - 1e-15)[:, None]
            if use_e and prev is not None:
                lim_prev = self._prev_angles(prev)[lim_rows][:, None]
                lim_lo = self.lo[lim_rows][:, None]
                lim_hi = (self.lo[lim_rows] + self.span[lim_rows])[:, None]
                lim_sg = sg[:, None]

        def fitness(genomes: np.ndarray) -> np.ndarray:
            n = genomes.shape[0]
            buf = buffers.get(n)
            if buf is None:
                # rows: 1, v1 (base->e), v2 (e->pM), v3 (pM->w), v4 (w->p), x (e->p), w (elbow
                # factor), then the four relative link orientations Z
                buf = buffers[n] = np.empty((11, n), dtype=complex)
                buf[0] = 1.0
                buf[6] = 0.5
            B, w, Z = buf[:6], buf[6], buf[7:]
            D = off[genomes] + pb  # base -> pM
            r2 = (D * D.conj()).real
            hh = aM2 / r2
            if has_cM:
                u = np.add(cM / r2, half, out=w.real)
                hh -= u * u
            else:
                hh -= quarter
            # elbow at base + D (u + s h), s = -i branch: w = u - i branch h
            np.multiply(nbranch[genomes], np.sqrt(np.maximum(hh, zero)), out=w.imag)
            v1 = np.multiply(D, w, out=B[1])
            np.subtract(D, v1, out=B[2])
            B[3] = v3t[genomes]
            B[4] = v4t[genomes]
            x = np.subtract(pb, v1, out=B[5])
            W = B[1:6]
            sq = np.dot(k_sq, W * W)
            sq += sq_s[genomes]
            ab = (x * x.conj()).real
            if scale_ab:
                ab *= k_ab
            ab += ab_s[genomes]
            dp = det_p[genomes]
            tau = ab * ab_p[genomes]
            tau -= (sq * sq_pc[genomes]).real
            disc = ab * ab
            disc -= (sq * sq.conj()).real
            disc *= dp
            np.subtract(tau * tau, disc, out=disc)
            den = np.sqrt(np.maximum(disc, zero, out=disc), out=disc)
            den += tau
            den += tiny
            if has_lim:
                np.multiply(B[1:5], B[0:4].conj(), out=Z)
                legal = np.all((Z[lim_rows] * lim_c).real >= lim_cos, axis=0)
            if not use_e:
                g = np.divide(dp, den, out=den) * neg_a1
                return np.where(legal, g, np.inf) if has_lim else g
            if not has_lim:
                np.multiply(B[1:5], B[0:4].conj(), out=Z)
            Z *= cache
            dq = np.arctan2(Z.imag, Z.real)
            if has_lim:  # limited joints: physical differences (no wrap) between in-range angles
                qc = lim_prev + lim_sg * dq[lim_rows]
                qc -= np.where(qc > lim_hi, _TWO_PI, 0.0)
                qc += np.where(qc < lim_lo, _TWO_PI, 0.0)
                dq[lim_rows] = qc - lim_prev
            e = np.dot(ka, dq * dq)
            if a1_is_1:
                g = e - np.divide(dp, den, out=den)
            else:
                g = e + np.divide(dp, den, out=den) * neg_a1
            return np.where(legal, g, np.inf) if has_lim else g

        return fitness

    def configurations(
        self, points: ArrayLike, division_points: ArrayLike, branches: ArrayLike
    ) -> np.ndarray:
        """Closed-form split IK (eqs. 17-18, :func:`mmm.kinematics.solve_two_link`) for many rows:
        task points, division points (N, 2) m, branches (N, 2) -> q (N, 4) rad.

        Args:
            points: task points (N, 2), m.
            division_points: division points (N, 2), m.
            branches: IK branches (N, 2) (macro, micro), each +1 or -1.

        Returns:
            Joint angles (N, 4), rad, wrapped into (-pi, pi] (limited joints: within their
            limits where possible).

        Raises:
            InternalError: a division point is out of reach of a sub-arm (by more than
                1e-9 m).
        """
        arm = self.arm
        macro, micro = self.macro, self.micro
        ch = self.chain
        P, PM = np.asarray(points, dtype=float), np.asarray(division_points, dtype=float)
        br = np.asarray(branches)
        q = np.zeros((len(P), arm.n_joints))
        k1, k2 = macro.joints
        seg = ch.r0[k2] - ch.r0[k1]
        q[:, k1], q[:, k2], miss_M = solve_two_link(
            macro, ch.r0[k1], np.arctan2(seg[1], seg[0]), PM, br[:, 0]
        )
        pts = ch.points(q)
        m1, m2 = micro.joints
        seg = ch.r0[m2] - ch.r0[m1]
        phi = pts.theta[:, m1] - ch.signs[m1] * q[:, m1] + np.arctan2(seg[1], seg[0])
        q[:, m1], q[:, m2], miss_m = solve_two_link(micro, pts.joints[:, m1], phi, P, br[:, 1])
        bad = np.flatnonzero((miss_M > 1e-9) | (miss_m > 1e-9))
        if bad.size:
            i = int(bad[0])
            raise InternalError(
                f"division point {PM[i].tolist()} for task point {P[i].tolist()} "
                f"is out of the sub-arms' reach by {max(miss_M[i], miss_m[i]):.3g} m"
            )
        if self.has_limits:
            q = self.within_limits(q.T)[0].T
        return q

    def commit(
        self,
        p: ArrayLike,
        point: ArrayLike,
        branch: ArrayLike,
        prev: Previous | None = None,
    ) -> Previous:
        """:meth:`previous` computed from a candidate's geometry (no IK; ``q`` left None).

        Args:
            p: task point (2,), m.
            point: the chosen division point (2,), m.
            branch: the chosen IK branches (2,) (macro, micro), each +1 or -1.
            prev: unused (the closed form needs no previous state).

        Returns:
            ``Previous(None, cache)``, ``cache`` as in :meth:`previous`.
        """
        p, point = np.asarray(p), np.asarray(point)
        pM = np.array([complex(point[0], point[1])])
        sides = self.sides(np.asarray(branch, dtype=float))[:, None]
        B = self._geometry(complex(p[0], p[1]), pM, sides)
        v = B[1:5, 0]
        z = np.array([v[0], v[1] * np.conj(v[0]), v[2] * np.conj(v[1]), v[3] * np.conj(v[2])])
        return Previous(None, (np.conj(z) / np.abs(z))[:, None])

    def evaluate_points(
        self,
        p: ArrayLike,
        points: ArrayLike,
        branches: ArrayLike,
        prev: Previous | None,
        a1: float,
        a2: float,
        lam: float,
    ) -> Evaluation:
        """Objective terms at arbitrary division points (n, 2) m and branches (n, 2).

        Args:
            p: task point (2,), m.
            points: division points (n, 2), m.
            branches: IK branches (n, 2) (macro, micro), each +1 or -1.
            prev: the previous sample (``None``: no energy term, ``Ie = 0``).
            a1: weight of ``Ic`` (eq. 32).
            a2: weight of ``Ie`` (eq. 33).
            lam: energy scale of ``Ie``.

        Returns:
            ``G = a2 Ie - a1 Ic`` (``+inf`` where a joint is out of its limits), ``Ic`` and
            ``Ie`` (lam included, rad^2; ``nan`` there), each (n,).
        """
        p = np.asarray(p)
        points = np.atleast_2d(points)
        branches = np.atleast_2d(branches)
        pM = points[:, 0] + 1j * points[:, 1]
        ic, ie = self.terms(complex(p[0], p[1]), pM, self.sides(branches.T), prev)
        ie = np.zeros_like(ic) if ie is None else lam * ie
        fit = np.where(np.isnan(ic), np.inf, a2 * ie - a1 * ic)
        return Evaluation(fit, ic, np.where(np.isnan(ic), np.nan, ie))

    #: rows per closed-form batch of :meth:`candidates`
    CHUNK = 2048

    def _zero_orientations(self) -> np.ndarray:
        """Conjugated unit relative link orientations at ``q = 0`` (4, 1) complex (cached).

        Link ``k`` (joint ``k`` -> joint ``k + 1``, the last one to the tip) turns with the
        sum of the joint angles up to ``k``, so its orientation relative to link ``k - 1``
        turns with joint ``k`` alone: ``q_k = s_k angle(z_k / z_k(0))`` (``s_k`` the axis
        sense).
        """
        z0 = getattr(self, "_z0_conj", None)
        if z0 is None:
            ch = self.chain
            pts = [_c(x) for x in ch.r0] + [_c(ch.tip0)]
            v = [pts[k + 1] - pts[k] for k in range(4)]
            z = np.array([v[0]] + [v[k] * np.conj(v[k - 1]) for k in (1, 2, 3)])
            z0 = (np.conj(z) / np.abs(z))[:, None]
            self._z0_conj = z0
        return z0

    def candidates(
        self,
        p: ArrayLike,
        points: ArrayLike,
        branches: ArrayLike,
        seed: ArrayLike | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Closed-form configurations and ``Ic`` of arbitrary candidates, one task point per
        row allowed, without raising on unreachable ones (see
        :meth:`~mmm.planner.objective.Evaluator.candidates`).

        The same closed form as :meth:`terms` (eqs. 17-18 and 32); the joint angles come
        from the relative link orientations (:meth:`_zero_orientations`), wrapped into
        (-pi, pi], equal to :meth:`configurations`.

        Args:
            p: task point(s), (2,) or (n, 2), m.
            points: division points (n, 2), m.
            branches: IK branches (n, 2) (macro, micro), each +1 or -1.
            seed: ignored (the closed form needs none).

        Returns:
            ``(q, ic, ok)``: joint angles (n, 4) rad, ``Ic`` (n,), and ``ok`` (n,): both
            sub-arms reach (eqs. 19-20, 1e-12 m slack) and the division point is not on the
            task point; ``q`` and ``ic`` are ``nan`` where not ``ok``.

        Raises:
            InputError: arrays of the wrong shape.
        """
        pts = np.asarray(points, dtype=float)
        br = np.asarray(branches, dtype=float)
        P = np.asarray(p, dtype=float)
        n = len(pts) if pts.ndim == 2 else -1
        if pts.ndim != 2 or pts.shape[1] != 2 or br.shape != (n, 2):
            raise InputError(
                f"points {pts.shape} and branches {br.shape}: expected (n, 2) and (n, 2)"
            )
        if P.shape not in ((2,), (n, 2)):
            raise InputError(f"p has shape {P.shape}; expected (2,) or ({n}, 2)")
        pc = P[..., 0] + 1j * P[..., 1]
        pm = pts[:, 0] + 1j * pts[:, 1]
        rm, rM = np.abs(pc - pm), np.abs(pm - self.base)
        ok = (
            (rm <= self.am + self.bm + 1e-12)
            & (rm >= max(abs(self.am - self.bm) - 1e-12, 1e-9))
            & (rM <= self.a + self.b + 1e-12)
            & (rM >= max(abs(self.a - self.b) - 1e-12, 1e-9))
        )
        pc = np.broadcast_to(pc, pm.shape)
        sides = self.sides(br.T)
        ic = np.empty(n)
        q = np.empty((n, 4))
        z0 = self._zero_orientations()
        with np.errstate(all="ignore"):
            # chunks below OpenBLAS's threading threshold: its threads, once woken by the
            # (2, 8) x (8, n) products of _ic, spin on and double the CPU time of what follows
            for i in range(0, n, self.CHUNK):
                sl = slice(i, i + self.CHUNK)
                # _geometry broadcasts over an array of task points as over a scalar one
                B = self._geometry(cast("complex", pc[sl]), pm[sl], sides[:, sl])
                ic[sl] = self._ic(B)
                Z = B[1:5] * B[0:4].conj()
                Z *= z0
                q[sl] = (self.chain.signs[:, None] * _angle(Z)).T
        if self.has_limits:
            qr, legal = self.within_limits(q.T)
            q, ok = qr.T.copy(), ok & legal
        ok &= np.isfinite(ic) & np.isfinite(q).all(axis=1)
        q[~ok] = np.nan
        ic = np.where(ok, ic, np.nan)
        return q, ic, ok

    def macro_configurations(
        self, points: ArrayLike, branches: ArrayLike
    ) -> tuple[np.ndarray, np.ndarray]:
        """Closed-form macro IK alone (eq. 17): the macro joint angles that put the division
        point on ``points``; they do not depend on the task point.

        Args:
            points: division points (n, 2), m.
            branches: macro branches (n,), each +1 or -1.

        Returns:
            ``(q_macro, ok)``: joints 0 and 1 (n, 2) rad, wrapped into (-pi, pi] (``nan``
            where not ``ok``), and ``ok`` (n,): within the macro's reach (1e-12 m slack), not
            on its base.
        """
        pts = np.asarray(points, dtype=float)
        d = pts[..., 0] + 1j * pts[..., 1] - self.base
        r2 = (d * d.conj()).real
        rM = np.sqrt(r2)
        ok = (rM <= self.a + self.b + 1e-12) & (rM >= max(abs(self.a - self.b) - 1e-12, 1e-9))
        with np.errstate(all="ignore"):
            u = 0.5 + self.cM / r2
            h = np.sqrt(np.maximum(self.a**2 / r2 - u * u, 0.0))
            v1 = d * (u + self.sides(branches) * h)
            z = np.stack([v1, (d - v1) * v1.conj()]) * self._zero_orientations()[:2]
            q = (self.chain.signs[:2, None] * _angle(z)).T
        if self.has_limits:
            qr, legal = self.within_limits(q.T, [0, 1])
            q, ok = qr.T.copy(), ok & legal
        ok &= np.isfinite(q).all(axis=1)
        q[~ok] = np.nan
        return q, ok

    def branch_terms(
        self, p: ArrayLike, points: ArrayLike
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...], np.ndarray]:
        """``Ic`` and the joint angles of all four branch combinations of division points of
        one task point at once (the lattice DP's batch, :mod:`.whole_path`).

        The closed form of :meth:`candidates`, arranged by what each part depends on: the
        macro's rows (its IK, ``x = p - elbow``) on the macro branch only, the micro's on the
        micro branch only, so ``S`` and ``P`` of :meth:`_ic` are computed per sub-arm branch
        and combined by broadcasting.

        Args:
            p: the task point (2,), m.
            points: division points (n, 2), m.

        Returns:
            ``(ic, (q0, q1, q2, q3), ok)``: ``Ic`` (2, 2, n) indexed by (macro, micro) branch
            bit (0: +1, 1: -1); the joint angles, rad, wrapped into (-pi, pi], of shapes
            (2, 1, n), (2, 1, n), (2, 2, n), (1, 2, n) (broadcastable to (2, 2, n)); ``ok``
            (n,): both sub-arms reach (1e-12 m slack) and the division point is not on ``p``.
            Entries where not ``ok`` are meaningless; with joint limits ``Ic`` is ``nan`` for
            the branches whose angles are out of them (limited angles within their range).
        """
        P = np.asarray(p, dtype=float)
        pts = np.asarray(points, dtype=float)
        pc = complex(P[0], P[1])
        pm = pts[:, 0] + 1j * pts[:, 1]
        d = pm - self.base
        dm = pc - pm
        r2 = (d * d.conj()).real
        rm2 = (dm * dm.conj()).real
        rM, rm = np.sqrt(r2), np.sqrt(rm2)
        ok = (
            (rm <= self.am + self.bm + 1e-12)
            & (rm >= max(abs(self.am - self.bm) - 1e-12, 1e-9))
            & (rM <= self.a + self.b + 1e-12)
            & (rM >= max(abs(self.a - self.b) - 1e-12, 1e-9))
        )
        sides = self.sides(np.array([1.0, -1.0]))
        z0 = self._zero_orientations()[:, 0]
        sg = self.chain.signs
        with np.errstate(all="ignore"):
            u = 0.5 + self.cM / r2
            h = np.sqrt(np.maximum(self.a**2 / r2 - u * u, 0.0))
            v1 = d * (u + sides[:, None, None] * h)  # (2, 1, n)
            v2 = d - v1
            um = 0.5 + self.cm / rm2
            hm = np.sqrt(np.maximum(self.am**2 / rm2 - um * um, 0.0))
            v3 = dm * (um + sides[None, :, None] * hm)  # (1, 2, n)
            v4 = dm - v3
            x = dm + v2
            rows = {0: np.ones(1), 1: v1, 2: v2, 3: v3, 4: v4, 5: d, 6: dm, 7: x}
            sq = [
                sum((self.c2[s, r] * rows[r] * rows[r] for r in rows if self.c2[s, r] != 0), 0j)
                for s in (0, 1)
            ]
            ab = [
                sum(
                    (
                        self.c0[s, r] * (rows[r] * rows[r].conj()).real
                        for r in rows
                        if self.c0[s, r]
                    ),
                    0.0,
                )
                for s in (0, 1)
            ]
            det = [a * a - (q * np.conj(q)).real for a, q in zip(ab, sq, strict=True)]
            tau = ab[0] * ab[1] - (sq[0] * np.conj(sq[1])).real
            ic = det[1] / (tau + np.sqrt(np.maximum(tau * tau - det[0] * det[1], 0.0)) + 1e-300)
            ic = np.broadcast_to(ic, (2, 2, len(pm)))
            q0 = sg[0] * _angle(v1 * z0[0])
            q1 = sg[1] * _angle(v2 * v1.conj() * z0[1])
            q2 = sg[2] * _angle(v3 * v2.conj() * z0[2])
            q3 = sg[3] * _angle(v4 * v3.conj() * z0[3])
        if self.has_limits:
            q0, l0 = self.within_limits(q0[None], [0])
            q1, l1 = self.within_limits(q1[None], [1])
            q2, l2 = self.within_limits(q2[None], [2])
            q3, l3 = self.within_limits(q3[None], [3])
            q0, q1, q2, q3 = q0[0], q1[0], q2[0], q3[0]
            legal = l0 & l1 & l2 & l3  # (2, 2, n)
            ic = np.where(legal, ic, np.nan)
            ok = ok & legal.any(axis=(0, 1))
        return ic, (q0, q1, q2, q3), ok
