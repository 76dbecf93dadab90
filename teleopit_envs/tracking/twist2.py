"""TWIST2's released whole-body tracker (amazon-far/TWIST2, MIT): its observation, as pure numpy functions.

The layout (1432 floats, ``../shared/data/policies/twist2/FACTS.md`` §1.2-1.4), batch N first::

    obs = mimic(tau = (k+1) dt)  (35)  ||  proprio  (92)  ||  history (10 x 127, oldest first)  ||  mimic(tau = k dt)  (35)

* mimic frame (35) of a reference at one time, :func:`mimic_frame`:
  ``[v_xy (2), z (1), roll, pitch (2), yaw rate (1), q_ref (29)]`` with the pelvis linear and angular
  velocity rotated into the reference pelvis frame by the *full* inverse pelvis quaternion
  (``v_b = R(q)^T v_w``), roll = atan2(2(wx + yz), 1 - 2(x^2 + y^2)), pitch = asin(clip(2(wy - zx), -1, 1)),
  joint positions absolute (not minus the default pose);
* proprio (92), :func:`proprio_frame`: ``[0.25 w_b (3), roll, pitch (2), q - q_default (29),
  0.05 qdot (29, ankle entries 4, 5, 10, 11 set to 0), a_prev raw (29)]`` with ``w_b`` the pelvis angular
  velocity in the pelvis frame (MuJoCo free-joint ``qvel[3:6]``, the pelvis gyro here);
* a frame (127) = its mimic frame at (k+1) dt || its proprio; the history holds the 10 frames of the
  decision steps *before* this one, oldest first, first filled with copies of the first frame
  (:func:`initial_history`, :func:`push_frame`).

The reference and the robot come in the containers every MDP term uses
(:class:`~teleopit_envs.tracking.state.ReferenceFrame`, :class:`~teleopit_envs.tracking.state.RobotState`):
the pelvis is body :data:`~teleopit_envs.tracking.state.ROOT_INDEX` of the 14 tracked bodies.

The ONNX graph normalises internally: feed raw values (an ankle-velocity slot's std is 2e-4, hence the zeros).
"""

from __future__ import annotations

import numpy as np

from teleopit_envs.math import quat as qm
from teleopit_envs.tracking.contract import Actuation, PolicyContract, RobotModel
from teleopit_envs.tracking.state import ROOT_INDEX, ReferenceFrame, RobotState

NUM_JOINTS = 29
MIMIC_DIM = 35
PROPRIO_DIM = 92
FRAME_DIM = MIMIC_DIM + PROPRIO_DIM  # 127
HISTORY_LENGTH = 10
OBS_DIM = FRAME_DIM + HISTORY_LENGTH * FRAME_DIM + MIMIC_DIM  # 1432
ANG_VEL_SCALE = 0.25
JOINT_VEL_SCALE = 0.05
#: Joint-velocity entries the policy must see as 0 (left/right ankle pitch and roll, model order).
ZEROED_JOINT_VEL = (4, 5, 10, 11)

#: Slices of the 1432-vector.
CURRENT_MIMIC = slice(0, MIMIC_DIM)
PROPRIO = slice(MIMIC_DIM, FRAME_DIM)
HISTORY = slice(FRAME_DIM, FRAME_DIM + HISTORY_LENGTH * FRAME_DIM)
FUTURE_MIMIC = slice(OBS_DIM - MIMIC_DIM, OBS_DIM)

#: Reference quantities the observation reads (the policy contract's ``reference_quantities``).
REFERENCE_QUANTITIES = ("root_pos_w.z", "root_quat_w", "root_lin_vel_w", "root_ang_vel_w", "joint_pos")


def roll_pitch(quat_wxyz: np.ndarray) -> np.ndarray:
    """(N, 2) roll and pitch of (N, 4) quaternions (w, x, y, z), TWIST2's formulas (ZYX Euler).

    roll = atan2(2(w x + y z), 1 - 2(x^2 + y^2)),  pitch = asin(clip(2(w y - z x), -1, 1)).
    """
    w, x, y, z = (quat_wxyz[..., i] for i in range(4))
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    return np.stack([roll, pitch], axis=-1)


def mimic_frame(ref: ReferenceFrame) -> np.ndarray:
    """(N, 35) TWIST2 mimic frame of the reference (module docstring, FACTS §1.3)."""
    quat = ref.body_quat_w[:, ROOT_INDEX]
    lin_b = qm.apply_inverse(quat, ref.body_lin_vel_w[:, ROOT_INDEX])
    ang_b = qm.apply_inverse(quat, ref.body_ang_vel_w[:, ROOT_INDEX])
    return np.concatenate(
        [lin_b[:, :2], ref.body_pos_w[:, ROOT_INDEX, 2:3], roll_pitch(quat), ang_b[:, 2:3], ref.joint_pos], axis=1
    )


