"""The division frame: where the macro ends and the micro begins (paper eq. 14, ``p_M``).

A division frame must be rigidly attached to the last macro body and lie at the micro's base,
the origin of the first micro joint, within :data:`DIVISION_TOL` m.  It may be a link on the
chain, a ``flange``/``tool0`` link on a side branch (fixed joints: Pinocchio merges it into the
macro body), or a joint frame.  When the ``<mmm:arm>`` lists ``macro`` or ``micro`` joints the
division point is determined by them and ``division_frame`` may be omitted: the first such frame
is used, or, when the URDF has none, a frame :data:`ADDED_FRAME` is added to the model.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..errors import AnnotationError
from .annotations import ArmSpec

__all__ = ["ADDED_FRAME", "DIVISION_TOL", "division_candidates", "resolve_division"]

#: how far (m) a division frame may be from the first micro joint's origin
DIVISION_TOL = 1e-9
#: name of the frame added at the micro's base when the URDF has none there
ADDED_FRAME = "mmm_division"

_ORDER = {
    pin.FrameType.BODY: 0,
    pin.FrameType.FIXED_JOINT: 1,
    pin.FrameType.OP_FRAME: 2,
    pin.FrameType.JOINT: 3,
    pin.FrameType.SENSOR: 4,
}


def _offset(model: pin.Model, fid: int, first_micro: int) -> float:
    """Distance (m) of frame ``fid`` (on the first micro joint's parent body) from that joint."""
    f = model.frames[fid]
    return float(
        np.linalg.norm(f.placement.translation - model.jointPlacements[first_micro].translation)
    )


def division_candidates(model: pin.Model, first_micro: int) -> list[str]:
    """Frames that may serve as division frame for the micro that starts at ``first_micro``.

    Args:
        model: the Pinocchio model.
        first_micro: the first micro joint's id.

    Returns:
        Names of the frames on the first micro joint's parent body within :data:`DIVISION_TOL`
        m of its origin: links first, then fixed-joint, operational and joint frames.
    """
    body = model.parents[first_micro]
    found = [
        fid
        for fid, f in enumerate(model.frames)
        if f.parentJoint == body
        and fid != 0
        and f.type in _ORDER
        and _offset(model, fid, first_micro) <= DIVISION_TOL
    ]
    found.sort(key=lambda fid: (_ORDER[model.frames[fid].type], fid))
    return [model.frames[fid].name for fid in found]


def _first_micro(spec: ArmSpec, names: list[str]) -> int | None:
    """Index in ``names`` (the chain's joints) of the first micro joint from the lists."""
    if spec.micro:
        if spec.micro[0] in names:
            return names.index(spec.micro[0])
        return None
    if spec.macro and spec.macro[-1] in names:
        k = names.index(spec.macro[-1]) + 1
        return k if k < len(names) else None
    return None


def _hint(model: pin.Model, first_micro: int) -> str:
    cands = division_candidates(model, first_micro)
    if cands:
        return f"frames at the micro's base (joint {model.names[first_micro]!r}): {cands}"
    return (
        f"no frame lies at the micro's base (joint {model.names[first_micro]!r}); omit "
        "division_frame and list the macro and micro joints"
    )


def resolve_division(model: pin.Model, spec: ArmSpec, chain_ids: list[int]) -> tuple[str, int]:
    """The division frame's name and id (a frame is added to ``model`` when needed).

    Args:
        model: the Pinocchio model (gets frame :data:`ADDED_FRAME` when ``division_frame`` is
            omitted and no frame lies at the micro's base).
        spec: the ``<mmm:arm>`` annotation.
        chain_ids: the actuated joints from the base to the tip, base first.

    Returns:
        ``(name, frame_id)``.

    Raises:
        AnnotationError: ``division_frame`` omitted without macro/micro lists, a frame that is
            not a frame of the model, not on the chain, or not at the micro's base (the message
            names the frames that would do).
    """
    names = [model.names[j] for j in chain_ids]
    k = _first_micro(spec, names)
    if spec.division_frame is None:
        if k is None or k == 0:
            raise AnnotationError(
                '<mmm:arm>: attribute division_frame is required unless macro="..." or '
                'micro="..." name joints of the chain (declare <mmm:arm division_frame="..." '
                'tip_frame="..."/> in the URDF or [arm] in the sidecar)',
                element="mmm:arm",
                attribute="division_frame",
            )
        first = chain_ids[k]
        cands = division_candidates(model, first)
        if cands:
            return cands[0], int(model.getFrameId(cands[0]))
        if model.existFrame(ADDED_FRAME):
            raise AnnotationError(
                f"<mmm:arm>: frame {ADDED_FRAME!r} exists but is not at the micro's base; name "
                "the division frame",
                element="mmm:arm",
                attribute="division_frame",
            )
        body = model.parents[first]
        placement = pin.SE3(np.eye(3), model.jointPlacements[first].translation.copy())
        parent_frame = model.getFrameId(model.names[body], pin.FrameType.JOINT) if body else 0
        fid = model.addFrame(
            pin.Frame(ADDED_FRAME, body, int(parent_frame), placement, pin.FrameType.OP_FRAME)
        )
        return ADDED_FRAME, int(fid)
    name = spec.division_frame
    if not model.existFrame(name):
        valid = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
        raise AnnotationError(
            f'<mmm:arm>: division_frame="{name}" is not a frame of the model; body frames: {valid}',
            element="mmm:arm",
            attribute="division_frame",
            valid=valid,
        )
    fid = int(model.getFrameId(name))
    body = model.frames[fid].parentJoint
    if body != 0 and body not in chain_ids:
        hint = _hint(model, chain_ids[k]) if k else f"chain joints: {names}"
        raise AnnotationError(
            f'<mmm:arm>: division_frame="{name}" is not on the chain from the base to '
            f'tip_frame="{spec.tip_frame}" (it moves with joint {model.names[body]!r}); '
            f"{hint}",
            element="mmm:arm",
            attribute="division_frame",
        )
    n_macro = chain_ids.index(body) + 1 if body != 0 else 0
    if 0 < n_macro < len(chain_ids):
        first = chain_ids[n_macro]
        if model.parents[first] == body and _offset(model, fid, first) > DIVISION_TOL:
            cands = division_candidates(model, first)
            raise AnnotationError(
                f'<mmm:arm>: division_frame="{name}" is {_offset(model, fid, first):.3g} m from '
                f"the micro's base (the origin of joint {model.names[first]!r}); it must lie "
                f"there within {DIVISION_TOL:g} m; {_hint(model, first)}",
                element="mmm:arm",
                attribute="division_frame",
                valid=cands,
            )
    return name, fid
