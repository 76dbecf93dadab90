"""Streaming body retargeting: one human frame in, one G1 reference out (mink differential IK).

Per step:

1. Drop a frame with non-finite data on a valid joint (counted in ``stats.dropped_nan``); the
   previous reference is returned. A timestamp gap above ``gap_s`` (or a step back in time)
   resets the low-pass and re-takes the ground offset.
2. Targets per task j (parents first): ``P_root = s_root p_root``,
   ``P_j = P_parent + s_j (p_j - p_parent)``, ``R_j = q_j C_j`` (:mod:`.calibration`).
   A joint flagged invalid holds its last valid pose relative to the human root.
3. Up to ``max_iterations`` mink steps (frame tasks, posture regulariser, joint limits,
   Levenberg-Marquardt damping), warm-started from the previous solution; stop early when
   ``|dq| < tolerance``.
4. Joints clipped to the limits, ground offset and penetration clamp (:mod:`.ground`),
   optional low-pass (:mod:`.filters`).
"""

from __future__ import annotations

from dataclasses import dataclass

import mink
import mujoco
import numpy as np

from teleopit_envs.body.calibration import Calibration, calibrate
from teleopit_envs.body.errors import BodyInputError
from teleopit_envs.body.filters import PoseLowPass
from teleopit_envs.body.frame import HumanFrame
from teleopit_envs.body.ground import GroundCalibrator
from teleopit_envs.body.ik_model import IkModel, build_ik_model, task_site
from teleopit_envs.body.mapping import SkeletonMapping
from teleopit_envs.body.reference import G1Reference
from teleopit_envs.math import quat as qm


@dataclass(frozen=True)
class RetargetConfig:
    """Solver and streaming settings.

    Attributes:
        max_iterations: IK steps per frame (the speed / quality budget).
        tolerance: stop iterating when the step norm |dq| falls below this.
        damping: Levenberg-Marquardt damping of the QP (all dofs).
        posture_cost: weight of the posture regulariser towards the rest pose.
        lowpass_hz: cut-off of the output low-pass; 0 disables it.
        gap_s: an input gap longer than this resets smoothing and ground calibration.
        ground_window: frames used to calibrate the ground offset after a (re)start.
        solver: QP solver name (qpsolvers).
        max_joint_speed: cap on every hinge joint's speed (rad/s) between consecutive frames, as a mink
            ``VelocityLimit`` over the frame's interval (0 disables it; the first frame after a (re)start is
            never capped). Without it, an arm raised overhead sits near a singularity where one frame's
            least-squares step can swing the shoulder yaw from one limit to the other (measured on the
            builtin operator's wave: 194 rad/s).
    """

    max_iterations: int = 4
    tolerance: float = 1e-3
    damping: float = 1e-3
    posture_cost: float = 0.05
    lowpass_hz: float = 0.0
    gap_s: float = 0.15
    ground_window: int = 6
    solver: str = "daqp"
    max_joint_speed: float = 20.0

    def __post_init__(self) -> None:
        if self.max_iterations < 1:
            raise ValueError(f"RetargetConfig.max_iterations must be >= 1, got {self.max_iterations}")
        for name in ("tolerance", "damping", "posture_cost", "lowpass_hz", "max_joint_speed"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"RetargetConfig.{name} must be >= 0, got {getattr(self, name)}")
        if not self.gap_s > 0:
            raise ValueError(f"RetargetConfig.gap_s must be > 0, got {self.gap_s}")
        if self.ground_window < 1:
            raise ValueError(f"RetargetConfig.ground_window must be >= 1, got {self.ground_window}")


@dataclass
class RetargetStats:
    """Counters and running quality figures of a retargeting session."""

    frames_in: int = 0
    frames_out: int = 0
    dropped_nan: int = 0
    resets: int = 0
    held_joints: int = 0
    iterations: int = 0
    keypoint_error_sum: float = 0.0
    keypoint_error_count: int = 0

    @property
    def mean_keypoint_error(self) -> float:
        """Mean distance (m) between the scaled human targets and the robot's task points."""
        return self.keypoint_error_sum / max(self.keypoint_error_count, 1)


def _se3(pos: np.ndarray, quat: np.ndarray) -> mink.SE3:
    return mink.SE3(np.concatenate([quat, pos]))


