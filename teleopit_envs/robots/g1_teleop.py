"""The teleop G1 scene: the G1 scene plus two dexterous hands and a yaw-pitch neck camera mount.

Built in code on :func:`teleopit_envs.robots.g1_model.build_g1_spec` (the XML is never edited):

* **Hands.** The configured hand model (default ``linkerhand_l6_right``, loaded by
  :mod:`teleopit_envs.hands.model` with its couplings as joint equalities) is attached at each wrist's
  palm site (prefix ``left_hand_`` / ``right_hand_``), fingers along the wrist's +x. The right wrist
  carries the model; the left wrist carries the model the live runtime's left hand drives
  (:func:`teleopit_envs.hands.sides.side_hands`): for a right hand its mirror image through the
  hand's y axis (:func:`teleopit_envs.hands.mirror.mirrored_hand_spec`), so the two hands are mirror
  images through the robot's sagittal plane for the same joint vector. The mirror keeps the right
  model's joint names, order, signs and ranges, so both wrists have the same joint layout: the joint
  state, actuators and recorded rows keep the layout they had when this robot carried the right model
  on both wrists. A hand that cannot be mirrored (mesh-only kinematics, ``frame`` elements)
  puts the right model on the left wrist too, with a warning; a left or unsided configured hand goes
  on both wrists as it is. Each active joint gets a position actuator; passive joints follow through
  the equalities. Hand geoms do not collide. If the hand model files are absent, a stand-in with the
  same active joint names and limits (hinges on small capsules; mirrored on the left wrist) is
  attached instead, so sizes and the runtime stay the same (reported as a warning).
* **Neck.** ``neck_yaw_link`` (hinge about z) -> ``neck_pitch_link`` (hinge about y, positive looks
  down) on ``torso_link`` at head height, with a camera ``neck_camera`` looking along +x, position
  actuators ``neck_yaw``/``neck_pitch``.

It lives beside the G1 model (not in the teleop package) because the tracking env builds it too:
``G1TrackCfg(model="with-hands")`` evaluates a policy on this robot (``teleopit bench tracking --model
with-hands``), the sim-to-sim check before trusting a policy live.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import mujoco
import numpy as np

from teleopit_envs.hands.config import load_hand_config
from teleopit_envs.hands.mirror import mirror_spec, mirrored_hand_spec
from teleopit_envs.hands.model import HandModel, build_spec, load_hand
from teleopit_envs.hands.sides import UNMIRRORABLE
from teleopit_envs.robots.g1_model import SceneConfig, build_g1_spec

NECK_JOINTS = ("neck_yaw", "neck_pitch")
NECK_LIMITS = ((-1.2, 1.2), (-0.6, 0.9))
NECK_CAMERA = "neck_camera"
NECK_POS_IN_TORSO = (0.06, 0.0, 0.43)
HAND_SIDES = ("left", "right")
#: Fingers (hand +z in the LinkerHand models) along the wrist's +x: +90 deg about y.
HAND_MOUNT_QUAT = (np.cos(np.pi / 4), 0.0, np.sin(np.pi / 4), 0.0)
HAND_KP, HAND_KV = 2.0, 0.05
HAND_ARMATURE, HAND_DAMPING = 0.002, 0.05


@dataclass(frozen=True)
class HandLayout:
    """Active joints of the configured hand (one side; both wrists share them)."""

    name: str
    joints: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    stand_in: bool
    #: The left wrist carries the mirror image of the right wrist's model (module docstring).
    left_mirrored: bool = False


def hand_specs(hand: str) -> tuple[HandLayout, dict[str, mujoco.MjSpec]]:
    """The hand's active joints and a spec to attach at each wrist (``HAND_SIDES``; see the module docstring)."""

    try:
        model = load_hand(hand)
        cpl = model.coupling
        names = tuple(cpl.names)
        right = build_spec(model.config, model.path, meshes=False)
    except Exception as exc:  # noqa: BLE001 - any missing file: fall back to a stand-in
        cfg = load_hand_config(hand)
        warnings.warn(f"hand model {hand!r} not loadable ({exc}); attaching a stand-in with 6 hinge joints", stacklevel=2)
        del cfg
        names = ("thumb_cmc_yaw", "thumb_cmc_pitch", "index_mcp_pitch", "middle_mcp_pitch", "ring_mcp_pitch", "pinky_mcp_pitch")
        lower, upper = np.zeros(6), np.array([1.54, 0.52, 1.57, 1.57, 1.57, 1.57])
        specs = {"left": mirror_spec(_stand_in_spec(names, lower, upper)), "right": _stand_in_spec(names, lower, upper)}
        return HandLayout(hand, names, lower, upper, stand_in=True, left_mirrored=True), specs
    left = _mirrored_left(model)
    layout = HandLayout(hand, names, cpl.lower.copy(), cpl.upper.copy(), stand_in=False, left_mirrored=left is not None)
    if left is None:
        left = build_spec(model.config, model.path, meshes=False)
    return layout, {"left": left, "right": right}


