"""``SimRobot``: the G1 in MuJoCo with the paper's PD model, two hands and the neck camera mount.

The body PD is MuJoCo's position actuator (``Kp = armature w^2``, ``Kd = 2 zeta armature w``,
effort-limited, from :mod:`teleopit_envs.robots.g1_constants`) stepped at ``physics_dt`` (5 ms, one
physics step per 200 Hz period). The Kp scale multiplies ``gainprm[0]`` and ``biasprm[1]`` of the body
actuators (damping ``biasprm[2]`` is kept), so ``kp_scale = 0`` is the damping mode. Measured state
uses the tracking env's formulas (:meth:`teleopit_envs.tracking.core.TrackingCore.robot_state`): body
velocities from ``cvel`` moved to the body origin (:func:`teleopit_envs.robots.g1_kinematics.tracked_body_state_w`),
the pelvis gyro ``imu_ang_vel`` and velocimeter ``imu_lin_vel``, all at the state after the step, as the env
reads them (:meth:`SimRobot.step` ends with ``mj_step1``). Pacing to real time is the caller's job (the runtime's robot-link loop).

With a policy contract's ``torque_pd`` actuation (TWIST2) the body actuators are motors instead
(:func:`teleopit_envs.tracking.actuation.apply_actuation`, the contract's armature) and each
:meth:`step` runs ``round(period_s / physics_dt)`` physics steps (5 at 1 kHz), recomputing
``tau = clip(kp_scale Kp (q* - q) - Kd qdot, +-tau_max)`` before each: the same PD the benchmark runs,
with the Kp ramp applied to Kp only (``kp_scale = 0`` is again the damping mode).
"""

from __future__ import annotations

import threading

import mujoco
import numpy as np

from teleopit_envs.robots import g1_constants as g1
from teleopit_envs.robots.g1_kinematics import tracked_body_state_w
from teleopit_envs.robots.g1_model import G1Indices, SceneConfig
from teleopit_envs.robots.g1_teleop import HAND_SIDES, NECK_CAMERA, NECK_JOINTS, build_teleop_spec
from teleopit_envs.tracking.actuation import apply_actuation, pd_torque
from teleopit_teleop.robot.base import JointCommand, RobotLink, RobotMeasurement


