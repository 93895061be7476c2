"""Running one sweep task: build the arm variant, draw the path, plan, simulate every row.

:func:`run_task` is a plain function of a :class:`~mmm.sweep.spec.Task` (picklable, no
global state but per-process caches of arms and path families), so the serial runner and
the dask workers run exactly the same code.  Every failure becomes a row with its one-line
``error``; nothing is raised, nothing is dropped.
"""

from __future__ import annotations

import functools
import json
import time
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from lxml import etree

from .. import paths
from ..description import bundled_names, resolve
from ..errors import InputError, MissingFileError, MmmError
from ..kinematics import load
from ..planner import plan as make_plan
from ..simulation import SimulationOptions, simulate

if TYPE_CHECKING:
    from ..kinematics import Arm
    from .spec import Task

__all__ = ["arm_variant", "arm_xml", "failed_rows", "run_task"]

MMM_NS = "urn:mmm:1"


def _resolve(urdf: str) -> Path:
    """The URDF file of a sweep arm (:func:`mmm.description.resolve`: a path, a bundled arm or
    an example-robot-data robot); a named composition has none to edit."""
    found = resolve(urdf)
    if found.path is None or not found.path.is_file():
        raise MissingFileError(
            f"arm {urdf!r}: a sweep varies a URDF file's annotations; give a URDF path or a "
            f"bundled arm ({sorted(Path(n).stem for n in bundled_names() if n.endswith('.urdf'))})"
        )
    return found.path


def arm_xml(urdf: str, overrides: dict[str, Any]) -> str:
    """The URDF text of an arm variant: ``urdf`` (bundled name or path) with ``overrides``.

    ``EI``, ``EI_z``, ``rho_A``, ``damping``, ``modes`` set that attribute of every
    ``<mmm:flexible>`` element (``"EI@link1"``: of link1's only); ``"mass@<link>"`` sets the
    link's mass (kg) and scales its inertia tensor by the same factor.

    Raises:
        MissingFileError: no such arm.
        InputError: an override names a link without that element or a non-positive mass.
    """
    root = etree.fromstring(_resolve(urdf).read_bytes())
    for key, value in sorted(overrides.items()):
        base, _, link = key.partition("@")
        if base == "mass":
            el = root.find(f"link[@name='{link}']/inertial")
            if el is None or el.find("mass") is None:
                raise InputError(f"override {key!r}: arm {urdf!r} has no link {link!r} with mass")
            m = el.find("mass")
            old = float(m.get("value"))
            new = float(value)
            if not (new > 0 and np.isfinite(new)):
                raise InputError(f"override {key!r} = {value!r}: expected a positive mass (kg)")
            m.set("value", repr(new))
            inertia = el.find("inertia")
            if inertia is not None and old > 0:
                for a in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
                    if inertia.get(a) is not None:
                        inertia.set(a, repr(float(inertia.get(a)) * new / old))
            continue
        found = False
        for link_el in root.iter("link"):
            if link and link_el.get("name") != link:
                continue
            for flex in link_el.iter(f"{{{MMM_NS}}}flexible"):
                flex.set(base, str(value))
                found = True
        if not found:
            where = f"link {link!r}" if link else "any link"
            raise InputError(f"override {key!r}: no <mmm:flexible> on {where} of arm {urdf!r}")
    return etree.tostring(root, encoding="unicode")


@functools.lru_cache(maxsize=16)
def _arm(key: str) -> Arm:
    spec = json.loads(key)
    xml = arm_xml(spec["urdf"], spec.get("overrides", {}))
    return load(xml, annotations=spec.get("annotations"))


def arm_variant(variant: dict[str, Any]) -> Arm:
    """The :class:`~mmm.Arm` of a task's arm entry (cached per process)."""
    return _arm(json.dumps(variant, sort_keys=True))


