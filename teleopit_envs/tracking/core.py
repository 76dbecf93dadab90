"""``TrackingCore``: N G1 simulations stepped together (``mujoco.batch``) and the MDP over them in numpy.

Both the single env (N = 1) and the vector env use this class, so they agree step for step. Every random
draw of simulation i comes from its own generator, in a fixed order, so a vector env seeded
``s, s+1, ...`` reproduces single envs seeded the same way.

Timing: at reset the robot is put at the reference state of frame f (time f / 50 s); each control
step applies the PD targets for ``decimation`` physics steps, advances to frame f + 1 and compares the
robot with the reference there.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import mujoco.batch
import numpy as np

from teleopit_envs.math import quat as qm
from teleopit_envs.motion.clip import MotionClip
from teleopit_envs.robots import g1_constants as g1
from teleopit_envs.robots.g1_kinematics import body_velocity_w
from teleopit_envs.robots.g1_model import G1Indices, SceneConfig
from teleopit_envs.tracking import observations as obs_terms
from teleopit_envs.tracking import randomization as dr
from teleopit_envs.tracking import rewards as rw
from teleopit_envs.tracking.actuation import pd_torque
from teleopit_envs.tracking.config import G1TrackCfg
from teleopit_envs.tracking.motion_library import MotionLibrary
from teleopit_envs.tracking.scene import SELF_CONTACT_SENSOR, SELF_CONTACT_SLOTS, build_tracking_model
from teleopit_envs.tracking.state import ReferenceFrame, RobotState
from teleopit_envs.tracking.terminations import CAUSE_CODES, termination_cause

NOISE_BLOCK = 64  # observation-noise rows drawn per generator call


@dataclass
class StepResult:
    reward: np.ndarray  # (N,)
    terminated: np.ndarray  # (N,) bool
    truncated: np.ndarray  # (N,) bool
    cause: np.ndarray  # (N,) int
    terms: dict[str, np.ndarray]  # per-term weighted rewards (N,)


class TrackingCore:
    """The batched simulation and MDP state."""

    def __init__(self, num_envs: int, cfg: G1TrackCfg, clips: list[MotionClip]):
        self.num_envs = int(num_envs)
        self.cfg = cfg
        self.clips = clips
        self.library = MotionLibrary(clips, fps=1.0 / cfg.control_dt)
        self.model = build_tracking_model(
            SceneConfig(timestep=cfg.physics_dt, visual_meshes=cfg.visual_meshes), cfg.model, cfg.actuation
        )
        self.idx = G1Indices.from_model(self.model)
        # persistent: one MjData per simulation, so the stage computed after a step (mjSTAGE_VEL, which makes
        # positions, velocities and sensors current) is reused by the next step instead of recomputed.
        self.batch = mujoco.batch.Batch(self.model, nsim=self.num_envs, nthread=max(1, cfg.nthread), persistent=True)
        b = self.batch
        self.qpos, self.qvel, self.ctrl = b.bind("qpos"), b.bind("qvel"), b.bind("ctrl")
        self.xpos, self.xquat, self.cvel = b.bind("xpos"), b.bind("xquat"), b.bind("cvel")
        self.subtree_com, self.sensordata, self.qacc = b.bind("subtree_com"), b.bind("sensordata"), b.bind("qacc")
        self._warmstart, self._time = b.bind("qacc_warmstart"), b.bind("time")
        m = self.model
        self._gyro = self._sensor_slice("imu_ang_vel")
        self._velocimeter = self._sensor_slice("imu_lin_vel")
        self._self_contact = self._sensor_slice(SELF_CONTACT_SENSOR)
        self._root_body = self.idx.root_body_id
        self._bodies = self.idx.tracked_body_ids
        self._act = self.idx.actuator_ids
        self._qadr, self._dadr = self.idx.qpos_adr, self.idx.dof_adr
        # A contract's actuation (None: the paper's position actuators); torque_pd recomputes the torques every physics step.
        self.actuation = cfg.actuation
        self.torque_pd = self.actuation is not None and self.actuation.kind == "torque_pd"
        if self.actuation is not None:
            self.scale = np.asarray(self.actuation.action_scale)
            self.nominal_default_q = np.asarray(self.actuation.default_joint_pos)
            self._kp, self._kd = np.asarray(self.actuation.kp), np.asarray(self.actuation.kd)
            self._torque_limit = np.asarray(self.actuation.torque_limit)
        else:
            self.scale = g1.action_scale_array()
            self.nominal_default_q = g1.default_joint_pos()
        self.target_q = np.tile(self.nominal_default_q, (self.num_envs, 1))
        self.soft_lower, self.soft_upper = rw.soft_limits(self.idx.joint_range, cfg.rewards.soft_limit_factor)
        # Randomised model fields, per simulation.
        self._friction = b.expand("geom_friction")
        self._ipos = b.expand("body_ipos")
        self._mass = b.expand("body_mass")
        self._inertia = b.expand("body_inertia")
        feet = self.idx.foot_geom_ids  # (TWIST2's model has sphere feet without the G1 scene's names: none)
        self._nominal_friction = float(m.geom_friction[feet[0], 0]) if len(feet) else float(cfg.randomization.friction[0])
        self._torso = m.body(g1.ANCHOR_BODY).id
        self._pi_bodies = np.array([m.body(n).id for n in cfg.randomization.pseudo_inertia_bodies])
        self._nominal_ipos = m.body_ipos.copy()
        self._nominal_mass = m.body_mass.copy()
        self._nominal_inertia = m.body_inertia.copy()
        # Per-env MDP state.
        n = self.num_envs
        self.rngs = [np.random.default_rng(i) for i in range(n)]
        self.clip = np.zeros(n, dtype=np.int64)
        self.frame = np.zeros(n, dtype=np.int64)
        self.episode_step = np.zeros(n, dtype=np.int64)
        self.action = np.zeros((n, g1.NUM_JOINTS))
        self.last_action = np.zeros((n, g1.NUM_JOINTS))
        self.default_q = np.tile(self.nominal_default_q, (n, 1))
        self.push_countdown = np.zeros(n, dtype=np.int64)
        self.model_draws: list[dr.ModelDraw | None] = [None] * n
        self._cache: tuple[RobotState, ReferenceFrame] | None = None
        self._clean: tuple[RobotState, np.ndarray, np.ndarray] | None = None  # clean observations of _cache's state
        self._rows: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # (ids, clean policy, critic) of those envs
        self._noise_buf = np.zeros((n, NOISE_BLOCK, obs_terms.POLICY_DIM))
        self._noise_used = np.full(n, NOISE_BLOCK, dtype=np.int64)

    # ------------------------------------------------------------------ helpers
    def _sensor_slice(self, name: str) -> slice:
        s = self.model.sensor(name)
        return slice(int(s.adr[0]), int(s.adr[0] + s.dim[0]))

    def seed(self, i: int, seed: int | None) -> None:
        self.rngs[i] = np.random.default_rng(seed)
        self._noise_used[i] = NOISE_BLOCK  # drop buffered draws of the old stream

    @property
    def train(self) -> bool:
        return not self.cfg.eval

    # ------------------------------------------------------------------ state
    def robot_state(self, ids: np.ndarray | None = None) -> RobotState:
        """The measured state of every simulation (or of simulations ``ids``), from the batch's bound fields."""
        rows = (lambda a: a) if ids is None else (lambda a: a[ids])
        bodies = self._bodies
        xpos = np.take(rows(self.xpos), bodies, axis=1)  # (take and integer indexing copy)
        cvel = np.take(rows(self.cvel), bodies, axis=1)
        lin, ang = body_velocity_w(xpos, cvel, rows(self.subtree_com)[:, self._root_body][:, None])
        qpos, qvel, sensors = rows(self.qpos), rows(self.qvel), rows(self.sensordata)
        return RobotState(
            joint_pos=qpos[:, self._qadr],
            joint_vel=qvel[:, self._dadr],
            body_pos_w=xpos,
            body_quat_w=np.take(rows(self.xquat), bodies, axis=1),
            body_lin_vel_w=lin,
            body_ang_vel_w=ang,
            base_lin_vel_b=sensors[:, self._velocimeter].copy(),
            base_ang_vel_b=sensors[:, self._gyro].copy(),
            pelvis_quat_w=qpos[:, 3:7].copy(),
            last_action=rows(self.last_action).copy(),
            default_joint_pos=rows(self.default_q).copy(),
        )

    def reference(self, ids: np.ndarray | None = None) -> ReferenceFrame:
        if ids is None:
            return self.library.frame(self.clip, self.frame)
        return self.library.frame(self.clip[ids], self.frame[ids])

    def time_s(self) -> np.ndarray:
        return self.frame * self.cfg.control_dt

    # ------------------------------------------------------------------ reset
    def reset(
        self, ids: np.ndarray, clip: np.ndarray | None = None, time: np.ndarray | None = None, initial: bool = False
    ) -> None:
        """Reset simulations ``ids`` to the reference state (at ``clip``/``time`` where given, entries < 0 = sample)."""
        ids = np.asarray(ids, dtype=np.int64)
        train, rcfg, dt = self.train, self.cfg.randomization, self.cfg.control_dt
        clips, frames, draws, states = [], [], [], []
        for k, i in enumerate(ids):  # the random draws, per env in the order of its generator's stream
            rng = self.rngs[i]
            c = None if clip is None or clip[k] < 0 else int(clip[k])
            t = None if time is None or time[k] < 0 else float(time[k])
            if c is None:
                c, t_s = self.library.sample_clip_and_time(rng)
                t = t_s if t is None else t
            if c >= self.library.num_clips:
                raise ValueError(f"reset option clip={c} out of range: the env has {self.library.num_clips} clips")
            t = 0.0 if t is None else min(max(t, 0.0), float(self.library.durations[c]))
            draws.append(dr.draw_model(rng, rcfg) if train else None)
            clips.append(c)
            frames.append(int(round(t / dt)))
            states.append(dr.draw_state(rng, self.cfg.reset) if train else None)
            self.episode_step[i] = 0
            self.push_countdown[i] = dr.draw_push_interval(rng, rcfg, dt) if train else 0
            if initial and train and self.cfg.randomize_initial_episode_time:
                self.episode_step[i] = int(rng.integers(0, self.cfg.max_episode_steps))
        if len(ids):
            self._apply_model_draws(ids, draws)
            self._set_reference_states(ids, np.array(clips, dtype=np.int64), np.array(frames, dtype=np.int64), states)
            self.batch.set_const(ids)
            self.batch.forward(ids)
        self._cache = None
        self._rows = None

    def _apply_model_draw(self, i: int, draw: dr.ModelDraw | None) -> None:
        self._apply_model_draws(np.array([i], dtype=np.int64), [draw])

    def _apply_model_draws(self, ids: np.ndarray, draws: list[dr.ModelDraw | None]) -> None:
        """Write the model draws of simulations ``ids`` (None: the nominal model) into their model fields."""
        cfg = self.cfg.randomization
        draws = [dr.nominal_model(cfg, self._nominal_friction) if d is None else d for d in draws]
        for i, d in zip(ids, draws):
            self.model_draws[i] = d
        self._friction[ids[:, None], self.idx.foot_geom_ids, 0] = np.array([[d.foot_friction] for d in draws])
        self._ipos[ids] = self._nominal_ipos
        self._ipos[ids, self._torso] = self._nominal_ipos[self._torso] + np.array([d.torso_com_offset for d in draws])
        self._mass[ids] = self._nominal_mass
        self._inertia[ids] = self._nominal_inertia
        if len(self._pi_bodies):
            # dr.pseudo_inertia's scale, one scalar exp per body as there
            scale = np.array([[float(np.exp(2.0 * a)) for a in d.pseudo_inertia_alpha] for d in draws])
            pi = self._pi_bodies
            self._mass[ids[:, None], pi] = self._nominal_mass[pi] * scale
            self._inertia[ids[:, None], pi] = self._nominal_inertia[pi] * scale[..., None]
        self.default_q[ids] = self.nominal_default_q + np.array([d.default_joint_offset for d in draws])

    def _set_reference_states(self, ids: np.ndarray, c: np.ndarray, f: np.ndarray, states: list[dr.StateDraw | None]) -> None:
        """Put simulations ``ids`` at the reference state of clip ``c`` frame ``f``, perturbed by ``states`` (None: none)."""
        lib = self.library
        f = np.minimum(np.maximum(f, 0), lib.num_frames[c] - 1)
        g = lib.offsets[c] + f
        n = len(ids)
        p = dr.stack_states(states if self.train else [dr.zero_state()] * n)
        q = np.zeros((n, self.model.nq))
        v = np.zeros((n, self.model.nv))
        q[:, :3] = lib.root_pos[g] + p.root_pos
        q[:, 3:7] = dr.perturb_root_quat(lib.root_quat[g], p.root_rpy)
        q[:, self._qadr] = (
            np.clip(lib.joint_pos[g] + p.joint_pos, self.soft_lower, self.soft_upper) if self.train else lib.joint_pos[g]
        )
        v[:, :3] = lib.root_lin_vel[g] + p.root_lin_vel
        v[:, 3:6] = qm.apply_inverse(q[:, 3:7], lib.root_ang_vel[g] + p.root_ang_vel)  # free-joint angular velocity is local
        v[:, self._dadr] = lib.joint_vel[g]
        self.qpos[ids] = q
        self.qvel[ids] = v
        self._warmstart[ids] = 0.0  # solver warm start is state too: clear it so a reset forgets the past
        self._time[ids] = 0.0
        self.ctrl[ids] = 0.0
        if not self.torque_pd:
            self.ctrl[ids[:, None], self._act] = q[:, self._qadr]
        self.target_q[ids] = q[:, self._qadr]
        self.clip[ids], self.frame[ids] = c, f
        self.action[ids] = 0.0
        self.last_action[ids] = 0.0

    # ------------------------------------------------------------------ step
    def step(self, action: np.ndarray) -> StepResult:
        cfg = self.cfg
        action = np.asarray(action, dtype=np.float64).reshape(self.num_envs, g1.NUM_JOINTS)
        self.last_action, self.action = self.action, action.copy()
        self.target_q = g1.action_to_target(action, self.default_q, self.scale, cfg.action_clip)
        if self.torque_pd:
            for _ in range(cfg.decimation):
                self.ctrl[:, self._act] = pd_torque(
                    self.target_q, self.qpos[:, self._qadr], self.qvel[:, self._dadr], self._kp, self._kd, self._torque_limit
                )
                self.batch.step(nstep=1, stage=mujoco.mjtStage.mjSTAGE_VEL)
        else:
            self.ctrl[:, self._act] = self.target_q
            self.batch.step(nstep=cfg.decimation, stage=mujoco.mjtStage.mjSTAGE_VEL)
        self.frame += 1
        self.episode_step += 1
        self._cache = None
        self._rows = None
        robot, ref = self._current()
        terms = self._rewards(robot, ref, action)
        reward = sum(terms.values())
        if cfg.rewards.clip_min is not None:
            reward = np.maximum(reward, cfg.rewards.clip_min)
        cause = termination_cause(robot, ref, cfg.terminations)
        terminated = cause > 0
        truncated = (self.episode_step >= cfg.max_episode_steps) & ~terminated
        cause = np.where(truncated, CAUSE_CODES["time_limit"], cause)
        self._advance_clips(~(terminated | truncated))
        if self.train:
            # Pushes change the root velocity only; the cached observation inputs (joints, sensors, body
            # velocities) are those after the physics step either way.
            self._pushes(~(terminated | truncated))
        return StepResult(reward, terminated, truncated, cause, terms)

    def _rewards(self, robot: RobotState, ref: ReferenceFrame, action: np.ndarray) -> dict[str, np.ndarray]:
        rc = self.cfg.rewards
        dt = self.cfg.control_dt
        errors = rw.tracking_errors(robot, ref)  # = the rw.*_error functions, shared work done once
        kernels = rc.tracking_terms()
        # weight * exp_kernel(e, sigma) * dt of every term in one exp call (the same element-wise operations)
        weight = np.array([[kernels[k].weight] for k in errors])
        sigma2 = np.array([[kernels[k].sigma * kernels[k].sigma] for k in errors])
        weighted = weight * np.exp(-np.stack(list(errors.values())) / sigma2) * dt
        terms = dict(zip(errors, weighted))
        contact = self.sensordata[:, self._self_contact].reshape(self.num_envs, SELF_CONTACT_SLOTS, 4)
        f2 = contact[:, :, 1:] * contact[:, :, 1:]
        force = np.sqrt(f2[..., 0] + f2[..., 1] + f2[..., 2]) * (contact[:, :, 0] > 0)  # = np.linalg.norm(axis=-1)'s sum
        ankle_qacc = self.qacc[:, self.idx.ankle_dof_adr]
        terms["survival"] = np.full(self.num_envs, rc.survival * dt)
        terms["action_rate"] = rc.action_rate * rw.action_rate(action, self.last_action) * dt
        terms["joint_limit"] = rc.joint_limit * rw.joint_limit_violation(robot.joint_pos, self.soft_lower, self.soft_upper) * dt
        terms["self_collision"] = rc.self_collision * rw.self_collision_count(force, rc.self_collision_force_n) * dt
        terms["ankle_acc"] = rc.ankle_acc * rw.ankle_acceleration(ankle_qacc) * dt
        return terms

    def _advance_clips(self, alive: np.ndarray) -> None:
        """A clip that ends mid-episode: sample another and reset the robot to its reference state."""
        ended = np.nonzero(alive & (self.frame >= self.library.last_frame(self.clip)))[0]
        if not len(ended):
            return
        clips, frames, states = [], [], []
        for i in ended:
            rng = self.rngs[i]
            c, t = self.library.sample_clip_and_time(rng)
            clips.append(c)
            frames.append(int(round(t / self.cfg.control_dt)))
            states.append(dr.draw_state(rng, self.cfg.reset) if self.train else None)
        keep = self.action[ended], self.last_action[ended]  # (copies)
        self._set_reference_states(ended, np.array(clips, dtype=np.int64), np.array(frames, dtype=np.int64), states)
        self.action[ended], self.last_action[ended] = keep
        self.batch.forward(ended)
        self._cache = None
        self._rows = None

    def _pushes(self, alive: np.ndarray) -> None:
        self.push_countdown -= 1
        due = np.nonzero(alive & (self.push_countdown <= 0))[0]
        if not len(due):
            return
        lin, ang = [], []
        for i in due:
            rng = self.rngs[i]
            dv, dw = dr.draw_push(rng, self.cfg.randomization)
            lin.append(dv)
            ang.append(dw)
            self.push_countdown[i] = dr.draw_push_interval(rng, self.cfg.randomization, self.cfg.control_dt)
        self.qvel[due, :3] += np.array(lin)
        self.qvel[due, 3:6] += qm.apply_inverse(self.qpos[due, 3:7], np.array(ang))

    # ------------------------------------------------------------------ observations
    def draw_noise(self, ids: np.ndarray | None = None) -> np.ndarray | None:
        """(N, 167) uniform draws in [-1, 1] for envs ``ids`` (default all), each from its own generator.

        Rows of other envs are zero; ``None`` in eval mode.
        """
        if not self.train:
            return None
        ids = np.arange(self.num_envs) if ids is None else np.asarray(ids, dtype=np.int64)
        out = np.zeros((self.num_envs, obs_terms.POLICY_DIM))
        out[ids] = self._noise_rows(ids)
        return out

    def _noise_rows(self, ids: np.ndarray) -> np.ndarray | None:
        """(len(ids), 167): the next noise row of each env ``ids`` (None in eval mode)."""
        if not self.train:
            return None
        # Draws come in blocks of NOISE_BLOCK rows per env (one generator call each), used in order.
        for i in ids[self._noise_used[ids] >= NOISE_BLOCK]:
            self._noise_buf[i] = self.rngs[i].uniform(-1.0, 1.0, (NOISE_BLOCK, obs_terms.POLICY_DIM))
            self._noise_used[i] = 0
        rows = self._noise_buf[ids, self._noise_used[ids]]
        self._noise_used[ids] += 1
        return rows

    def _current(self) -> tuple[RobotState, ReferenceFrame]:
        """State and reference as the policy sees them now (cached until the next step or reset)."""
        if self._cache is None:
            robot, ref = self.robot_state(), self.reference()
            robot.last_action = self.action  # the previous action, as the policy sees it
            self._cache = (robot, ref)
        return self._cache

    def _clean_observations(self) -> tuple[np.ndarray, np.ndarray]:
        """(policy without noise, critic) of the current state, computed once per state."""
        robot, ref = self._current()
        if self._clean is None or self._clean[0] is not robot:
            self._clean = (robot, *obs_terms.clean_observations(robot, ref))
        return self._clean[1], self._clean[2]

    def observations(self, ids: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Actor (noised for envs ``ids``, default all) and critic observations of every env."""
        policy, critic = self._clean_observations()
        return {"policy": obs_terms.add_noise(policy, self.draw_noise(ids), self.cfg.noise), "critic": critic.copy()}

    def noisy_policy_observation(self, ids: np.ndarray | None = None) -> np.ndarray:
        """Another, independently noised, actor observation of the current state (for the history)."""
        policy, _ = self._clean_observations()
        return obs_terms.add_noise(policy, self.draw_noise(ids), self.cfg.noise)

    def _clean_rows(self, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(clean policy, critic) of envs ``ids`` alone: the rows of :meth:`_clean_observations`, computed for those only."""
        if self._rows is None or not np.array_equal(self._rows[0], ids):
            robot, ref = self.robot_state(ids), self.reference(ids)
            robot.last_action = self.action[ids]  # as _current()
            self._rows = (ids.copy(), *obs_terms.clean_observations(robot, ref))
        return self._rows[1], self._rows[2]

    def observation_rows(self, ids: np.ndarray) -> dict[str, np.ndarray]:
        """``observations(ids)``'s rows ``ids`` (len(ids), D), computed for those envs only (after a partial reset)."""
        ids = np.asarray(ids, dtype=np.int64)
        policy, critic = self._clean_rows(ids)
        return {"policy": obs_terms.add_noise(policy, self._noise_rows(ids), self.cfg.noise), "critic": critic.copy()}

    def noisy_policy_rows(self, ids: np.ndarray) -> np.ndarray:
        """``noisy_policy_observation(ids)``'s rows ``ids``, computed for those envs only."""
        ids = np.asarray(ids, dtype=np.int64)
        policy, _ = self._clean_rows(ids)
        return obs_terms.add_noise(policy, self._noise_rows(ids), self.cfg.noise)

    def infos(self, result: StepResult | None = None) -> dict[str, np.ndarray]:
        info = {
            "clip_index": self.clip.copy(),
            "clip_time": self.time_s().astype(np.float64),
            "episode_step": self.episode_step.copy(),
        }
        if result is not None:
            info["termination_cause"] = result.cause.copy()
            for k, v in result.terms.items():
                info[f"reward_{k}"] = np.asarray(v, dtype=np.float64)
        return info
