"""The paper's genetic algorithm over a division region's 0-1 genomes (section 2.2).

Dimension-generic: a genome is an integer whose bits are the cell coordinates and the IK
branch bits of a :class:`~mmm.planner.region.Region`; the fitness is any callable mapping a
batch of genomes to ``G`` (minimised).  One generation: binary tournament selection, uniform
crossover (probability ``crossover``), independent bit-flip mutation (probability ``mutation``
per bit, default 1/8), repair onto the nearest legal cell, one batched
fitness call for all children, and elitism (the ``elite`` best parents survive unchanged).
By default the population is split into islands, one per IK branch combination: the branch
landscapes have separate optima of similar value, and a single population tends to settle in
one of them (measured: median gap to the grid optimum 2e-3, 7 of 30 points above 1 %, for
``a1 = 1, a2 = 0``; with islands none above 1 %).  All random
numbers of a run are drawn up front from the given :class:`numpy.random.Generator`, so a seed
fixes the result.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError

if TYPE_CHECKING:
    from .objective import Fitness
    from .region import Region

__all__ = ["GAOptions", "GAResult", "default_mutation", "run_ga"]


@dataclass(frozen=True)
class GAOptions:
    """GA settings.  ``population`` individuals, ``generations`` generations (the paper: 100),
    ``elite`` survivors per generation, ``crossover`` probability of crossing a pair,
    ``mutation`` bit-flip probability (``None``: :func:`default_mutation`),
    ``tournament`` size, ``warm_fraction`` of the initial population seeded from a warm start
    (the previous sample's best and its mutants) when one is given; ``islands``: one
    sub-population per IK branch combination (see :func:`run_ga`).

    Raises:
        InputError: a setting is out of its range (on construction).
    """

    population: int = 48
    generations: int = 100
    elite: int = 1
    crossover: float = 0.9
    mutation: float | None = 0.125
    tournament: int = 2
    warm_fraction: float = 0.25
    islands: bool = True

    def __post_init__(self) -> None:
        """Check every setting (raises :class:`~mmm.errors.InputError` on the first bad one)."""
        checks = [
            ("population", self.population >= 4, "an integer >= 4"),
            ("generations", self.generations >= 1, "an integer >= 1"),
            ("elite", 0 <= self.elite < self.population, "an integer in [0, population)"),
            ("crossover", 0.0 <= self.crossover <= 1.0, "a probability in [0, 1]"),
            ("tournament", self.tournament >= 1, "an integer >= 1"),
            ("warm_fraction", 0.0 <= self.warm_fraction <= 1.0, "a fraction in [0, 1]"),
        ]
        if self.mutation is not None:
            checks.append(("mutation", 0.0 <= self.mutation <= 1.0, "a probability in [0, 1]"))
        for name, ok, valid in checks:
            if not ok:
                raise InputError(f"GA option {name} = {getattr(self, name)!r}; expected {valid}")


@dataclass(frozen=True)
class GAResult:
    """Best genome and its fitness; ``best_history`` / ``mean_history`` (generations,): best
    and mean fitness of the population after each generation; ``evaluations``: fitness
    evaluations made (initial population included); ``population``: the final one."""

    genome: int
    fitness: float
    best_history: np.ndarray
    mean_history: np.ndarray
    evaluations: int
    population: np.ndarray


def _bit_masks(
    rng: np.random.Generator, shape: tuple[int, ...], n_bits: int, p: float
) -> np.ndarray:
    """Integers whose low ``n_bits`` bits are set independently with probability ``p``.

    For ``p = 2^-j`` this is the AND of ``j`` uniform random integers (cheap); otherwise one
    uniform draw per bit.
    """
    j = -np.log2(p) if p > 0 else np.inf
    top = np.int64(1) << n_bits
    if p == 0:
        return np.zeros(shape, dtype=np.int64)
    if abs(j - round(j)) < 1e-12 and round(j) >= 0:
        out = np.full(shape, top - 1, dtype=np.int64)
        for _ in range(round(j)):
            out &= rng.integers(0, top, size=shape, dtype=np.int64)
        return out
    bits = rng.random((*shape, n_bits)) < p
    return bits.astype(np.int64) @ (np.int64(1) << np.arange(n_bits, dtype=np.int64))


def default_mutation(n_bits: int) -> float:
    """Default bit-flip probability: ``2^-ceil(log2 n_bits)`` (at most one flip per genome on
    average; a power of two, so masks are cheap to draw).

    Args:
        n_bits: genome length, bits.

    Returns:
        The probability, in (0, 1].
    """
    return 2.0 ** -int(np.ceil(np.log2(max(n_bits, 1))))


def run_ga(
    fitness: Fitness,
    region: Region,
    options: GAOptions,
    rng: np.random.Generator,
    warm: int | None = None,
) -> GAResult:
    """Minimise ``fitness`` over ``region``'s legal genomes.

    With ``options.islands`` (default) the population is split into one island per IK branch
    combination (niches: the branch bits are fixed per island, crossover and mutation act on
    the cell bits), so that every branch keeps being explored; without, one panmictic
    population evolves all bits.  Either way all children of a generation are evaluated in one
    ``fitness`` call.  ``warm``: optional legal genome whose cell seeds ``warm_fraction`` of
    every island (itself plus mutants, repaired).

    Args:
        fitness: genomes (n,) int64 -> objective ``G`` (n,), minimised.
        region: the division region (its genome layout, legality and repair).
        options: GA settings.
        rng: the random generator; every draw of the run is made from it up front.
        warm: optional legal genome to seed every island from.

    Returns:
        The best genome, its fitness and the run's history.

    Raises:
        InputError: the population is too small for its islands (fewer than ``elite + 1``
            individuals per island).
    """
    G, e = options.generations, options.elite
    L = region.genome_bits
    nb = region.n_branch_bits
    pm = options.mutation if options.mutation is not None else default_mutation(L)
    I = region.n_branches if options.islands else 1
    m = options.population // I  # individuals per island
    if m < 2 or e >= m:
        raise InputError(
            f"population {options.population} gives {m} individuals on each of {I} islands; "
            f"need at least {e + 1} (elite + 1): raise population or set islands=False"
        )
    n, k = I * m, m - e  # population, children per island and generation
    ri = np.arange(I)[:, None]
    pop: np.ndarray = region.random_genomes(n, rng).reshape(I, m)
    cell_bits = ~np.int64((1 << nb) - 1) if I > 1 else ~np.int64(0)
    if I > 1:
        pop = (pop & cell_bits) | ri  # island i holds branch code i
    if warm is not None:
        w = max(1, round(options.warm_fraction * m))
        seeds = np.full((I, w), int(warm), dtype=np.int64)
        seeds[:, 1:] ^= _bit_masks(rng, (I, w - 1), L, pm)
        if I > 1:
            seeds = (seeds & cell_bits) | ri
        pop[:, :w] = region.repair(seeds)
    # all random numbers up front: tournaments (as flat indices into the population),
    # crossover masks, mutation masks
    t = options.tournament
    contenders = rng.integers(0, m, size=(G, t, I, 2 * k)) + ri * m
    # first parents of every island, then second parents: (G, t, 2 * I * k)
    contenders = contenders.reshape(G, t, I, 2, k).transpose(0, 1, 3, 2, 4).reshape(G, t, -1)
    cross = _bit_masks(rng, (G, I, k), L, 0.5) & cell_bits
    cross[rng.random((G, I, k)) >= options.crossover] = 0
    flips = _bit_masks(rng, (G, I, k), L, pm) & cell_bits
    pop = pop.ravel()
    fit = fitness(pop)
    history = np.empty((G, n))
    repair = region.genome_repair_table
    offsets = np.arange(I) * m
    pops = np.empty((G, I, m), dtype=np.int64)  # population after each generation
    fits = history.reshape(G, I, m)
    children = pops[:, :, e:]
    child_fits = fits[:, :, e:]
    elite_pops = pops[:, :, 0]
    elite_fits = fits[:, :, 0]
    shape2 = (2, I, k)
    if t == 2:  # winners start as the first contenders (a copy: overwritten in place)
        first, second = contenders[:, 0].copy(), contenders[:, 1].copy()
    for g in range(G):
        if t == 2:
            w, c1 = first[g], second[g]
            np.copyto(w, c1, where=fit[c1] < fit[w])
        else:
            c = contenders[g]
            fc = fit[c]
            w, f0 = c[0], fc[0]
            for j in range(1, t):
                better = fc[j] < f0
                w, f0 = np.where(better, c[j], w), np.where(better, fc[j], f0)
        par = pop[w].reshape(shape2)
        pa, pb = par[0], par[1]
        pb ^= pa
        pb &= cross[g]
        pb ^= flips[g]
        pb ^= pa
        child = repair[pb]
        children[g] = child
        child_fits[g] = fitness(child.ravel()).reshape(I, k)
        if e == 1:
            best = fit.reshape(I, m).argmin(axis=1)
            best += offsets
            elite_pops[g] = pop[best]
            elite_fits[g] = fit[best]
        elif e:
            best = (np.argsort(fit.reshape(I, m), axis=1)[:, :e] + offsets[:, None]).ravel()
            pops[g, :, :e], fits[g, :, :e] = pop[best].reshape(I, e), fit[best].reshape(I, e)
        pop, fit = pops[g].ravel(), history[g]
    best_h = history.min(axis=1)
    mean_h = history.mean(axis=1)
    i = int(np.argmin(fit))
    return GAResult(
        genome=int(pop[i]),
        fitness=float(fit[i]),
        best_history=best_h,
        mean_history=mean_h,
        evaluations=n + G * I * k,
        population=pop,
    )
