"""Operations on a model's kinematic tree: frames by name, the tips of its branches, the joints
off a ROOT:TIP chain, and locking joints with Pinocchio's reduced model."""

from __future__ import annotations

import difflib
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from ..errors import ModelError

#: Which frame a name means when several share it: a link's body frame first.
FRAME_PRIORITY = (
    pin.FrameType.BODY,
    pin.FrameType.FIXED_JOINT,
    pin.FrameType.JOINT,
    pin.FrameType.OP_FRAME,
    pin.FrameType.SENSOR,
)


def find_frame(model: pin.Model, name: str, label: str) -> int:
    """Index of the frame called ``name``: by type (body, fixed joint, joint) when names repeat;
    an unknown name is an error listing close and valid names."""
    for kind in FRAME_PRIORITY:
        if model.existFrame(name, kind):
            return int(model.getFrameId(name, kind))
    names = sorted({f.name for f in model.frames} - {"universe"})
    close = difflib.get_close_matches(name, names, n=4, cutoff=0.4)
    hint = f"; did you mean {', '.join(close)}?" if close else ""
    listing = ", ".join(names[:40]) + (f" and {len(names) - 40} more" if len(names) > 40 else "")
    raise ModelError(f"{label}: unknown frame '{name}'{hint} (frames: {listing})")


def tips(model: pin.Model) -> list[int]:
    """Joints with no child joint: one per branch of the kinematic tree."""
    parents = set(model.parents[1:])
    return [j for j in range(1, model.njoints) if j not in parents]


def chain_joints(model: pin.Model, spec: str, label: str) -> tuple[list[str], str]:
    """For ``ROOT:TIP`` (or ``TIP``): the joints not on the path from link ROOT (default: the
    world) to frame TIP, to be locked, and the TIP frame's name."""
    root_name, _, tip_name = spec.rpartition(":")
    if not tip_name:
        raise ModelError(f"{label}: --chain takes ROOT:TIP (link names), got {spec!r}")
    tip = model.frames[find_frame(model, tip_name, label)].parentJoint
    path = []
    j = tip
    while j != 0:
        path.append(j)
        j = model.parents[j]
    if root_name:
        root = model.frames[find_frame(model, root_name, label)].parentJoint
        if root != 0 and root not in path:
            raise ModelError(f"{label}: --chain {spec}: '{tip_name}' is not below '{root_name}'")
        path = path[: path.index(root)] if root in path else path
    if not path:
        raise ModelError(
            f"{label}: --chain {spec}: no joint between '{root_name}' and '{tip_name}'"
        )
    return [model.names[j] for j in range(1, model.njoints) if j not in path], tip_name


def lock_joints(model: pin.Model, q_ref: np.ndarray, names: Sequence[str], label: str):
    ids = []
    for name in names:
        if not model.existJointName(name):
            movable = [model.names[j] for j in range(1, model.njoints)]
            close = difflib.get_close_matches(name, movable, n=3, cutoff=0.4)
            hint = f" (did you mean {', '.join(close)}?)" if close else ""
            raise ModelError(
                f"{label}: cannot lock joint '{name}': no such joint{hint}; "
                f"joints: {', '.join(movable)}"
            )
        ids.append(model.getJointId(name))
    if not ids:
        return model, q_ref
    reduced = pin.buildReducedModel(model, ids, q_ref)
    keep = [j for j in range(1, model.njoints) if j not in ids]
    q_red = np.concatenate(
        [q_ref[model.idx_qs[j] : model.idx_qs[j] + model.nqs[j]] for j in keep] or [np.zeros(0)]
    )
    return reduced, q_red