def proprio_frame(robot: RobotState, default_joint_pos: np.ndarray, last_action_raw: np.ndarray) -> np.ndarray:
    """(N, 92) TWIST2 proprioception (module docstring, FACTS §1.2).

    Args:
        robot: measured state; reads the pelvis gyro ``base_ang_vel_b``, ``pelvis_quat_w``, joints.
        default_joint_pos: (29,) or (N, 29) TWIST2's default pose (not ``robot.default_joint_pos``, the paper's).
        last_action_raw: (N, 29) the previous policy output before its clip (zeros at the start).
    """
    joint_vel = robot.joint_vel * JOINT_VEL_SCALE
    joint_vel = joint_vel.copy()
    joint_vel[:, list(ZEROED_JOINT_VEL)] = 0.0
    return np.concatenate(
        [
            ANG_VEL_SCALE * robot.base_ang_vel_b,
            roll_pitch(robot.pelvis_quat_w),
            robot.joint_pos - default_joint_pos,
            joint_vel,
            last_action_raw,
        ],
        axis=1,
    )


def initial_history(frame: np.ndarray, length: int = HISTORY_LENGTH) -> np.ndarray:
    """(N, L, 127): ``length`` copies of the first frame (training's fill after a reset)."""
    return np.repeat(np.asarray(frame)[:, None], length, axis=1)


def push_frame(history: np.ndarray, frame: np.ndarray) -> np.ndarray:
    """Drop the oldest frame of (N, L, 127) ``history`` and append ``frame`` (N, 127) as the newest (last)."""
    return np.concatenate([history[:, 1:], frame[:, None]], axis=1)


def assemble(current_mimic: np.ndarray, proprio: np.ndarray, history: np.ndarray, future_mimic: np.ndarray) -> np.ndarray:
    """(N, 1432) float32 observation from its four parts (history (N, 10, 127) oldest first, current frame excluded)."""
    n = current_mimic.shape[0]
    if history.shape[1:] != (HISTORY_LENGTH, FRAME_DIM):
        raise ValueError(f"TWIST2 history has shape {history.shape}, expected (N, {HISTORY_LENGTH}, {FRAME_DIM})")
    return np.concatenate([current_mimic, proprio, history.reshape(n, -1), future_mimic], axis=1).astype(np.float32)


class Twist2Observation:
    """The one piece of state TWIST2's observation needs: the 10-frame history, per batch row.

    Call :meth:`reset` for rows starting a rollout (their next :meth:`__call__` fills the history with
    its own frame), then once per decision step; :meth:`__call__` returns the observation and
    pushes this step's frame into the history for the next one.

    Example:
        >>> obs_builder = Twist2Observation(num_envs=4, default_joint_pos=TWIST2_DEFAULT_POSE)
        >>> obs = obs_builder(robot, ref_next, ref_now, last_action_raw)   # (4, 1432)
    """

    def __init__(self, num_envs: int, default_joint_pos: np.ndarray, history_length: int = HISTORY_LENGTH):
        if history_length != HISTORY_LENGTH:
            raise ValueError(f"TWIST2's network takes a history of {HISTORY_LENGTH} frames, got history_length={history_length}")
        self.num_envs = int(num_envs)
        self.default_joint_pos = np.asarray(default_joint_pos, dtype=np.float64)
        self.history = np.zeros((self.num_envs, history_length, FRAME_DIM))
        self.fresh = np.ones(self.num_envs, dtype=bool)

    def reset(self, ids: np.ndarray | None = None) -> None:
        """Rows ``ids`` (default all) start over: their next frame fills their history."""
        if ids is None:
            self.fresh[:] = True
        else:
            self.fresh[np.asarray(ids)] = True

    def __call__(
        self, robot: RobotState, ref_current: ReferenceFrame, ref_future: ReferenceFrame, last_action_raw: np.ndarray
    ) -> np.ndarray:
        """(N, 1432).

        Args:
            robot: state now (decision step k).
            ref_current: the reference at tau = (k+1) dt (slots 0-34; the frame stored in the history).
            ref_future: the reference at tau = k dt (slots 1397-1431; training's ``tar_motion_steps_future = [0]``).
            last_action_raw: (N, 29) the previous raw output.
        """
        current = mimic_frame(ref_current)
        frame = np.concatenate([current, proprio_frame(robot, self.default_joint_pos, last_action_raw)], axis=1)
        if self.fresh.any():
            self.history[self.fresh] = initial_history(frame[self.fresh], self.history.shape[1])
            self.fresh[:] = False
        obs = assemble(current, frame[:, MIMIC_DIM:], self.history, mimic_frame(ref_future))
        self.history = push_frame(self.history, frame)
        return obs


# ----------------------------------------------------------------------------- actuation and contracts (FACTS §1.5-1.7)
def _per_joint(legs: tuple[float, ...], waist: tuple[float, ...], arm: tuple[float, ...]) -> tuple[float, ...]:
    """29 values from one leg (6), the waist (3) and one arm (7), the same on both sides."""
    return legs + legs + waist + arm + arm