def _mirrored_left(model: HandModel) -> mujoco.MjSpec | None:
    """The right hand's mirror image for the left wrist; ``None`` (the model itself) for a left or unsided
    hand, or, with a warning saying why, for a right hand that cannot be mirrored (as ``side_hands``)."""
    if model.config.side != "right":
        return None
    try:
        return mirrored_hand_spec(model.config)[2]
    except UNMIRRORABLE as exc:
        warnings.warn(
            f"hand {model.name!r}: no mirror image for the left wrist ({exc}); it carries the right model", stacklevel=3
        )
        return None


def _stand_in_spec(names: tuple[str, ...], lower: np.ndarray, upper: np.ndarray) -> mujoco.MjSpec:
    spec = mujoco.MjSpec()
    base = spec.worldbody.add_body(name="hand_base_link", mass=0.05, inertia=[1e-5, 1e-5, 1e-5])
    for i, name in enumerate(names):
        b = base.add_body(name=f"{name}_link", pos=[0.02 * (i - 2.5), 0.0, 0.06], mass=0.01, inertia=[1e-6, 1e-6, 1e-6])
        b.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=[1, 0, 0], range=[float(lower[i]), float(upper[i])])
        b.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, 0, 0, 0, 0, 0.04], size=[0.006, 0, 0])
    return spec


def _prepare_hand(spec: mujoco.MjSpec) -> None:
    """No collisions; armature and damping so the light finger links step stably at 5 ms."""
    for g in spec.geoms:
        g.contype, g.conaffinity = 0, 0
    for j in spec.joints:
        j.armature = max(float(np.max(j.armature)), HAND_ARMATURE)
        j.damping = np.maximum(np.asarray(j.damping, float), HAND_DAMPING)


def build_teleop_spec(hand: str | None = "linkerhand_l6_right", neck: bool = True,
                      scene: SceneConfig | None = None) -> tuple[mujoco.MjSpec, HandLayout | None]:  # fmt: skip
    """The G1 scene with hands on both wrists and the neck mount (see the module docstring)."""
    spec = build_g1_spec(scene or SceneConfig())
    spec.modelname = "g1_teleop"
    layout = None
    if hand is not None:
        layout, hspecs = hand_specs(hand)
        for side in HAND_SIDES:
            hspec = hspecs[side]
            _prepare_hand(hspec)
            site = spec.site(f"{side}_palm")
            frame = site.parent.add_frame(pos=list(site.pos), quat=list(HAND_MOUNT_QUAT))
            root = hspec.body("hand_base_link")
            frame.attach_body(root, f"{side}_hand_", "")
        for side in HAND_SIDES:
            for j, name in enumerate(layout.joints):
                act = spec.add_actuator(
                    name=f"{side}_hand_{name}", target=f"{side}_hand_{name}", trntype=mujoco.mjtTrn.mjTRN_JOINT
                )
                act.set_to_position(kp=HAND_KP, kv=HAND_KV)
                act.ctrlrange = [float(layout.lower[j]), float(layout.upper[j])]
                act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    if neck:
        torso = spec.body("torso_link")
        yaw = torso.add_body(name="neck_yaw_link", pos=list(NECK_POS_IN_TORSO), mass=0.1, inertia=[1e-4, 1e-4, 1e-4])
        yaw.add_joint(name=NECK_JOINTS[0], type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1], range=list(NECK_LIMITS[0]),
                      armature=0.001, damping=0.05)  # fmt: skip
        pitch = yaw.add_body(name="neck_pitch_link", pos=[0, 0, 0.03], mass=0.1, inertia=[1e-4, 1e-4, 1e-4])
        pitch.add_joint(name=NECK_JOINTS[1], type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 1, 0], range=list(NECK_LIMITS[1]),
                        armature=0.001, damping=0.05)  # fmt: skip
        g = pitch.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.02, 0.04, 0.015], rgba=[0.1, 0.1, 0.1, 1])
        g.contype, g.conaffinity = 0, 0
        # MuJoCo cameras look along -z with +y up: x_cam = -y_body, y_cam = +z_body -> looks along +x.
        pitch.add_camera(name=NECK_CAMERA, pos=[0.03, 0, 0], xyaxes=[0, -1, 0, 0, 0, 1], fovy=70.0)
        for name in NECK_JOINTS:
            act = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
            act.set_to_position(kp=5.0, kv=0.3)
    return spec, layout
