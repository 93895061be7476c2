"""A design study, declared: :class:`SweepSpec` and the tasks it expands to.

A spec (a TOML file or a dict of the same shape, docs/sweep.md) names

* ``[[arms]]``: each a bundled arm's name or a URDF path (``urdf``), optional ``annotations``
  (sidecar), and ``[arms.overrides]``: annotation or inertia values, each a scalar or a list
  of values to sweep (``EI``, ``rho_A``, ``damping``, ``modes`` on every flexible link, or
  ``"EI@link1"`` on one; ``"mass@tip"`` the mass of a link, kg, its inertia scaled with it);
* ``[paths]``: ``kind = "random_circles"`` (``count``, ``seed``, ``radius``, ``samples``,
  ``duration``, ``time_law``: :func:`mmm.paths.random_circles`) or ``kind = "circles"`` with
  ``[[paths.circles]]`` entries (the arguments of :func:`mmm.paths.circle`);
* ``[planner]``: keyword arguments of :func:`mmm.plan` (``seed`` included), each a scalar or a
  list;
* ``[simulation]``: ``strategies`` (list) and fields of :class:`mmm.SimulationOptions`, each a
  scalar or a list;
* ``metrics``: the columns to keep (:data:`METRICS`; default all);
* ``[study]``: ``name``, and ``sample``: run a seeded random subset of that many tasks
  (``seed``) instead of the whole product.

The cartesian product of arms x override values x paths x planner values becomes the
*tasks* (one plan each); every task simulates each strategy x simulation-option combination
(one table row each).  Every task carries everything it needs and is deterministic.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import os
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError, MissingFileError
from ..simulation import SimulationOptions

__all__ = ["METRICS", "SweepSpec", "Task", "load_spec"]

#: every metric a row can carry (units in the names)
METRICS = (
    "tip_error_rms_m",
    "tip_error_max_m",
    "micro_correction_rms_rad",
    "micro_rate_rms_rad_s",
    "peak_deflection_m",
    "peak_slope_rad",
    "planning_time_s",
    "simulation_time_s",
    "valid",
    "compensated_modes",
)
_TOP = {"study", "arms", "paths", "planner", "simulation", "metrics"}
_PATH_KINDS = ("random_circles", "circles")
_OVERRIDE_KEYS = ("EI", "EI_z", "rho_A", "damping", "modes", "mass")


def _values(name: str, raw: Any) -> list[Any]:
    """A scalar or a non-empty list of values to sweep."""
    if isinstance(raw, list):
        if not raw:
            raise InputError(f"{name} = []: give a value or a non-empty list of values")
        return list(raw)
    if isinstance(raw, Mapping):
        raise InputError(f"{name} is a table; expected a value or a list of values")
    return [raw]


def _product(section: str, table: Mapping[str, Any]) -> list[dict[str, Any]]:
    keys = sorted(table)
    lists = [_values(f"[{section}] {k}", table[k]) for k in keys]
    return [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*lists)]


def _check_override(key: str) -> None:
    base, _, link = key.partition("@")
    if base not in _OVERRIDE_KEYS or (base == "mass" and not link):
        raise InputError(
            f"[arms.overrides] {key!r}: expected one of {list(_OVERRIDE_KEYS[:-1])} (every "
            "flexible link) or '<key>@<link>' (one link), or 'mass@<link>' (kg)"
        )


@dataclass(frozen=True)
class Task:
    """One unit of work: plan one path on one arm variant, then simulate every row's setting.

    Attributes:
        task_id: a digest of everything below (stable across runs and machines).
        index: position in the spec's task list.
        arm: ``{"urdf", "annotations", "overrides"}`` of the arm variant.
        path: the path's constructor and arguments (``{"kind": "circle", ...}``).
        planner: keyword arguments of :func:`mmm.plan`.
        runs: the simulations, each ``{"strategy", **SimulationOptions fields}``.
        metrics: the metric columns to keep.
    """

    task_id: str
    index: int
    arm: dict[str, Any]
    path: dict[str, Any]
    planner: dict[str, Any]
    runs: list[dict[str, Any]]
    metrics: tuple[str, ...]

    def parameters(self) -> dict[str, Any]:
        """The task's inputs as flat table columns (``arm``, ``override.<key>``, ``path.<key>``,
        ``plan.<key>``)."""
        out: dict[str, Any] = {"task_id": self.task_id, "task_index": self.index}
        out["arm"] = self.arm["urdf"]
        for k, v in sorted(self.arm.get("overrides", {}).items()):
            out[f"override.{k}"] = v
        for k, v in self.path.items():
            if k.startswith("_"):
                continue
            out[f"path.{k}"] = json.dumps(v) if isinstance(v, list | tuple) else v
        for k, v in sorted(self.planner.items()):
            out[f"plan.{k}"] = v
        return out


@dataclass(frozen=True)
class SweepSpec:
    """A parsed, checked study (see the module docstring for the format).

    Attributes:
        name: the study's name.
        arms: the arm entries (``urdf``, ``annotations``, ``overrides``).
        paths: the ``[paths]`` table.
        planner: the ``[planner]`` table.
        simulation: the ``[simulation]`` table (``strategies`` included).
        metrics: the metric columns.
        sample: run a seeded subset of this many tasks (``None``: all).
        seed: the subset's seed.
        source: where the spec came from.
    """

    name: str
    arms: list[dict[str, Any]]
    paths: dict[str, Any]
    planner: dict[str, Any] = field(default_factory=dict)
    simulation: dict[str, Any] = field(default_factory=dict)
    metrics: tuple[str, ...] = METRICS
    sample: int | None = None
    seed: int = 0
    source: str = "<dict>"

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "<dict>") -> SweepSpec:
        """Check and parse a spec given as a dict (the TOML file's shape).

        Raises:
            InputError: an unknown section or key, a missing entry or a bad value (the
                message names it).
        """
        if not isinstance(data, Mapping):
            raise InputError(f"{source}: a sweep spec is a table, not {type(data).__name__}")
        unknown = sorted(set(data) - _TOP)
        if unknown:
            raise InputError(f"{source}: unknown section(s) {unknown}; valid: {sorted(_TOP)}")
        study = dict(data.get("study", {}))
        arms = data.get("arms")
        if not isinstance(arms, list) or not arms:
            raise InputError(f"{source}: [[arms]] is missing; give at least one arm (urdf = ...)")
        checked = []
        for i, a in enumerate(arms):
            if not isinstance(a, Mapping) or not isinstance(a.get("urdf"), str):
                raise InputError(f"{source}: arms[{i}] needs urdf = '<bundled name or path>'")
            extra = sorted(set(a) - {"urdf", "annotations", "overrides"})
            if extra:
                raise InputError(
                    f"{source}: arms[{i}] has unknown key(s) {extra}; valid: urdf, "
                    "annotations, overrides"
                )
            ov = dict(a.get("overrides", {}))
            for k in ov:
                _check_override(k)
            checked.append(
                {"urdf": a["urdf"], "annotations": a.get("annotations"), "overrides": ov}
            )
        paths = dict(data.get("paths", {}))
        if paths.get("kind") not in _PATH_KINDS:
            raise InputError(
                f"{source}: [paths] kind = {paths.get('kind')!r}; valid: {list(_PATH_KINDS)}"
            )
        if paths["kind"] == "circles" and not paths.get("circles"):
            raise InputError(f"{source}: [paths] kind = 'circles' needs [[paths.circles]] entries")
        sim = dict(data.get("simulation", {}))
        valid_sim = {f.name for f in dataclasses.fields(SimulationOptions)} | {"strategies"}
        unknown = sorted(set(sim) - valid_sim)
        if unknown:
            hint = (
                " (in TOML, a key written after [simulation] belongs to it: put 'metrics' "
                "before the first [table])"
                if "metrics" in unknown
                else ""
            )
            raise InputError(
                f"{source}: unknown [simulation] key(s) {unknown}; valid: strategies and the "
                f"fields of mmm.SimulationOptions {sorted(valid_sim - {'strategies'})}{hint}"
            )
        strategies = _values("[simulation] strategies", sim.get("strategies", ["full"]))
        for s in strategies:
            if s not in ("none", "fixed", "tip", "full"):
                raise InputError(
                    f"{source}: [simulation] strategy {s!r}; valid: none, fixed, tip, full"
                )
        metrics = tuple(data.get("metrics", METRICS))
        bad = sorted(set(metrics) - set(METRICS))
        if bad:
            raise InputError(f"{source}: unknown metric(s) {bad}; valid: {list(METRICS)}")
        sample = study.get("sample")
        if sample is not None and (
            isinstance(sample, bool) or not isinstance(sample, int) or sample < 1
        ):
            raise InputError(f"{source}: [study] sample = {sample!r}; expected a positive integer")
        return cls(
            name=str(study.get("name", "sweep")),
            arms=checked,
            paths=paths,
            planner=dict(data.get("planner", {})),
            simulation=sim,
            metrics=metrics,
            sample=sample,
            seed=int(study.get("seed", 0)),
            source=source,
        )

    def _path_specs(self) -> list[dict[str, Any]]:
        p = self.paths
        if p["kind"] == "circles":
            return [{"kind": "circle", **dict(c)} for c in p["circles"]]
        # random circles are drawn per arm variant, at task-run time, from (seed, index)
        count = int(p.get("count", 8))
        keys = ("radius", "samples", "duration", "time_law", "margin")
        opts: dict[str, Any] = {k: p[k] for k in keys if k in p}
        return [
            {"kind": "random_circle", "family_seed": int(p.get("seed", 0)), "index": i,
             "_count": count, **opts}
            for i in range(count)
        ]  # fmt: skip

    def tasks(self) -> list[Task]:
        """The study's tasks, in a fixed order (a seeded subset if ``sample`` is set)."""
        sim = {k: v for k, v in self.simulation.items() if k != "strategies"}
        strategies = _values("[simulation] strategies", self.simulation.get("strategies", ["full"]))
        runs = [
            {"strategy": s, **combo} for combo in _product("simulation", sim) for s in strategies
        ]
        out = []
        for arm in self.arms:
            for ov in _product("arms.overrides", arm["overrides"]):
                variant = {"urdf": arm["urdf"], "annotations": arm["annotations"], "overrides": ov}
                for path in self._path_specs():
                    for planner in _product("planner", self.planner):
                        out.append((variant, path, planner))
        if self.sample is not None and self.sample < len(out):
            keep = np.sort(np.random.default_rng(self.seed).choice(len(out), self.sample, False))
            out = [out[i] for i in keep]
        tasks = []
        for i, (variant, path, planner) in enumerate(out):
            # the family's size is not part of a circle's identity: random_circles draws the
            # circles one after the other, so circle i is the same in a larger family
            ident = {k: v for k, v in path.items() if not k.startswith("_")}
            key = json.dumps([variant, ident, planner, runs], sort_keys=True, default=str)
            tid = hashlib.sha256(key.encode()).hexdigest()[:16]
            tasks.append(Task(tid, i, variant, path, planner, runs, self.metrics))
        return tasks


def load_spec(path: str | os.PathLike[str]) -> SweepSpec:
    """Read a sweep spec from a TOML file.

    Raises:
        MissingFileError: the file does not exist.
        InputError: it is not valid TOML or not a valid spec.
    """
    p = Path(path)
    if not p.is_file():
        raise MissingFileError(f"sweep spec {str(p)!r} does not exist (or is not a file)")
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise InputError(f"sweep spec {str(p)!r} is not valid TOML: {e}") from None
    return SweepSpec.from_dict(data, source=str(p))
