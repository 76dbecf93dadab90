"""The hand model each human hand drives in the live runtime: the matching side.

The human's right hand drives the configured right model; the human's left hand drives that
model's mirror image (:func:`~teleopit_envs.hands.mirror.load_mirrored_hand`), fed as it is, which
the teleop robot's left wrist carries too (:mod:`teleopit_envs.robots.g1_teleop`). The mirror keeps the
right's joint names, order and signs, so the left wrist's joint vector has the configured hand's
layout (``q_left = q_right`` for mirror-image poses) whichever way it is computed. Where a model
cannot be mirrored (mesh-only kinematics, ``frame`` elements), the left hand drives the right model
mirrored (:func:`~teleopit_envs.hands.keypoints.match_side`), as before.
"""

from __future__ import annotations

from teleopit_envs.hands.config import HandConfigError
from teleopit_envs.hands.mirror import load_mirrored_hand
from teleopit_envs.hands.model import HandModel, load_hand

SIDES = ("left", "right")
#: Why a right hand's mirror cannot be built: the left hand then drives (and the teleop G1's left wrist
#: carries) the right model.
UNMIRRORABLE = (HandConfigError, ValueError)


def side_hands(hand: str | HandModel) -> tuple[HandModel, HandModel]:
    """``(left, right)`` models for a configured right hand (a left or unsided one: itself twice)."""
    right = load_hand(hand) if isinstance(hand, str) else hand
    if right.config.side != "right":
        return right, right

    try:
        left = load_mirrored_hand(right.config)
    except UNMIRRORABLE:
        left = right
    return left, right
