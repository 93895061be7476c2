"""The division region of a task point, discretised, and its 0-1 encoding (paper section 2.2).

For a task point ``p`` the division point ``p_M`` must lie where both sub-arms reach (eqs. 19-20):
``micro_min <= |p_M - p| <= micro_max`` (a disc, or the annulus / spherical shell the micro's
inner radius leaves) and ``macro_min <= |p_M - base| <= macro_max`` (the macro's annulus/shell).
The bounding square (cube) ``p + [-micro_max, micro_max]^d`` is cut into ``2^bits`` cells per
coordinate; a cell is *legal* when its centre satisfies both conditions.

Genome (an integer, read as a bit string, most significant first): the coordinates' cell
indices in reflected Gray code, ``bits`` each (neighbouring cells differ in one bit, so a
single mutation can always make a small move), then one IK branch bit per non-redundant
sub-arm (macro, then micro; bit value 0 -> branch +1, 1 -> -1).  Arrays of a :class:`Region`
indexed by "cell code" use that Gray-coded cell number.  Legality is kept by *repair*: any
code is mapped to the nearest legal cell (Euclidean distance between cell indices, precomputed
once per region with a distance transform), so initialisation, crossover and mutation never leave an illegal
individual in the population; legal codes are left unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
from scipy import ndimage

from ..errors import InputError, UnreachableError
from ..kinematics import ReachGeometry

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from ..kinematics import Arm

__all__ = ["Region", "division_region"]

_TOL = 1e-12


@dataclass(frozen=True)
class Region:
    """A task point's discretised division region.

    point: task point (m); bits: per coordinate; centres: (2^(bits*d), d) cell centres (m);
    legal: (n_cells,) bool; legal_cells: the legal cell codes; repair_table: nearest legal cell
    per cell code; branch_bits: (macro, micro) bits per sub-arm; geometry: the reach radii.

    Attributes:
        point: the task point (d,), m.
        bits: cells per coordinate are ``2^bits``.
        centres: cell centres (2^(bits*d), d), m, indexed by cell code.
        legal: (n_cells,) bool, by cell code: the centre satisfies eqs. 19-20.
        legal_cells: the legal cell codes (n_legal,).
        repair_table: nearest legal cell code per cell code (n_cells,).
        branch_bits: (macro, micro) branch bits (1 for a non-redundant sub-arm, else 0;
            branches as in docs/design.md, "Joints and task space").
        geometry: the macro base and reach radii.
        shared_genome_table: :attr:`genome_repair_table` shared between regions of the same
            cell layout (``None``: built on first use).
        task_point: the evaluator's task point where it is more than :attr:`point` (a pose
            task: position then the row-major rotation matrix, (12,),
            :mod:`mmm.planner.pose_evaluator`); ``None``: :attr:`point` itself.
    """

    point: np.ndarray
    bits: int
    centres: np.ndarray
    legal: np.ndarray
    legal_cells: np.ndarray
    repair_table: np.ndarray
    branch_bits: tuple[int, int]
    geometry: ReachGeometry
    shared_genome_table: np.ndarray | None = None
    task_point: np.ndarray | None = None

    @property
    def objective_point(self) -> np.ndarray:
        """The task point the evaluator takes: :attr:`task_point` when set, else
        :attr:`point` (the geometry is always :attr:`point`'s)."""
        return self.point if self.task_point is None else self.task_point

    @property
    def dim(self) -> int:
        """Task dimension ``d`` (2 planar, 3 spatial)."""
        return len(self.point)

    @property
    def n_branch_bits(self) -> int:
        """Number of IK branch bits at the end of a genome (0 to 2)."""
        return sum(self.branch_bits)

    @property
    def genome_bits(self) -> int:
        """Length of the 0-1 string: ``bits * dim`` coordinate bits plus the branch bits."""
        return self.bits * self.dim + self.n_branch_bits

    @property
    def cell_size(self) -> float:
        """Edge of a cell, m."""
        return 2.0 * self.geometry.micro_max / 2**self.bits

    @property
    def n_branches(self) -> int:
        """Number of IK branch combinations, ``2^n_branch_bits``."""
        return 2**self.n_branch_bits

    def cell_of(self, genomes: ArrayLike) -> np.ndarray:
        """Cell codes (Gray-coded coordinates) of genomes.

        Args:
            genomes: genomes (any shape), int.

        Returns:
            Their cell codes (same shape).
        """
        return np.asarray(genomes) >> self.n_branch_bits

    def cell_indices(self, codes: ArrayLike) -> np.ndarray:
        """Integer grid coordinates (n, dim) of cell codes (Gray decoded).

        Args:
            codes: cell codes (n,).

        Returns:
            Grid coordinates (n, dim), each in ``[0, 2^bits)``.
        """
        n = 2**self.bits
        cells = _gray_tables(self.bits, self.dim)[1][np.asarray(codes)]
        return np.array(np.unravel_index(cells, (n,) * self.dim)).T

    def branches_of(self, genomes: ArrayLike) -> np.ndarray:
        """IK branches (n, 2) of ``genomes``: (macro, micro), each +1 or -1.

        Args:
            genomes: genomes (n,) (any shape ``s``), int.

        Returns:
            Branches (n, 2) (shape ``s + (2,)``), int; +1 for a sub-arm without a branch bit.
        """
        g = np.asarray(genomes)
        low = g & (self.n_branches - 1)
        out = np.ones((*g.shape, 2), dtype=int)
        bm, bu = self.branch_bits
        if bu:
            out[..., 1] = 1 - 2 * (low & 1)
        if bm:
            out[..., 0] = 1 - 2 * ((low >> bu) & 1)
        return out

    def branch_code(self, branches: ArrayLike) -> np.ndarray:
        """Inverse of :meth:`branches_of`: low genome bits of branches (n, 2).

        Args:
            branches: IK branches (n, 2) (macro, micro), each +1 or -1.

        Returns:
            Branch codes (n,) int64, in ``[0, n_branches)``.
        """
        b = np.asarray(branches)
        bm, bu = self.branch_bits
        code = np.zeros(b.shape[:-1], dtype=np.int64)
        if bu:
            code |= (b[..., 1] < 0).astype(np.int64)
        if bm:
            code |= (b[..., 0] < 0).astype(np.int64) << bu
        return code

    def division_points(self, genomes: ArrayLike) -> np.ndarray:
        """Division points (n, d) of ``genomes`` (cell centres, m).

        Args:
            genomes: genomes (n,), int.

        Returns:
            Their cells' centres (n, d), m.
        """
        return self.centres[self.cell_of(genomes)]

    def genome(self, cells: ArrayLike, branch_code: int | np.ndarray = 0) -> np.ndarray:
        """Genomes of cell codes and branch codes (the inverse of :meth:`cell_of` and the
        low bits).

        Args:
            cells: cell codes (n,), int.
            branch_code: branch codes (n,) or one for all (:meth:`branch_code`).

        Returns:
            Genomes (n,) int64.
        """
        return (np.asarray(cells, dtype=np.int64) << self.n_branch_bits) | branch_code

    def is_legal(self, genomes: ArrayLike) -> np.ndarray:
        """Whether genomes are in range and their cells legal.

        Args:
            genomes: genomes (n,), int.

        Returns:
            (n,) bool.
        """
        g = np.asarray(genomes)
        inside = (g >= 0) & (g < (len(self.legal) << self.n_branch_bits))
        return inside & self.legal[np.where(inside, g >> self.n_branch_bits, 0)]

    @cached_property
    def genome_repair_table(self) -> np.ndarray:
        """:meth:`repair` as one lookup table over all ``2^genome_bits`` genomes (cached; shared
        between regions with the same cell layout when ``shared_genome_table`` is given)."""
        if self.shared_genome_table is not None:
            return self.shared_genome_table
        nb = self.n_branch_bits
        low = np.arange(1 << nb, dtype=np.int64)
        return ((self.repair_table << nb)[:, None] | low).ravel()

    def repair(self, genomes: ArrayLike) -> np.ndarray:
        """Map every genome onto the nearest legal cell, keeping its branch bits (identity on
        legal genomes).

        Args:
            genomes: genomes (any shape), in ``[0, 2^genome_bits)``.

        Returns:
            Legal genomes (same shape), int64.
        """
        g = np.asarray(genomes, dtype=np.int64)
        nb = self.n_branch_bits
        return (self.repair_table[g >> nb] << nb) | (g & ((1 << nb) - 1))

    def nearest_cell(self, points: ArrayLike) -> np.ndarray:
        """Legal cell codes nearest to division points (n, d) m (quantise, then repair).

        Args:
            points: division points (n, d) or (d,), m.

        Returns:
            Legal cell codes (n,).
        """
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        n = 2**self.bits
        idx = np.floor((pts - self.point + self.geometry.micro_max) / self.cell_size).astype(int)
        idx = np.clip(idx, 0, n - 1)
        cell = np.ravel_multi_index(tuple(idx.T), (n,) * self.dim)
        return self.repair_table[_gray_tables(self.bits, self.dim)[0][cell]]

    def random_genomes(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` legal genomes, cells uniform over the legal cells, branches uniform.

        Args:
            n: number of genomes.
            rng: the random generator.

        Returns:
            Genomes (n,) int64.
        """
        cells = self.legal_cells[rng.integers(0, len(self.legal_cells), n)]
        return self.genome(cells, rng.integers(0, self.n_branches, n))

    def all_genomes(self) -> np.ndarray:
        """Every legal genome (all legal cells times all branch codes).

        Returns:
            Genomes (n_legal * n_branches,) int64, cell-major.
        """
        cells = np.repeat(self.legal_cells, self.n_branches)
        codes = np.tile(np.arange(self.n_branches), len(self.legal_cells))
        return self.genome(cells, codes)

    def violation(self, points: ArrayLike) -> np.ndarray:
        """Distance (m) by which division points (n, d) violate eqs. 19-20 (0 when legal).

        Args:
            points: division points (n, d), m.

        Returns:
            Violations (n,), m, >= 0: the sum of the distances outside the micro's and the
            macro's reach.
        """
        g = self.geometry
        pts = np.asarray(points, dtype=float)
        rm = np.linalg.norm(pts - self.point, axis=-1)
        rM = np.linalg.norm(pts - g.base, axis=-1)
        return (
            np.maximum(rm - g.micro_max, 0)
            + np.maximum(g.micro_min - rm, 0)
            + np.maximum(rM - g.macro_max, 0)
            + np.maximum(g.macro_min - rM, 0)
        )


_DISC_CACHE: dict = {}
_GRAY_CACHE: dict = {}
_GENOME_TABLE_CACHE: dict = {}


def _gray_tables(bits: int, dim: int) -> tuple[np.ndarray, np.ndarray]:
    """(encode, decode): natural C-order cell index -> Gray cell code, and back."""
    key = (bits, dim)
    hit = _GRAY_CACHE.get(key)
    if hit is None:
        n = 2**bits
        idx = np.indices((n,) * dim).reshape(dim, -1)  # natural order coordinates
        gray = idx ^ (idx >> 1)
        code = np.zeros(idx.shape[1], dtype=np.int64)
        for k in range(dim):
            code = (code << bits) | gray[k]
        decode = np.empty_like(code)
        decode[code] = np.arange(len(code))
        hit = (code, decode)
        _GRAY_CACHE[key] = hit
    return hit


def _offsets(
    g: ReachGeometry, bits: int, dim: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Cell-centre offsets from the task point and the micro-reach mask (cached)."""
    key = (g.micro_min, g.micro_max, bits, dim)
    hit = _DISC_CACHE.get(key)
    if hit is None:
        n = 2**bits
        c = g.micro_max * (-1.0 + (2.0 * np.arange(n) + 1.0) / n)
        grids = np.meshgrid(*([c] * dim), indexing="ij")
        off = np.stack([x.ravel() for x in grids], axis=-1)
        off = off[_gray_tables(bits, dim)[1]]  # code order
        r = np.linalg.norm(off, axis=-1)
        # cells at the task point itself are excluded (a 2R micro would be singular there)
        mask = (r <= g.micro_max + _TOL) & (r >= max(g.micro_min - _TOL, 1e-9))
        hit = (off, mask, None)
        _DISC_CACHE[key] = hit
    return hit


def _repair_table(mask: np.ndarray, bits: int, dim: int) -> np.ndarray:
    """Nearest legal cell code for every cell code (``mask`` in code order)."""
    encode, decode = _gray_tables(bits, dim)
    shape = (2**bits,) * dim
    natural = mask[encode].reshape(shape)
    idx = ndimage.distance_transform_edt(~natural, return_distances=False, return_indices=True)
    nearest = np.ravel_multi_index(tuple(idx), shape).ravel()
    return encode[nearest[decode]].astype(np.int64)


def division_region(arm: Arm, p: ArrayLike, bits: int = 7) -> Region:
    """The discretised division region of task point ``p`` (m) with ``bits`` per coordinate.

    Raises :class:`UnreachableError` when no cell centre is legal (``p`` out of reach, or the
    region thinner than a cell: use more bits).

    Args:
        arm: the arm.
        p: task point (task_dim,), m; for a pose-task arm also a pose task point (12,)
            (position, then the row-major rotation matrix): the region is its position's,
            the whole point kept as :attr:`Region.task_point`.
        bits: cells per coordinate are ``2^bits``, an integer in [1, 12].

    Returns:
        The :class:`Region` of ``p``.

    Raises:
        InputError: ``bits`` is not an integer in [1, 12], or ``p`` is not a task point.
        UnreachableError: no cell centre is legal.
    """
    if isinstance(bits, bool) or int(bits) != bits or not 1 <= bits <= 12:
        raise InputError(f"bits = {bits!r}; expected an integer in [1, 12] per coordinate")
    bits = int(bits)
    task_point = None
    if getattr(arm, "task", "position") == "pose" and np.shape(p) == (12,):
        task_point = np.asarray(p, dtype=float)
        p = task_point[:3]
    p = arm.check_point(p, "task point")
    g = arm.reach_geometry
    dim = arm.task_dim
    off, disc_mask, _ = _offsets(g, bits, dim)
    centres = p + off
    dp = float(np.linalg.norm(p - g.base))
    macro_inactive = dp + g.micro_max <= g.macro_max and dp - g.micro_max >= max(g.macro_min, 1e-9)
    genome_table = None
    if macro_inactive:
        mask = disc_mask
        key = (g.micro_min, g.micro_max, bits, dim)
        off_, m_, table = _DISC_CACHE[key]
        if table is None:
            table = _repair_table(mask, bits, dim)
            _DISC_CACHE[key] = (off_, m_, table)
        # the genome-level repair table is shared too (per branch-bit count)
        gkey = (*key, sum(g.branch_bits))
        genome_table = _GENOME_TABLE_CACHE.get(gkey)
        if genome_table is None:
            nb = sum(g.branch_bits)
            low = np.arange(1 << nb, dtype=np.int64)
            genome_table = ((table << nb)[:, None] | low).ravel()
            _GENOME_TABLE_CACHE[gkey] = genome_table
    else:
        rM = np.linalg.norm(centres - g.base, axis=-1)
        mask = disc_mask & (rM <= g.macro_max + _TOL) & (rM >= max(g.macro_min - _TOL, 1e-9))
        if not mask.any():
            raise UnreachableError(
                f"task point {p.tolist()} has no legal division cell at {bits} bits per "
                f"coordinate: distance {dp:.6g} m from the macro base, macro reach "
                f"[{g.macro_min:.6g}, {g.macro_max:.6g}] m, micro reach [{g.micro_min:.6g}, "
                f"{g.micro_max:.6g}] m (eqs. 19-20)",
                point=p,
                missing=max(0.0, dp - g.macro_max - g.micro_max),
            )
        table = _repair_table(mask, bits, dim)
    region = Region(
        point=p,
        bits=bits,
        centres=centres,
        legal=mask,
        legal_cells=np.flatnonzero(mask),
        repair_table=table,
        branch_bits=g.branch_bits,
        geometry=g,
        shared_genome_table=genome_table,
        task_point=task_point,
    )
    return region