#: Default pose (rad, model order); shoulder roll +0.4 left, -0.4 right.
DEFAULT_POSE = (
    (-0.2, 0.0, 0.0, 0.4, -0.2, 0.0) * 2
    + (0.0, 0.0, 0.0)
    + (0.0, 0.4, 0.0, 1.2, 0.0, 0.0, 0.0)
    + (0.0, -0.4, 0.0, 1.2, 0.0, 0.0, 0.0)
)
ACTION_SCALE = 0.5
ACTION_CLIP = 10.0  # training: clip_actions 5.0 / action_scale 0.5
KP_TRAIN = _per_joint((100.0, 100.0, 100.0, 150.0, 40.0, 40.0), (150.0,) * 3, (40.0,) * 7)
KD_TRAIN = _per_joint((2.0, 2.0, 2.0, 4.0, 2.0, 2.0), (4.0,) * 3, (5.0,) * 7)
#: Training torque clip = 0.9 x URDF effort.
TORQUE_LIMIT_TRAIN = _per_joint((79.2, 125.1, 79.2, 125.1, 45.0, 45.0), (79.2, 45.0, 45.0), (22.5,) * 5 + (4.5, 4.5))
#: Training armature (Isaac Gym, from the URDF): wrists and waist pitch non-zero, unlike the shipped XML's.
ARMATURE_TRAIN = _per_joint(
    (0.0103, 0.0251, 0.0103, 0.0251, 0.003597, 0.003597), (0.0103, 0.0103, 0.0103), (0.003597,) * 5 + (0.00425, 0.00425)
)
#: TWIST2's MuJoCo sim2sim script: wrist kp 4 / kd 0.2 (the shipped XML has zero wrist armature), clip = kp.
KP_SIM2SIM = _per_joint((100.0, 100.0, 100.0, 150.0, 40.0, 40.0), (150.0,) * 3, (40.0,) * 4 + (4.0,) * 3)
KD_SIM2SIM = _per_joint((2.0, 2.0, 2.0, 4.0, 2.0, 2.0), (4.0,) * 3, (5.0,) * 4 + (0.2,) * 3)
TORQUE_LIMIT_SIM2SIM = _per_joint((100.0, 100.0, 100.0, 150.0, 40.0, 40.0), (150.0,) * 3, (40.0,) * 4 + (4.0,) * 3)
CONTROL_DT = 0.02  # 50 Hz policy
PHYSICS_DT = 0.001  # 1 kHz physics, decimation 20
#: SHA-256 of the source XMLs the contracts below were checked on.
G1_MJLAB_XML_SHA256 = "2e4b62033cf94ef0e8158009108fe114aa4ff5446e1dacd271bd1b94526b102b"
TWIST2_XML_SHA256 = "8e185a84604f2a05eaa6f13efd96bc162a68368b933605fb164e8159cd3593d2"
ONNX_FILE = "policies/twist2/twist2_1017_20k.onnx"  # under the data root; the one TWIST2's sim and real scripts load


def _contract(robot: str, sha: str, kp: tuple, kd: tuple, limit: tuple, armature: tuple | None):
    return PolicyContract(
        observation="twist2",
        obs_dim=OBS_DIM,
        history_length=HISTORY_LENGTH,
        history_order="oldest_first_without_current",
        control_dt=CONTROL_DT,
        physics_dt=PHYSICS_DT,
        actuation=Actuation(
            kind="torque_pd",
            kp=kp,
            kd=kd,
            torque_limit=limit,
            default_joint_pos=DEFAULT_POSE,
            action_scale=(ACTION_SCALE,) * NUM_JOINTS,
            action_clip=ACTION_CLIP,
            armature=armature,
        ),
        robot=RobotModel(robot, sha),
        reference_quantities=REFERENCE_QUANTITIES,
        reference_time_offsets_steps=(1, 0),
        history_fill="first_frame",
        name="twist2",
    )


def contract_g1_mjlab():
    """TWIST2 on our G1 (menagerie ``g1_mjlab``, also its with-hands scene): training gains, torque clip and
    armature (FACTS §1.10-2: the training gains go with the training armature), torque PD at 1 kHz."""
    return _contract("g1_mjlab", G1_MJLAB_XML_SHA256, KP_TRAIN, KD_TRAIN, TORQUE_LIMIT_TRAIN, ARMATURE_TRAIN)


def contract_twist2_xml():
    """TWIST2 on its own MuJoCo model (``g1_sim2sim_29dof.xml``, zero wrist armature): the sim2sim gains and clips."""
    return _contract("twist2_g1_sim2sim_29dof", TWIST2_XML_SHA256, KP_SIM2SIM, KD_SIM2SIM, TORQUE_LIMIT_SIM2SIM, None)