class SimRobot(RobotLink):
    """The simulated G1.

    Args:
        hand: Hand config name attached to both wrists (``None``: no hands).
        physics_dt: Physics step (s); ``period_s`` is one step (the paper's position PD).
        actuation: A policy contract's :class:`~teleopit_envs.tracking.contract.Actuation` (``None``: the paper's).
        period_s: The link period with ``torque_pd`` actuation (``period_s / physics_dt`` physics steps per :meth:`step`).
    """

    def __init__(
        self, hand: str | None = "linkerhand_l6_right", physics_dt: float = 0.005, actuation=None, period_s: float = 0.005
    ) -> None:
        self.torque_pd = actuation is not None and actuation.kind == "torque_pd"
        spec, layout = build_teleop_spec(hand, neck=True, scene=SceneConfig(timestep=physics_dt))
        apply_actuation(spec, actuation)
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self.actuation = actuation
        self.physics_dt = physics_dt
        self.substeps = max(1, int(round(period_s / physics_dt))) if self.torque_pd else 1
        self.period_s = physics_dt * self.substeps
        self.hand_layout = layout
        m = self.model
        self.idx = G1Indices.from_model(m)
        self.joint_lower, self.joint_upper = self.idx.joint_range[:, 0].copy(), self.idx.joint_range[:, 1].copy()
        names = [] if layout is None else [f"{s}_hand_{j}" for s in HAND_SIDES for j in layout.joints]
        self.hand_joint_names = tuple(names)
        self.hand_lower = np.tile(layout.lower, 2) if layout else np.zeros(0)
        self.hand_upper = np.tile(layout.upper, 2) if layout else np.zeros(0)
        self._hand_act = np.array([m.actuator(n).id for n in names], dtype=int)
        self._hand_qadr = np.array([m.jnt_qposadr[m.joint(n).id] for n in names], dtype=int)
        self._neck_act = np.array([m.actuator(n).id for n in NECK_JOINTS], dtype=int)
        self._neck_qadr = np.array([m.jnt_qposadr[m.joint(n).id] for n in NECK_JOINTS], dtype=int)
        self._body_act = self.idx.actuator_ids
        self._kp = np.asarray(actuation.kp) if self.torque_pd else g1.kp_array()
        if self.torque_pd:
            self._kd, self._torque_limit = np.asarray(actuation.kd), np.asarray(actuation.torque_limit)
        self.target_q = g1.default_joint_pos()
        self._gyro = self._sensor("imu_ang_vel")
        self._velo = self._sensor("imu_lin_vel")
        self.camera_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, NECK_CAMERA)
        self.lock = threading.Lock()  # held while stepping; a renderer takes it to copy the state
        self.kp_scale = 0.0
        self.reset()

    def _sensor(self, name: str) -> slice:
        s = self.model.sensor(name)
        return slice(int(s.adr[0]), int(s.adr[0] + s.dim[0]))

    def reset(self, root_xy: tuple[float, float] = (0.0, 0.0)) -> None:
        """Standing at the default pose, Kp scale 0 (the runtime ramps it up)."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[:3] = [root_xy[0], root_xy[1], g1.DEFAULT_ROOT_HEIGHT]
        d.qpos[3:7] = [1.0, 0.0, 0.0, 0.0]
        q0 = g1.default_joint_pos()
        d.qpos[self.idx.qpos_adr] = q0
        d.ctrl[self._body_act] = 0.0 if self.torque_pd else q0
        self.target_q = q0.copy()
        if len(self._hand_act):
            d.ctrl[self._hand_act] = self.hand_lower
        self._set_kp(0.0)
        mujoco.mj_forward(m, d)

    def _set_kp(self, scale: float) -> None:
        scale = float(np.clip(scale, 0.0, 1.0))
        self.kp_scale = scale
        if self.torque_pd:
            return  # the torque PD reads kp_scale each physics step
        kp = self._kp * scale
        a = self._body_act
        self.model.actuator_gainprm[a, 0] = kp
        self.model.actuator_biasprm[a, 1] = -kp

    def send(self, command: JointCommand) -> None:
        d = self.data
        self.target_q = np.clip(command.body_q, self.joint_lower, self.joint_upper)
        if not self.torque_pd:
            d.ctrl[self._body_act] = self.target_q
        if len(self._hand_act) and len(command.hand_q) == len(self._hand_act):
            d.ctrl[self._hand_act] = np.clip(command.hand_q, self.hand_lower, self.hand_upper)
        if len(command.neck_q) == 2:
            d.ctrl[self._neck_act] = command.neck_q
        self._set_kp(command.kp_scale)

    def damp(self) -> None:
        self._set_kp(0.0)

    def step(self) -> None:
        """One link period of physics, then the position and velocity stages and their sensors at the new state.

        ``mj_step`` leaves ``xpos``/``xquat``/``cvel``/``sensordata`` describing the state *before* its
        integration; ``mj_step1`` recomputes them for the ``qpos``/``qvel`` it produced (what the tracking env's
        ``batch.step(..., stage=mjSTAGE_VEL)`` does), so :meth:`read` and a renderer see one instant. The
        trajectory is unchanged: the next ``mj_step`` recomputes every stage from ``qpos``/``qvel``.
        """
        m, d = self.model, self.data
        with self.lock:
            if not self.torque_pd:
                mujoco.mj_step(m, d)
            else:
                idx = self.idx
                for _ in range(self.substeps):
                    d.ctrl[self._body_act] = pd_torque(
                        self.target_q,
                        d.qpos[idx.qpos_adr],
                        d.qvel[idx.dof_adr],
                        self._kp * self.kp_scale,
                        self._kd,
                        self._torque_limit,
                    )
                    mujoco.mj_step(m, d)
            mujoco.mj_step1(m, d)

    def read(self) -> RobotMeasurement:
        """The measured state at ``data.time``: joints, root, tracked bodies and IMU all of the same ``qpos``/``qvel``."""
        d = self.data
        with self.lock:
            xpos, xquat, lin, ang = tracked_body_state_w(d, self.idx)
            return RobotMeasurement(
                time_s=float(d.time), joint_pos=d.qpos[self.idx.qpos_adr].copy(), joint_vel=d.qvel[self.idx.dof_adr].copy(),
                hand_pos=d.qpos[self._hand_qadr].copy(), neck_pos=d.qpos[self._neck_qadr].copy(),
                root_pos_w=d.qpos[:3].copy(), root_quat_w=d.qpos[3:7].copy(),
                body_pos_w=xpos, body_quat_w=xquat, body_lin_vel_w=lin, body_ang_vel_w=ang,
                base_ang_vel_b=d.sensordata[self._gyro].copy(), base_lin_vel_b=d.sensordata[self._velo].copy(),
            )  # fmt: skip