@functools.lru_cache(maxsize=16)
def _family(arm_key: str, spec: str) -> list[paths.Path]:
    s = json.loads(spec)
    kw = {k: s[k] for k in ("samples", "duration", "time_law", "margin") if k in s}
    if "radius" in s:
        kw["radius"] = tuple(s["radius"])
    return paths.random_circles(_arm(arm_key), int(s["_count"]), int(s["family_seed"]), **kw)


def _path(variant: dict[str, Any], spec: dict[str, Any]) -> paths.Path:
    if spec["kind"] == "circle":
        kw = {k: v for k, v in spec.items() if k != "kind"}
        return paths.circle(**kw)
    family = {k: v for k, v in spec.items() if k not in ("kind", "index")}
    arm_key = json.dumps(variant, sort_keys=True)
    return _family(arm_key, json.dumps(family, sort_keys=True))[int(spec["index"])]


def _one_line(e: BaseException) -> str:
    text = " ".join(str(e).split())
    return f"{type(e).__name__}: {text}" if text else type(e).__name__


def _metrics(sim: Any, planning_time: float) -> dict[str, Any]:
    s = sim.summary()
    return {
        "tip_error_rms_m": s["tip_error_rms_m"],
        "tip_error_max_m": s["tip_error_max_m"],
        "micro_correction_rms_rad": s["micro_correction_rms_rad"],
        "micro_rate_rms_rad_s": s["micro_rate_rms_rad_s"],
        "peak_deflection_m": float(np.max(np.abs(sim.eps))) if sim.eps.size else 0.0,
        "peak_slope_rad": float(np.max(np.abs(sim.alpha))) if sim.alpha.size else 0.0,
        "planning_time_s": planning_time,
        "simulation_time_s": float(sim.wall_time),
        "valid": bool(sim.valid),
        "compensated_modes": sim.settings.get("compensated_modes"),
    }


def failed_rows(task: Task, message: str) -> list[dict[str, Any]]:
    """The rows of a task that could not run at all (e.g. its worker died)."""
    base = task.parameters()
    nothing = dict.fromkeys(task.metrics)
    return [
        {**base, "run_index": j, **_run_columns(run), **nothing, "error": message}
        for j, run in enumerate(task.runs)
    ]


def run_task(task: Task) -> list[dict[str, Any]]:
    """Run one task; returns one row per simulation run (inputs, metrics, ``error``).

    A failure while building the arm, drawing the path or planning fills every row of the
    task with that error; a failed simulation fills its own row.  Metrics of failed rows are
    ``None``.  The simulations run with ``validity="warn"`` unless the spec sets it, so an
    invalid result is a row with ``valid = False``, not an error.
    """
    base = task.parameters()
    rows = []
    nothing = dict.fromkeys(task.metrics)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            arm = arm_variant(task.arm)
            path = _path(task.arm, task.path)
            t0 = time.perf_counter()
            plan = make_plan(arm, path, **task.planner)
            planning_time = time.perf_counter() - t0
    except Exception as e:  # recorded, never lost: the table says what went wrong
        return [
            {**base, "run_index": j, **_run_columns(run), **nothing, "error": _one_line(e)}
            for j, run in enumerate(task.runs)
        ]
    for j, run in enumerate(task.runs):
        opts = {k: v for k, v in run.items() if k != "strategy"}
        opts.setdefault("validity", "warn")
        row = {**base, "run_index": j, **_run_columns(run)}
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                options = SimulationOptions(**opts)
                sim = simulate(arm, plan, strategy=run["strategy"], options=options)
            m = _metrics(sim, planning_time)
            row.update({k: m[k] for k in task.metrics})
            row["error"] = ""
        except (MmmError, TypeError, ValueError, ArithmeticError, RuntimeError) as e:
            row.update(nothing)
            row["error"] = _one_line(e)
        rows.append(row)
    return rows


def _run_columns(run: dict[str, Any]) -> dict[str, Any]:
    out = {"strategy": run["strategy"]}
    for k, v in sorted(run.items()):
        if k != "strategy":
            out[f"sim.{k}"] = json.dumps(v) if isinstance(v, list | tuple | dict) else v
    return out
