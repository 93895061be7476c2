"""The paper's genetic algorithm over a division region's 0-1 genomes (section 2.2).

Dimension-generic: a genome is an integer whose bits are the cell coordinates and the IK
branch bits of a :class:`~mmm.planner.region.Region`; the fitness is any callable mapping a
batch of genomes to ``G`` (minimised).  One generation: binary tournament selection, uniform
crossover (probability ``crossover``), independent bit-flip mutation (probability ``mutation``
per bit, default about ``1 / genome_bits``), repair onto the nearest legal cell, one batched fitness
call for all children, and elitism (the ``elite`` best parents survive unchanged).  All random
numbers of a run are drawn up front from the given :class:`numpy.random.Generator`, so a seed
fixes the result.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..arm import InputError

__all__ = ["GAOptions", "GAResult", "default_mutation", "run_ga"]


@dataclass(frozen=True)
class GAOptions:
    """GA settings.  ``population`` individuals, ``generations`` generations (the paper: 100),
    ``elite`` survivors per generation, ``crossover`` probability of crossing a pair,
    ``mutation`` bit-flip probability (``None``: :func:`default_mutation`),
    ``tournament`` size, ``warm_fraction`` of the initial population seeded from a warm start
    (the previous sample's best and its mutants) when one is given."""

    population: int = 32
    generations: int = 100
    elite: int = 1
    crossover: float = 0.9
    mutation: float | None = None
    tournament: int = 2
    warm_fraction: float = 0.25

    def __post_init__(self):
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


def _bit_masks(rng, shape, n_bits: int, p: float) -> np.ndarray:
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
    average; a power of two, so masks are cheap to draw)."""
    return 2.0 ** -int(np.ceil(np.log2(max(n_bits, 1))))


def run_ga(fitness, region, options: GAOptions, rng: np.random.Generator, warm=None) -> GAResult:
    """Minimise ``fitness`` over ``region``'s legal genomes.

    ``warm``: optional legal genome to seed ``warm_fraction`` of the initial population (itself
    plus mutants of it, repaired).
    """
    n, G, e = options.population, options.generations, options.elite
    L = region.genome_bits
    pm = options.mutation if options.mutation is not None else default_mutation(L)
    k = n - e  # children per generation
    pop = region.random_genomes(n, rng)
    if warm is not None:
        m = max(1, round(options.warm_fraction * n))
        seeds = np.full(m, int(warm), dtype=np.int64)
        seeds[1:] ^= _bit_masks(rng, (m - 1,), L, pm)
        pop[:m] = region.repair(seeds)
    # all random numbers up front: tournaments, crossover masks, mutation masks
    t = options.tournament
    contenders = rng.integers(0, n, size=(G, t, 2 * k))
    cross = _bit_masks(rng, (G, k), L, 0.5)
    cross[rng.random((G, k)) >= options.crossover] = 0
    flips = _bit_masks(rng, (G, k), L, pm)
    fit = fitness(pop)
    history = np.empty((G, n))
    repair = region.genome_repair_table
    for g in range(G):
        c = contenders[g]
        fc = fit[c]
        if t == 2:
            w = np.where(fc[1] < fc[0], c[1], c[0])
        else:
            w, fw = c[0], fc[0]
            for j in range(1, t):
                better = fc[j] < fw
                w, fw = np.where(better, c[j], w), np.where(better, fc[j], fw)
        parents = pop[w]
        pa = parents[:k]
        child = repair[pa ^ ((pa ^ parents[k:]) & cross[g]) ^ flips[g]]
        f_child = fitness(child)
        new_pop = np.empty(n, dtype=np.int64)
        new_fit = history[g]
        if e == 1:
            i = fit.argmin()
            new_pop[0], new_fit[0] = pop[i], fit[i]
        elif e:
            order = np.argpartition(fit, e - 1)[:e]
            new_pop[:e], new_fit[:e] = pop[order], fit[order]
        new_pop[e:], new_fit[e:] = child, f_child
        pop, fit = new_pop, new_fit
    best_h = history.min(axis=1)
    mean_h = history.mean(axis=1)
    i = int(np.argmin(fit))
    return GAResult(
        genome=int(pop[i]),
        fitness=float(fit[i]),
        best_history=best_h,
        mean_history=mean_h,
        evaluations=n + G * k,
        population=pop,
    )