class BodyRetargeter:
    """Human frames -> G1 references, one call per input frame.

    Example:
        >>> rt = BodyRetargeter(load_mapping("xsens"), human_height=1.78, rest=motion.rest)
        >>> ref = rt.step(motion.frame(0))
    """

    def __init__(
        self,
        mapping: SkeletonMapping,
        human_height: float,
        rest: HumanFrame | None = None,
        config: RetargetConfig = RetargetConfig(),
    ) -> None:
        self.mapping = mapping
        self.config = config
        self.ik: IkModel = build_ik_model(mapping)
        self.calib: Calibration = calibrate(mapping, self.ik, human_height, rest)
        model = self.ik.model
        self._q_rest = self.ik.rest_qpos(mapping.robot_rest_joints)
        self.configuration = mink.Configuration(model, self._q_rest.copy())
        self._tasks = [
            mink.FrameTask(task_site(t.name), "site", position_cost=t.position_weight, orientation_cost=t.orientation_weight)
            for t in self.calib.tasks
        ]
        self._head_task = None
        if mapping.head is not None:
            self._head_task = mink.FrameTask(
                task_site("head"), "site", position_cost=0.0, orientation_cost=mapping.head.orientation_weight
            )
        posture = mink.PostureTask(model, cost=config.posture_cost)
        posture.set_target(self._q_rest)
        self._all_tasks: list = self._tasks + ([self._head_task] if self._head_task else []) + [posture]
        self._limits = [mink.ConfigurationLimit(model)]
        self._speed_limits = self._limits
        if config.max_joint_speed > 0:
            hinges = {model.joint(j).name: config.max_joint_speed for j in range(model.njnt)
                      if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE}  # fmt: skip
            self._speed_limits = self._limits + [mink.VelocityLimit(model, hinges)]
        self._site_ids = np.array(
            [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, task_site(t.name)) for t in self.calib.tasks]
        )
        self._pos_tasks = np.array([t.position_weight > 0 for t in self.calib.tasks])
        self._filter = PoseLowPass(config.lowpass_hz)
        self._ground = GroundCalibrator(config.ground_window)
        self._filter_data = mujoco.MjData(model)
        self.stats = RetargetStats()
        self._joint_index: dict[str, int] | None = None
        self._joint_names: tuple[str, ...] | None = None
        self._last_t: float | None = None
        self._last_ref: G1Reference | None = None
        self._held_rel: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._root_pose: tuple[np.ndarray, np.ndarray] | None = None
        self.last_targets: tuple[np.ndarray, np.ndarray] | None = None

    def reset(self) -> None:
        """Start a new take: warm start from the rest pose, ground and smoothing re-taken."""
        self.configuration.update(self._q_rest.copy())
        self._filter.reset()
        self._ground.reset()
        self._last_t = None
        self._held_rel.clear()
        self._root_pose = None

    # -- inputs -----------------------------------------------------------------------------------
    def _bind(self, frame: HumanFrame) -> dict[str, int]:
        if self._joint_names != frame.joint_names:
            self.mapping.check_joints(frame.joint_names, "HumanFrame")
            self._joint_names = frame.joint_names
            self._joint_index = {n: i for i, n in enumerate(frame.joint_names)}
        assert self._joint_index is not None
        return self._joint_index

    def _joint_pose(
        self, frame: HumanFrame, index: dict[str, int], pos_name: str, rot_name: str
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """World pose of a human joint, or its held pose relative to the root when invalid."""
        ip, ir = index[pos_name], index[rot_name]
        key = f"{pos_name}|{rot_name}"
        root_p, root_q = self._root_pose  # type: ignore[misc]
        if frame.joint_valid[ip] and frame.joint_valid[ir]:
            p, q = frame.joint_pos_w[ip], frame.joint_quat_w[ir]
            self._held_rel[key] = (qm.apply_inverse(root_q, p - root_p), qm.multiply(qm.conjugate(root_q), q))
            return p, q
        self.stats.held_joints += 1
        if key not in self._held_rel:
            return None
        rel_p, rel_q = self._held_rel[key]
        return root_p + qm.apply(root_q, rel_p), qm.multiply(root_q, rel_q)

    def targets(self, frame: HumanFrame) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Task targets of ``frame``: positions (K, 3), orientations (K, 4), known (K,) mask."""
        index = self._bind(frame)
        root = self.calib.tasks[0]
        ir = index[root.human]
        iq = index[root.orientation_joint]
        if frame.joint_valid[ir] and frame.joint_valid[iq]:
            self._root_pose = (frame.joint_pos_w[ir].copy(), frame.joint_quat_w[iq].copy())
        elif self._root_pose is None:
            raise BodyInputError(f"first frame at t={frame.timestamp_s:.3f}s has no valid root joint {root.human!r}")
        k = len(self.calib.tasks)
        pos = np.zeros((k, 3))
        rot = np.tile(np.array([1.0, 0.0, 0.0, 0.0]), (k, 1))
        known = np.zeros(k, dtype=bool)
        human_pos = np.zeros((k, 3))
        s = self.calib.scale
        for j, task in enumerate(self.calib.tasks):
            pose = self._joint_pose(frame, index, task.human, task.orientation_joint)
            if pose is None:
                continue
            human_pos[j] = pose[0]
            parent = self.calib.parent_index[j]
            if parent < 0:
                pos[j] = s[j] * pose[0]
            else:
                pos[j] = pos[parent] + s[j] * (pose[0] - human_pos[parent])
            rot[j] = qm.multiply(pose[1], self.calib.rot_offset_wxyz[j])
            known[j] = True
        return pos, rot, known

    # -- step -------------------------------------------------------------------------------------
    def step(self, frame: HumanFrame) -> G1Reference | None:
        """Retarget one frame.

        Returns:
            The G1 reference; the previous one for a dropped frame (``None`` before the first).
        """
        self.stats.frames_in += 1
        if not frame.is_finite():
            self.stats.dropped_nan += 1
            return self._last_ref
        t = float(frame.timestamp_s)
        dt = 0.0
        if self._last_t is not None:
            dt = t - self._last_t
            if dt > self.config.gap_s or dt <= 0.0:
                self._filter.reset()
                self._ground.reset()
                self.stats.resets += 1
                dt = 0.0
        self._last_t = t

        pos, rot, known = self.targets(frame)
        cfg = self.configuration
        for j, task in enumerate(self._tasks):
            if known[j]:
                task.set_target(_se3(pos[j], rot[j]))
            else:
                task.set_target(cfg.get_transform_frame_to_world(task.frame_name, "site"))
        if self._head_task is not None:
            self._set_head(frame)
        self._solve(dt)

        q = cfg.q.copy()
        qadr = self.ik.qpos_adr
        q[qadr] = np.clip(q[qadr], self.ik.joint_lower, self.ik.joint_upper)
        data = cfg.data
        err = np.linalg.norm(data.site_xpos[self._site_ids] - pos, axis=1)[known & self._pos_tasks]
        if err.size:
            self.stats.keypoint_error_sum += float(err.sum())
            self.stats.keypoint_error_count += int(err.size)
        self.last_targets = (pos, rot)

        root_pos, root_quat, joints = self._filter(q[:3], qm.normalize(q[3:7]), q[qadr], dt)
        if self.config.lowpass_hz > 0:
            fd = self._filter_data
            fd.qpos[:3], fd.qpos[3:7], fd.qpos[qadr] = root_pos, root_quat, joints
            mujoco.mj_kinematics(self.ik.model, fd)
            lowest = self.ik.lowest_foot_z(fd)
        else:
            lowest = self.ik.lowest_foot_z(data)
        dz = self._ground.update(lowest)
        out_pos = root_pos + np.array([0.0, 0.0, dz])
        self._last_ref = G1Reference(root_pos_w=out_pos, root_quat_w=root_quat.copy(), joint_pos=joints.copy(), timestamp_s=t)
        self.stats.frames_out += 1
        return self._last_ref

    def _set_head(self, frame: HumanFrame) -> None:
        head = self.mapping.head
        assert head is not None and self._head_task is not None
        index = self._bind(frame)
        quat = frame.head_quat_w
        if quat is None:
            pose = self._joint_pose(frame, index, head.human, head.orientation_joint)
            quat = None if pose is None else pose[1]
        cfg = self.configuration
        if quat is None:
            self._head_task.set_target(cfg.get_transform_frame_to_world(self._head_task.frame_name, "site"))
            return
        pos = cfg.get_transform_frame_to_world(self._head_task.frame_name, "site").translation()
        self._head_task.set_target(_se3(pos, qm.multiply(quat, self.calib.head_offset_wxyz)))

    def _solve(self, frame_dt: float = 0.0) -> None:
        """``max_iterations`` IK steps; with ``frame_dt > 0`` their joint motion is capped by the speed limit.

        mink's QP solves for the step dq and returns dq / dt, so a step of ``dt = frame_dt / iterations``
        (instead of 1) changes only what the ``VelocityLimit`` allows: dq <= max_joint_speed * dt.
        """
        cfg, c = self.configuration, self.config
        capped = frame_dt > 0.0 and self._speed_limits is not self._limits
        dt = frame_dt / c.max_iterations if capped else 1.0
        limits = self._speed_limits if capped else self._limits
        for _ in range(c.max_iterations):
            vel = mink.solve_ik(cfg, self._all_tasks, dt, solver=c.solver, damping=c.damping, limits=limits)
            cfg.integrate_inplace(vel, dt)
            self.stats.iterations += 1
            if float(np.linalg.norm(vel)) * dt < c.tolerance:
                break
