"""``ReferenceProcessor``: body-retargeting output -> the reference frame the tracking policy reads.

Between the retargeter (one :class:`~teleopit_envs.body.reference.G1Reference` per operator frame, at
the headset's rate and with its jitter) and the 50 Hz policy:

1. **Timeline.** Poses are kept with their timestamps for ``buffer_s`` (0.5 s) and sampled
   ``delay_s`` behind now (default: one input period, estimated from the arrivals), root position
   and joints by lerp, root orientation by slerp. Past the newest sample the newest one is held
   (no extrapolation).
2. **Alignment.** The operator's world is not the robot's: at MOCAP entry (:meth:`align_to`) the yaw
   and horizontal position of the reference anchor (``torso_link``) are matched to the robot's,

       dpsi = psi(robot anchor) - psi(ref anchor),   o_xy = b_xy - R_z(dpsi) a_xy,   o_z = 0
       p' = R_z(dpsi) p + o,   q' = q_z(dpsi) q

   and kept fixed until the next :meth:`reanchor`/:meth:`reset` (heights stay absolute).
3. **FK and velocities.** The aligned pose goes through the G1's forward kinematics
   (the 14 tracked bodies); joint velocities are finite differences between consecutive samples
   with an EMA ``v <- a v_new + (1 - a) v`` (a = 0.35), body linear/angular velocities finite
   differences of the FK poses with a = 0.25 (the reference implementation's values).
4. **Re-anchoring** on pause/resume (:meth:`reanchor`) and on input gaps longer than ``gap_s``
   (0.15 s): the timeline and the velocity filters restart and the alignment is re-taken from the
   robot's pose at the next :meth:`step`.

The output is a batch-1 :class:`~teleopit_envs.tracking.state.ReferenceFrame`, exactly what
:func:`teleopit_envs.tracking.observations.policy_observation` consumes.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from teleopit_envs.math import quat as qm
from teleopit_envs.robots import g1_constants as g1
from teleopit_envs.robots import g1_kinematics as g1k
from teleopit_envs.tracking.state import ANCHOR_INDEX, ReferenceFrame

LEG_JOINTS = slice(0, 12)  # hips, knees, ankles in the G1 model order


@dataclass(frozen=True)
class ReferenceProcessorConfig:
    """Settings.

    Attributes:
        buffer_s: Timeline length kept (s).
        delay_s: Sampling delay behind now (s); ``None``: one estimated input period.
        joint_vel_ema: EMA weight of a new joint-velocity difference (0.35).
        body_vel_ema: EMA weight of a new body-velocity difference (0.25).
        gap_s: An input gap longer than this re-anchors (s).
    """

    buffer_s: float = 0.5
    delay_s: float | None = None
    joint_vel_ema: float = 0.35
    body_vel_ema: float = 0.25
    gap_s: float = 0.15

    def __post_init__(self) -> None:
        if not self.buffer_s > 0:
            raise ValueError(f"ReferenceProcessorConfig.buffer_s must be > 0, got {self.buffer_s}")
        if self.delay_s is not None and self.delay_s < 0:
            raise ValueError(f"ReferenceProcessorConfig.delay_s must be >= 0 or None, got {self.delay_s}")
        for name in ("joint_vel_ema", "body_vel_ema"):
            if not 0.0 < getattr(self, name) <= 1.0:
                raise ValueError(f"ReferenceProcessorConfig.{name} must be in (0, 1], got {getattr(self, name)}")
        if not self.gap_s > 0:
            raise ValueError(f"ReferenceProcessorConfig.gap_s must be > 0, got {self.gap_s}")


#: One reference pose: root (pelvis) position (3,), orientation (4,) w,x,y,z, joints (29,) (the project's one pose container).
RefPose = g1k.G1Pose


class G1Kinematics(g1k.G1Kinematics):
    """The bare G1's forward kinematics (:mod:`teleopit_envs.robots.g1_kinematics`) of a :class:`RefPose`."""

    def __call__(self, pose: RefPose) -> tuple[np.ndarray, np.ndarray]:
        """(14, 3) tracked-body positions and (14, 4) orientations (w,x,y,z) in the world."""
        return self.tracked_body_poses(pose.root_pos_w, pose.root_quat_w, pose.joint_pos)


