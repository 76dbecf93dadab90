"""Dexterous hand retargeting: human keypoints -> robot hand joints (paper's SLSQP optimiser).

Modules: ``keypoints`` (MediaPipe-21 layout, OpenXR-26 conversion, wrist frame), ``config``
(hand config files), ``model`` (MjSpec loading, couplings as joint equalities), ``coupling``
(``q̄ = φ(q)``), ``kinematics`` (keypoints + Jacobians), ``objective`` (loss terms and
gradients), ``retargeter`` (SLSQP), ``mink_baseline``, ``methods``, ``metrics``,
``recordings``, ``synthetic``, ``bench``, ``plots``, ``env`` / ``registration``
(``Teleopit/HandRetarget-v0``), ``cli`` (``teleopit bench hands``), ``mirror`` / ``sides`` (left hands,
the live runtime's pair), ``pose_sampler`` / ``learned`` / ``learned_train`` / ``learned_eval`` (the
learned retargeter, method ``learned``).
"""

from teleopit_envs.hands.config import HandConfig, HandConfigError, list_hands, load_hand_config
from teleopit_envs.hands.keypoints import openxr26_to_mediapipe21, to_wrist_frame
from teleopit_envs.hands.model import HandModel, load_hand
from teleopit_envs.hands.objective import ObjectiveWeights
from teleopit_envs.hands.registration import HAND_RETARGET_ID, register_hand_envs
from teleopit_envs.hands.retargeter import SlsqpRetargeter, SolverSettings

__all__ = [
    "HAND_RETARGET_ID", "HandConfig", "HandConfigError", "HandModel", "ObjectiveWeights",
    "SlsqpRetargeter", "SolverSettings", "list_hands", "load_hand", "load_hand_config",
    "openxr26_to_mediapipe21", "register_hand_envs", "to_wrist_frame",
]  # fmt: skip
