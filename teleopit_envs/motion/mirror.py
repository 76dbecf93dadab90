"""Left-right mirrored motion clips (data augmentation, and the reference of the mirror tests).

The clip is reflected through the world x-z plane: root position (x, -y, z), root orientation R -> S R S
(quaternion (w, -x, y, -z)), joints by the G1 joint map of :mod:`teleopit_envs.tracking.mirror` (left and
right swap, roll and yaw angles flip). A motion walking along +x stays along +x; one drifting to +y drifts to
-y; a left turn becomes a right turn. Everything derived from it (FK, finite-difference velocities) is the
mirror of the original's, up to the G1 model's own small asymmetries (``docs/mirror.md``).
"""

from __future__ import annotations

from teleopit_envs.motion.clip import MotionClip
from teleopit_envs.tracking import mirror as mm

_NOTE = "left-right mirrored"


def mirror_clip(clip: MotionClip, suffix: str = "_mirror") -> MotionClip:
    """The left-right mirror of ``clip`` (joints in model order), named ``clip.name + suffix`` (a name that
    already ends with ``suffix`` loses it).

    Mirroring twice gives the original numbers back (exactly: only signs and a permutation).
    """

    clip = clip.in_model_order()
    undo = bool(suffix) and clip.name.endswith(suffix)  # a mirrored clip mirrored back gets its name back
    name = clip.name[: -len(suffix)] if undo else clip.name + suffix
    notes = tuple(n for n in clip.notes if n != _NOTE) if undo else (*clip.notes, _NOTE)
    return MotionClip(
        name=name,
        fps=clip.fps,
        root_pos=mm.mirror_vector(clip.root_pos),
        root_quat_wxyz=mm.mirror_quat(clip.root_quat_wxyz),
        joint_pos=mm.mirror_joint_pos(clip.joint_pos),
        joint_names=clip.joint_names,
        source=clip.source,
        notes=notes,
    )