class ReferenceProcessor:
    """Timeline, alignment, FK and velocity filters (see the module docstring).

    Example:
        >>> rp = ReferenceProcessor()
        >>> rp.push(t_s, ref.root_pos_w, ref.root_quat_w, ref.joint_pos)
        >>> frame = rp.step(now_s, robot_anchor_pos_w, robot_anchor_quat_w)
    """

    def __init__(self, config: ReferenceProcessorConfig | None = None, kinematics: G1Kinematics | None = None) -> None:
        self.config = config or ReferenceProcessorConfig()
        self.fk = kinematics or G1Kinematics()
        self._times: deque[float] = deque()
        self._poses: deque[RefPose] = deque()
        self._period_s = 1.0 / 72.0
        self.reanchors = 0
        self.gaps = 0
        self.reset()

    # ---------------------------------------------------------------- state
    def reset(self) -> None:
        """Forget everything: timeline, alignment, velocity filters."""
        self._times.clear()
        self._poses.clear()
        self._align: tuple[float, np.ndarray] | None = None  # (dpsi, offset (3,))
        self._need_align = True
        self._clear_filters()

    def _clear_filters(self) -> None:
        self._last: tuple[float, RefPose, np.ndarray, np.ndarray] | None = None
        self._joint_vel = np.zeros(g1.NUM_JOINTS)
        self._lin_vel = np.zeros((len(g1.TRACKED_BODIES), 3))
        self._ang_vel = np.zeros((len(g1.TRACKED_BODIES), 3))
        self.last_pose: RefPose | None = None

    def reanchor(self) -> None:
        """Restart timeline and filters; the alignment is re-taken at the next :meth:`step`."""
        self.reanchors += 1
        last = self._poses[-1] if self._poses else None
        t_last = self._times[-1] if self._times else None
        self._times.clear()
        self._poses.clear()
        if last is not None and t_last is not None:
            self._times.append(t_last)
            self._poses.append(last)
        self._need_align = True
        self._clear_filters()

    @property
    def period_s(self) -> float:
        """Estimated input period (s)."""
        return self._period_s

    @property
    def delay_s(self) -> float:
        """Sampling delay behind now (s)."""
        return self._period_s if self.config.delay_s is None else self.config.delay_s

    @property
    def newest_time_s(self) -> float | None:
        """Timestamp of the newest pushed pose."""
        return self._times[-1] if self._times else None

    # ---------------------------------------------------------------- input
    def push(self, t_s: float, root_pos_w: np.ndarray, root_quat_w: np.ndarray, joint_pos: np.ndarray) -> None:
        """Add one pose at time ``t_s`` (s; the same clock as :meth:`step`'s ``now_s``)."""
        t_s = float(t_s)
        if self._times:
            dt = t_s - self._times[-1]
            if dt <= 0.0:
                return  # out of order or duplicate: keep the timeline monotonic
            if dt > self.config.gap_s:
                self.gaps += 1
                self.reanchor()
                self._times.clear()
                self._poses.clear()
            else:
                self._period_s += 0.05 * (dt - self._period_s)
        pose = RefPose(np.asarray(root_pos_w, float).copy(), qm.normalize(np.asarray(root_quat_w, float)),
                       np.asarray(joint_pos, float).copy())  # fmt: skip
        self._times.append(t_s)
        self._poses.append(pose)
        while len(self._times) > 2 and self._times[-1] - self._times[0] > self.config.buffer_s:
            self._times.popleft()
            self._poses.popleft()

    def sample(self, t_s: float) -> RefPose | None:
        """The raw (unaligned) pose at time ``t_s``: lerp/slerp between neighbours, clamped at the ends."""
        if not self._times:
            return None
        times = self._times
        if t_s <= times[0]:
            return self._poses[0]
        if t_s >= times[-1]:
            return self._poses[-1]
        k = int(np.searchsorted(np.fromiter(times, float, len(times)), t_s, side="right"))
        t0, t1 = times[k - 1], times[k]
        a, b = self._poses[k - 1], self._poses[k]
        w = (t_s - t0) / (t1 - t0)
        return RefPose(
            (1 - w) * a.root_pos_w + w * b.root_pos_w,
            qm.slerp(a.root_quat_w, b.root_quat_w, np.asarray(w)),
            (1 - w) * a.joint_pos + w * b.joint_pos,
        )

    # ---------------------------------------------------------------- alignment
    def align_to(self, robot_anchor_pos_w: np.ndarray, robot_anchor_quat_w: np.ndarray, pose: RefPose) -> None:
        """Fix the yaw/horizontal alignment mapping ``pose``'s anchor onto the robot's anchor."""
        body_pos, body_quat = self.fk(pose)
        a, qa = body_pos[ANCHOR_INDEX], body_quat[ANCHOR_INDEX]
        dpsi = float(qm.yaw(np.asarray(robot_anchor_quat_w)) - qm.yaw(qa))
        rot = qm.from_yaw(dpsi)
        offset = np.asarray(robot_anchor_pos_w, float) - qm.apply(rot, a)
        offset[2] = 0.0
        self._align = (dpsi, offset)
        self._need_align = False

    @property
    def alignment(self) -> tuple[float, np.ndarray] | None:
        """``(dpsi, offset)`` in use, or ``None``."""
        return self._align

    def aligned(self, pose: RefPose) -> RefPose:
        """``pose`` in the robot's world (identity before the first alignment)."""
        if self._align is None:
            return pose
        dpsi, offset = self._align
        rot = qm.from_yaw(dpsi)
        return RefPose(qm.apply(rot, pose.root_pos_w) + offset, qm.multiply(rot, pose.root_quat_w), pose.joint_pos)

    # ---------------------------------------------------------------- output
    def step(
        self,
        now_s: float,
        robot_anchor_pos_w: np.ndarray | None = None,
        robot_anchor_quat_w: np.ndarray | None = None,
        override: RefPose | None = None,
        legs_from: RefPose | None = None,
    ) -> ReferenceFrame | None:
        """The reference frame at ``now_s - delay``.

        Args:
            now_s: Current time (same clock as :meth:`push`).
            robot_anchor_pos_w, robot_anchor_quat_w: The robot's torso pose, used when an alignment is due.
            override: Use this (already aligned) pose instead of the timeline (e.g. a frozen or standing pose).
            legs_from: ARMS mode: legs and root from this (aligned) pose, waist and arms from the operator.

        Returns:
            ``None`` before the first pose.
        """
        if override is not None:
            pose = override
        else:
            raw = self.sample(now_s - self.delay_s)
            if raw is None:
                return None
            if self._need_align and robot_anchor_pos_w is not None and robot_anchor_quat_w is not None:
                self.align_to(robot_anchor_pos_w, robot_anchor_quat_w, raw)
            pose = self.aligned(raw)
            if legs_from is not None:
                joints = pose.joint_pos.copy()
                joints[LEG_JOINTS] = legs_from.joint_pos[LEG_JOINTS]
                pose = RefPose(legs_from.root_pos_w, legs_from.root_quat_w, joints)
        return self._frame(now_s, pose)

    def _frame(self, now_s: float, pose: RefPose) -> ReferenceFrame:
        cfg = self.config
        body_pos, body_quat = self.fk(pose)
        if self._last is not None:
            t0, p0, bp0, bq0 = self._last
            dt = now_s - t0
            if dt > 1e-6:
                aj, ab = cfg.joint_vel_ema, cfg.body_vel_ema
                self._joint_vel = aj * (pose.joint_pos - p0.joint_pos) / dt + (1 - aj) * self._joint_vel
                self._lin_vel = ab * (body_pos - bp0) / dt + (1 - ab) * self._lin_vel
                self._ang_vel = ab * qm.angular_velocity(bq0, body_quat, dt) + (1 - ab) * self._ang_vel
        self._last = (now_s, pose, body_pos, body_quat)
        self.last_pose = pose
        return ReferenceFrame(
            joint_pos=pose.joint_pos[None].copy(), joint_vel=self._joint_vel[None].copy(),
            body_pos_w=body_pos[None], body_quat_w=body_quat[None],
            body_lin_vel_w=self._lin_vel[None].copy(), body_ang_vel_w=self._ang_vel[None].copy(),
        )  # fmt: skip

    def hold(self, now_s: float) -> ReferenceFrame | None:
        """The last output pose again (velocities decay as the pose stands still): PAUSE."""
        if self.last_pose is None:
            return None
        return self._frame(now_s, self.last_pose)


def standing_pose(robot_root_pos_w: np.ndarray, robot_root_quat_w: np.ndarray) -> RefPose:
    """The default pose at the robot's horizontal position and heading, default root height."""
    pos = np.array([robot_root_pos_w[0], robot_root_pos_w[1], g1.DEFAULT_ROOT_HEIGHT])
    return RefPose(pos, qm.from_yaw(float(qm.yaw(np.asarray(robot_root_quat_w)))), g1.default_joint_pos())
