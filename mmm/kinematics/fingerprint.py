"""The canonical fingerprint of an arm: a SHA-256 over its parsed model, not its text.

What goes in: every Pinocchio joint (name, type, axis, parent by name, placement, position and
velocity/effort limits), every body inertia (mass, centre of mass, rotational inertia), every
body frame and the division and tip frames (name, type, parent joint by name, placement), the
mmm partition (macro/micro joints, division and tip frames, joint costs and weights) and every
flexible link's annotations (length, EI, EI_z, rho_A, modes, damping, eps_max, alpha_max, tip
point, beam frame, beam inertia).
Joints and frames are keyed by name and sorted, and numbers are written with 12 significant
digits, so comments, whitespace, attribute or element order and URDF-inline versus sidecar
annotations give the same fingerprint, while any physical change (a length, a mass, an
inertia, a limit, an annotation) gives another.  Meshes, colours and materials are not part
of it.
"""

from __future__ import annotations

import hashlib
import json
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

if TYPE_CHECKING:
    from ..description.model import ArmDescription

__all__ = ["FINGERPRINT_VERSION", "canonical_model", "fingerprint"]

FINGERPRINT_VERSION = 2
"""Bumped whenever :func:`canonical_model` changes (version 1 hashed the raw URDF text)."""


def _num(x: Any) -> Any:
    """A float as canonical text (12 significant digits, no negative zero, tiny -> 0)."""
    v = float(x)
    if not np.isfinite(v):
        return "inf" if v > 0 else "-inf" if v < 0 else "nan"
    if abs(v) < 1e-13:
        v = 0.0
    return f"{v:.12g}"


def _arr(a: Any) -> list[Any]:
    return [_num(x) for x in np.ravel(np.asarray(a, dtype=float))]


def _se3(m: pin.SE3) -> dict[str, list[Any]]:
    return {"R": _arr(m.rotation), "p": _arr(m.translation)}


def _inertia(i: pin.Inertia) -> dict[str, Any]:
    return {"m": _num(i.mass), "c": _arr(i.lever), "I": _arr(i.inertia)}


def canonical_model(d: ArmDescription) -> dict[str, Any]:
    """The JSON-ready canonical content of an arm description (what :func:`fingerprint` hashes).

    Args:
        d: the resolved description.

    Returns:
        A dict of sorted, name-keyed entries whose numbers are canonical strings.
    """
    model = d.model
    names = list(model.names)
    joints = {}
    for jid in range(1, model.njoints):
        j = model.joints[jid]
        entry: dict[str, Any] = {
            "type": j.shortname(),
            "parent": names[model.parents[jid]],
            "placement": _se3(model.jointPlacements[jid]),
            "inertia": _inertia(model.inertias[jid]),
            "lower": _arr(model.lowerPositionLimit[j.idx_q : j.idx_q + j.nq]),
            "upper": _arr(model.upperPositionLimit[j.idx_q : j.idx_q + j.nq]),
            "velocity": _arr(model.velocityLimit[j.idx_v : j.idx_v + j.nv]),
            "effort": _arr(model.effortLimit[j.idx_v : j.idx_v + j.nv]),
        }
        if hasattr(j, "axis"):
            entry["axis"] = _arr(j.axis)
        joints[names[jid]] = entry
    frames = {}
    for f in model.frames:
        # bodies and the arm's own frames: frames of fixed joints are an artefact of how the
        # URDF is written (a composed arm's mount joint), not of the mechanism
        keep = f.type == pin.FrameType.BODY or f.name in (d.division_frame, d.tip_frame)
        if f.name == "universe" or not keep:
            continue
        frames[f"{f.name}/{f.type}"] = {
            "parent": names[f.parentJoint],
            "placement": _se3(f.placement),
        }
    chain = [
        {
            "name": c.name,
            "kind": c.kind,
            "lower": _num(c.lower),
            "upper": _num(c.upper),
            "cost": _num(c.cost),
            "weight": _num(c.weight),
            "axis": _arr(c.axis_local),
            "velocity_limit": _num(c.velocity_limit),
            # only when declared: the hashes of arms without it are unchanged
            **({} if c.rotor_inertia is None else {"rotor_inertia": _num(c.rotor_inertia)}),
        }
        for c in d.chain
    ]
    flexible = [
        {
            "link": f.link,
            "joint": f.joint,
            "length": _num(f.length),
            "EI": _num(f.EI),
            "EI_z": _num(f.EI_z),
            "rho_A": _num(f.rho_A),
            "modes": int(f.modes),
            "damping": _num(f.damping),
            "eps_max": _num(f.eps_max),
            "alpha_max": _num(f.alpha_max),
            "tip": _arr(f.tip_point),
            "beam": _arr(f.beam_rotation),
            "beam_inertia": _inertia(f.beam_inertia),
        }
        for f in d.flexible
    ]
    return {
        "fingerprint_version": FINGERPRINT_VERSION,
        "gravity": _arr(model.gravity.linear),
        "joints": dict(sorted(joints.items())),
        "frames": dict(sorted(frames.items())),
        "chain": chain,
        "n_macro": int(d.n_macro),
        "division_frame": d.division_frame,
        "tip_frame": d.tip_frame,
        "flexible": flexible,
        "normal": None if d.normal is None else _arr(d.normal),
        # only a pose task adds a key: position-task arms keep the fingerprints they had
        **({"task": d.task} if d.task != "position" else {}),
    }


def fingerprint(d: ArmDescription) -> str:
    """SHA-256 (hex) of :func:`canonical_model`.

    Args:
        d: the resolved description.

    Returns:
        64 hex digits.
    """
    text = json.dumps(canonical_model(d), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()
