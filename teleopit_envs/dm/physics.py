"""The ``dm_control.mujoco.Physics`` of each task, over the simulation the Gymnasium env steps.

dm_control's viewer and renderer read ``physics.model`` / ``physics.data`` and call ``mj_forward`` on them;
a :class:`PhysicsBinding` says how those two structs relate to the env's own:

* :class:`HandPhysics` (``Teleopit/HandRetarget-v0``): the Physics wraps the env's own ``MjModel`` and
  ``MjData`` (those of its :class:`~teleopit_envs.hands.kinematics.HandKinematics`): ``physics.model.ptr is
  env.kin.model`` and ``physics.data.ptr is env.kin.data``. The env has no clock, so the binding sets
  ``data.time`` to the frame index over the recording's frame rate (the viewer paces itself by it).
* :class:`BatchPhysics` (the tracking tasks): :class:`~teleopit_envs.tracking.core.TrackingCore` steps a
  persistent ``mujoco.batch.Batch``, which owns its simulations' ``MjData`` and lends one out only by writing
  it into a caller's (``get_data(sim, data)``: state and every derived field of the last call). The Physics
  wraps one ``MjModel`` (the batch's model with simulation 0's randomised fields, ``get_model(0, model)``)
  and one ``MjData`` that the binding rewrites in place after every reset and step, so they keep their
  identity for the env's life (the viewer never sees a new ``data.ptr``). ``data.xfrc_applied`` is an
  input: it is written into the batch's state before each step (dm_control's viewer applies mouse
  perturbations there); nothing else written into ``physics.data`` reaches the simulation.
"""

from __future__ import annotations

from typing import Any, Protocol

import mujoco
import mujoco.batch
from dm_control import mujoco as dm_mujoco
from dm_control.mujoco.wrapper import core as dm_core

from teleopit_envs.hands.env import HandRetargetEnv


class PhysicsBinding(Protocol):
    """A task's Physics and the two moments the dm env tells it about."""

    physics: dm_mujoco.Physics

    def before_step(self) -> None:
        """Called before the Gymnasium env steps."""

    def after(self, reset: bool, observation: dict[str, Any], info: dict[str, Any]) -> None:
        """Called after the Gymnasium env reset (``reset=True``) or stepped, with what it returned."""


def physics_of(data: mujoco.MjData) -> dm_mujoco.Physics:
    """A dm_control Physics over ``data`` (and its ``data.model``) itself, not a copy."""
    return dm_mujoco.Physics(dm_core.MjData(data))


class BatchPhysics:
    """Simulation ``sim`` of a persistent batch as a Physics whose model and data keep their identity."""

    def __init__(self, batch: mujoco.batch.Batch, sim: int = 0):
        if not batch.persistent:
            raise ValueError("BatchPhysics needs a persistent batch (a non-persistent one keeps no MjData per simulation)")
        self.batch, self.sim = batch, int(sim)
        self.model = batch.get_model(self.sim)
        self.data = batch.get_data(self.sim, mujoco.MjData(self.model))
        self._xfrc_applied = batch.bind("xfrc_applied")
        self.physics = physics_of(self.data)
        self.batch.get_data(self.sim, self.data)  # Physics() ran mj_forward on the data: take the batch's fields back

    def before_step(self) -> None:
        self._xfrc_applied[self.sim] = self.data.xfrc_applied

    def after(self, reset: bool, observation: dict[str, Any] | None = None, info: dict[str, Any] | None = None) -> None:
        if reset:  # randomised model fields are drawn at reset only
            self.batch.get_model(self.sim, self.model)
        self.batch.get_data(self.sim, self.data)


class HandPhysics:
    """The hand env's own kinematics model and data as a Physics (see the module docstring)."""

    def __init__(self, env, fps: float = 30.0):
        if not isinstance(env, HandRetargetEnv):
            raise TypeError(f"HandPhysics needs a HandRetargetEnv, got {type(env).__name__}")
        if fps <= 0:
            raise ValueError(f"HandPhysics fps must be > 0, got {fps}")
        self.kin, self.fps = env.kin, float(fps)
        self.physics = physics_of(self.kin.data)

    def before_step(self) -> None:
        pass

    def after(self, reset: bool, observation: dict[str, Any], info: dict[str, Any]) -> None:
        data = self.kin.data
        if reset:  # show the pose the observation reports (a step leaves the action's pose: the env's last kinematics)
            data.qpos[:] = self.kin.coupling.expand(observation["q_prev"].astype(float))
            mujoco.mj_kinematics(self.kin.model, data)
        # info["frame"]: the frame reset starts at, or the frame a step scored (the next one is due)
        data.time = (info["frame"] + (0 if reset else 1)) / self.fps
