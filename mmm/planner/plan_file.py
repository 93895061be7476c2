"""Plan files (format ``mmm-plan``, version 2): ``.json``, ``.npz`` and ``.csv`` + sidecar.

The schema is documented in docs/files.md.  Every file holds the same metadata (format and
version, mmm's version, the arm's fingerprint, joint names, sample count, task dimension,
units, the planner's strategy and settings, the path's kind and parameters) and a SHA-256
checksum of its arrays; :func:`read_plan` refuses a file whose metadata and arrays disagree
(truncated, reordered or edited), naming the file and what is wrong.  Writes are atomic
(:mod:`mmm.files`) and deterministic: the same plan gives the same bytes (timings are not
written unless asked for).
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import zipfile
from pathlib import Path as FsPath
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import MissingFileError, PlanFileError
from ..files import array_checksum, atomic_save, atomic_write_text, write_npz

if TYPE_CHECKING:
    from os import PathLike

    from .result import Plan

__all__ = [
    "ARRAYS",
    "FORMAT",
    "FORMATS",
    "FORMAT_VERSION",
    "csv_columns",
    "read_plan",
    "sidecar_of",
    "write_plan",
]

FORMAT = "mmm-plan"
FORMAT_VERSION = 2
FORMATS = (".json", ".npz", ".csv")
ARRAYS = (
    "t",
    "points",
    "q",
    "qd",
    "division_points",
    "branches",
    "compensability",
    "energy",
    "fitness_history",
    "mean_fitness_history",
)
UNITS = {
    "t": "s",
    "points": "m",
    "q": "rad (m for prismatic joints)",
    "qd": "rad/s (m/s for prismatic joints)",
    "division_points": "m",
    "branches": "+1 or -1 (IK elbow branch: macro, micro)",
    "compensability": "1 (Ic of eq. 32, normalised)",
    "energy": "rad^2 (Ie of eq. 33, weighted by lam and the joint weights)",
    "fitness_history": "1 (objective G per generation)",
    "mean_fitness_history": "1 (objective G per generation)",
}
#: the optional array of a pose path (meta ``"has_orientations": true``)
ORIENTATIONS = "orientations"
UNITS_ORIENTATIONS = "1 (rotation matrices world from tip frame, (N, 3, 3); CSV: R_ij row-major)"
_AXES = "xyz"
_R_COLUMNS = [f"R_{i}{j}" for i in range(3) for j in range(3)]


def sidecar_of(filename: str | PathLike[str]) -> FsPath:
    """The metadata sidecar of a CSV plan: ``plan.csv`` -> ``plan.meta.json``.

    Args:
        filename: the CSV plan.

    Returns:
        The sidecar's path.
    """
    fn = FsPath(filename)
    return fn.with_name(fn.stem + ".meta.json")


def csv_columns(
    joint_names: list[str], task_dim: int, generations: int, orientations: bool = False
) -> list[str]:
    """The CSV header of a plan, in order.

    Args:
        joint_names: the arm's joint names, macro first.
        task_dim: 2 or 3.
        generations: optimiser generations G (0 for the whole-path planner and baselines).
        orientations: the path has tip orientations (a pose path): ``R_00 .. R_22`` follow
            ``p_x, p_y, p_z`` (the rotation matrix, row-major).

    Returns:
        ``t, <joint>..., <joint>_vel..., p_x, p_y[, p_z], [R_00..R_22,] division_x, ...,
        branch_macro, branch_micro, Ic, Ie, best_0..best_<G-1>, mean_0..mean_<G-1>``.
    """
    ax = _AXES[:task_dim]
    cols = ["t", *joint_names, *(f"{j}_vel" for j in joint_names)]
    cols += [f"p_{a}" for a in ax] + (_R_COLUMNS if orientations else [])
    cols += [f"division_{a}" for a in ax]
    cols += ["branch_macro", "branch_micro", "Ic", "Ie"]
    cols += [f"best_{g}" for g in range(generations)] + [f"mean_{g}" for g in range(generations)]
    return cols


# ---------------------------------------------------------------------------------- write
def _order(arrays: dict[str, Any]) -> tuple[str, ...]:
    """The checksummed arrays: :data:`ARRAYS`, then the orientations of a pose path."""
    return (*ARRAYS, ORIENTATIONS) if ORIENTATIONS in arrays else ARRAYS


def _arrays(plan: Plan) -> dict[str, np.ndarray]:
    n = len(plan.q)
    qd = plan.velocities if n >= 2 else np.zeros_like(plan.q)
    out = {
        "t": np.asarray(plan.path.t, dtype=float),
        "points": np.asarray(plan.path.points, dtype=float),
        "q": np.asarray(plan.q, dtype=float),
        "qd": np.asarray(qd, dtype=float),
        "division_points": np.asarray(plan.division_points, dtype=float),
        "branches": np.asarray(plan.branches).astype(int),
        "compensability": np.asarray(plan.compensability, dtype=float).reshape(-1),
        "energy": np.asarray(plan.energy, dtype=float).reshape(-1),
        "fitness_history": np.asarray(plan.fitness_history, dtype=float).reshape(n, -1),
        "mean_fitness_history": np.asarray(plan.mean_fitness_history, dtype=float).reshape(n, -1),
    }
    R = getattr(plan.path, "orientations", None)
    if R is not None:  # a pose path
        out[ORIENTATIONS] = np.asarray(R, dtype=float)
    return out


def _meta(plan: Plan, arrays: dict[str, np.ndarray], timings: bool) -> dict[str, Any]:
    n, nq = arrays["q"].shape
    meta: dict[str, Any] = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "mmm_version": plan.mmm_version,
        "arm_hash": plan.arm_hash,
        "joint_names": list(plan.joint_names) or [f"q{k}" for k in range(nq)],
        "n_samples": n,
        "task_dim": int(arrays["points"].shape[1]),
        "n_generations": int(arrays["fitness_history"].shape[1]),
        "strategy": plan.strategy,
        "settings": plan.settings,
        "path": {"kind": plan.path.kind, "params": plan.path.params},
        "units": UNITS,
        "checksum": array_checksum(arrays, _order(arrays)),
    }
    if ORIENTATIONS in arrays:
        meta["has_orientations"] = True
        meta["units"] = {**UNITS, ORIENTATIONS: UNITS_ORIENTATIONS}
    if timings:
        meta["timings"] = plan.timings
    return meta


def _float(x: Any) -> str:
    return repr(float(x))


def write_plan(plan: Plan, filename: str | PathLike[str], timings: bool = False) -> FsPath:
    """Write ``plan`` atomically; the format follows the extension.

    Args:
        plan: the plan.
        filename: ``.json``, ``.npz`` or ``.csv`` (the CSV's metadata goes to
            :func:`sidecar_of` ``(filename)``).
        timings: also write :attr:`Plan.timings` (then the bytes differ between runs).

    Returns:
        The path written.

    Raises:
        PlanFileError: unknown extension.
        OutputError: the file cannot be written (missing folder, full disk, ...).
    """
    fn = FsPath(filename)
    ext = fn.suffix.lower()
    if ext not in FORMATS:
        raise PlanFileError(
            f"cannot save a plan as {fn.name!r}; valid extensions: {', '.join(FORMATS)}"
        )
    arrays = _arrays(plan)
    meta = _meta(plan, arrays, timings)
    if ext == ".json":
        d = dict(meta)
        d.update({k: v.tolist() for k, v in arrays.items()})
        atomic_write_text(fn, json.dumps(d) + "\n")
    elif ext == ".npz":
        members: dict[str, Any] = {"meta": np.array(json.dumps(meta))}
        members.update(arrays)
        atomic_save(fn, lambda fh: write_npz(fh, members))
    else:
        atomic_write_text(sidecar_of(fn), json.dumps(meta, indent=1) + "\n")
        atomic_write_text(fn, _csv(meta, arrays))
    return fn


def _csv(meta: dict[str, Any], a: dict[str, np.ndarray]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    pose = bool(meta.get("has_orientations"))
    w.writerow(csv_columns(meta["joint_names"], meta["task_dim"], meta["n_generations"], pose))
    for i in range(meta["n_samples"]):
        row = [_float(a["t"][i]), *map(_float, a["q"][i]), *map(_float, a["qd"][i])]
        row += [*map(_float, a["points"][i])]
        if pose:
            row += [*map(_float, a[ORIENTATIONS][i].ravel())]
        row += [*map(_float, a["division_points"][i])]
        row += [str(int(b)) for b in a["branches"][i]]
        row += [_float(a["compensability"][i]), _float(a["energy"][i])]
        row += [*map(_float, a["fitness_history"][i]), *map(_float, a["mean_fitness_history"][i])]
        w.writerow(row)
    return buf.getvalue()


# ---------------------------------------------------------------------------------- read
def _fail(fn: FsPath, what: str) -> PlanFileError:
    return PlanFileError(f"plan file {str(fn)!r}: {what}")


def _read_json_text(fn: FsPath, what: str = "plan file") -> Any:
    try:
        text = fn.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise PlanFileError(f"{what} {str(fn)!r} is not UTF-8 text (a binary file?)") from None
    if not text.strip():
        raise PlanFileError(f"{what} {str(fn)!r} is empty")
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise PlanFileError(
            f"{what} {str(fn)!r} is not valid JSON (line {exc.lineno}, column {exc.colno}: "
            f"{exc.msg}); truncated or not a plan?"
        ) from None


def _check_meta(fn: FsPath, meta: Any) -> dict[str, Any]:
    if not isinstance(meta, dict):
        raise _fail(
            fn,
            f"the top level is {type(meta).__name__ if meta is not None else 'null'}, not an "
            f"object with 'format': {FORMAT!r}",
        )
    fmt = meta.get("format")
    if fmt != FORMAT:
        hint = " (a simulation file: pass it with --sim)" if fmt == "mmm-simulation" else ""
        raise _fail(fn, f"format is {fmt!r}, expected {FORMAT!r}{hint}")
    version = meta.get("format_version", 1)
    if version != FORMAT_VERSION:
        raise _fail(
            fn,
            f"format version {version!r}; this mmm reads version {FORMAT_VERSION} only "
            "(make the plan again with 'mmm plan')",
        )
    types = {
        "arm_hash": str,
        "joint_names": list,
        "n_samples": int,
        "task_dim": int,
        "n_generations": int,
        "strategy": str,
        "settings": dict,
        "path": dict,
        "checksum": str,
        "mmm_version": str,
    }
    for key, kind in types.items():
        if key not in meta:
            raise _fail(fn, f"metadata lacks {key!r}")
        v = meta[key]
        if not isinstance(v, kind) or (kind is int and isinstance(v, bool)):
            raise _fail(fn, f"metadata {key!r} is {v!r}, expected a {kind.__name__}")
    if meta["n_samples"] < 1:
        raise _fail(fn, f"n_samples is {meta['n_samples']}, expected >= 1")
    if meta["task_dim"] not in (2, 3):
        raise _fail(fn, f"task_dim is {meta['task_dim']}, expected 2 or 3")
    if not all(isinstance(j, str) for j in meta["joint_names"]) or not meta["joint_names"]:
        raise _fail(fn, "joint_names must be a non-empty list of strings")
    p = meta["path"]
    if not isinstance(p.get("kind"), str) or not isinstance(p.get("params"), dict):
        raise _fail(fn, "metadata 'path' needs a string 'kind' and an object 'params'")
    return meta


def _shapes(meta: dict[str, Any]) -> dict[str, tuple[int, ...]]:
    n, nq, d, g = (
        meta["n_samples"],
        len(meta["joint_names"]),
        meta["task_dim"],
        meta["n_generations"],
    )
    shapes = {
        "t": (n,),
        "points": (n, d),
        "q": (n, nq),
        "qd": (n, nq),
        "division_points": (n, d),
        "branches": (n, 2),
        "compensability": (n,),
        "energy": (n,),
        "fitness_history": (n, g),
        "mean_fitness_history": (n, g),
    }
    if meta.get("has_orientations"):
        shapes[ORIENTATIONS] = (n, 3, 3)
    return shapes


def _check_arrays(fn: FsPath, meta: dict[str, Any], raw: dict[str, Any]) -> dict[str, np.ndarray]:
    shapes = _shapes(meta)
    out: dict[str, np.ndarray] = {}
    for key, shape in shapes.items():
        if key not in raw:
            raise _fail(fn, f"array {key!r} is missing")
        try:
            a = np.array(raw[key], dtype=float)
        except (TypeError, ValueError):
            raise _fail(fn, f"array {key!r} is not a (rectangular) array of numbers") from None
        if a.size == 0 and math.prod(shape) == 0:
            a = a.reshape(shape)
        if a.shape != shape:
            raise _fail(
                fn,
                f"array {key!r} has shape {a.shape}, expected {shape} (n_samples "
                f"{meta['n_samples']}, {len(meta['joint_names'])} joints, task_dim "
                f"{meta['task_dim']}); truncated or edited?",
            )
        if not np.all(np.isfinite(a)):
            bad = np.argwhere(~np.isfinite(a))[0].tolist()
            raise _fail(fn, f"array {key!r} holds NaN or inf (first at index {bad})")
        out[key] = a
    if not np.all(np.isin(out["branches"], (-1.0, 1.0))):
        raise _fail(fn, "array 'branches' must hold only +1 and -1")
    if ORIENTATIONS in out:
        R = out[ORIENTATIONS]
        err = np.abs(R @ np.swapaxes(R, -1, -2) - np.eye(3)).max(axis=(1, 2))
        det = np.linalg.det(R)
        if np.any(err > 1e-9) or np.any(np.abs(det - 1.0) > 1e-9):
            k = int(np.argmax(np.maximum(err, np.abs(det - 1.0))))
            raise _fail(fn, f"array 'orientations' row {k} is not a rotation matrix")
    checksum = array_checksum(out, _order(out))
    if checksum != meta["checksum"]:
        raise _fail(
            fn,
            "the arrays do not match the metadata's checksum (edited, reordered or mixed "
            "with another plan's metadata); make the plan again",
        )
    return out


def _read_npz(fn: FsPath) -> tuple[Any, dict[str, Any]]:
    try:
        with np.load(fn, allow_pickle=False) as z:
            if "meta" not in z.files:
                raise _fail(fn, "the .npz archive has no 'meta' member: not an mmm plan")
            meta = json.loads(str(z["meta"]))
            raw = {k: z[k] for k in z.files if k != "meta"}
    except PlanFileError:
        raise
    except (zipfile.BadZipFile, EOFError, OSError, ValueError) as exc:
        raise _fail(fn, f"not a readable .npz archive (truncated or damaged?): {exc}") from None
    return meta, raw


def _read_csv(fn: FsPath) -> tuple[Any, dict[str, Any]]:
    side = sidecar_of(fn)
    if not side.is_file():
        raise MissingFileError(
            f"CSV plan {str(fn)!r} needs its metadata file {str(side)!r}, which does not exist"
        )
    meta = _check_meta(side, _read_json_text(side, "plan metadata file"))
    try:
        text = fn.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise _fail(fn, "not UTF-8 text (a binary file?)") from None
    rows = list(csv.reader(text.splitlines()))
    if not rows:
        raise _fail(fn, "the file is empty")
    pose = bool(meta.get("has_orientations"))
    expected = csv_columns(meta["joint_names"], meta["task_dim"], meta["n_generations"], pose)
    if rows[0] != expected:
        raise _fail(fn, f"the header is {rows[0][:6]}..., expected {expected[:6]}...")
    body = rows[1:]
    if len(body) != meta["n_samples"]:
        raise _fail(
            fn,
            f"{len(body)} data rows, but its metadata says {meta['n_samples']} samples: "
            "truncated or edited",
        )
    values = np.empty((len(body), len(expected)))
    for i, r in enumerate(body):
        if len(r) != len(expected):
            raise _fail(fn, f"row {i + 2} has {len(r)} columns, expected {len(expected)}")
        try:
            values[i] = [float(x) for x in r]
        except ValueError:
            raise _fail(fn, f"row {i + 2} holds a value that is not a number") from None
    col = {c: k for k, c in enumerate(expected)}

    def take(names: list[str]) -> np.ndarray:
        return values[:, [col[c] for c in names]]

    joints = meta["joint_names"]
    ax = _AXES[: meta["task_dim"]]
    g = meta["n_generations"]
    raw = {
        "t": values[:, col["t"]],
        "q": take(joints),
        "qd": take([f"{j}_vel" for j in joints]),
        "points": take([f"p_{a}" for a in ax]),
        "division_points": take([f"division_{a}" for a in ax]),
        "branches": take(["branch_macro", "branch_micro"]),
        "compensability": values[:, col["Ic"]],
        "energy": values[:, col["Ie"]],
        "fitness_history": take([f"best_{k}" for k in range(g)]),
        "mean_fitness_history": take([f"mean_{k}" for k in range(g)]),
    }
    if pose:
        raw[ORIENTATIONS] = take(_R_COLUMNS).reshape(-1, 3, 3)
    return meta, raw


def read_plan(filename: str | PathLike[str]) -> dict[str, Any]:
    """Read and check a plan file written by :func:`write_plan`.

    Args:
        filename: the plan file (``.json``, ``.npz`` or ``.csv`` with its sidecar).

    Returns:
        ``{"meta": dict, "arrays": dict of checked arrays}``.

    Raises:
        MissingFileError: the file (or a CSV's sidecar) does not exist.
        PlanFileError: anything else wrong with the file, named in the message.
    """
    if not isinstance(filename, str | os.PathLike):
        raise PlanFileError(f"plan file {filename!r}: expected a file name (str or path)")
    fn = FsPath(filename)
    if fn.is_dir():
        raise PlanFileError(f"plan file {str(fn)!r} is a directory, not a file")
    if not fn.exists():
        raise MissingFileError(f"plan file {str(fn)!r} does not exist")
    ext = fn.suffix.lower()
    if ext == ".json":
        meta, raw = _read_json_text(fn), None
        meta = _check_meta(fn, meta)
        raw = meta
    elif ext == ".npz":
        meta, raw = _read_npz(fn)
        meta = _check_meta(fn, meta)
    elif ext == ".csv":
        meta, raw = _read_csv(fn)
    else:
        raise PlanFileError(
            f"cannot load a plan from {fn.name!r}; valid extensions: {', '.join(FORMATS)}"
        )
    return {"meta": meta, "arrays": _check_arrays(fn, meta, raw)}
