"""Teleopit's tasks as ``dm_env`` environments, for the DeepMind stack (dm_env agents, Acme, dm_control's viewer).

    >>> from teleopit_envs.dm import load
    >>> env = load("g1track", seed=0, motions="builtin")   # also g1track-nohistory, g1track-norewind, handretarget
    >>> ts = env.reset()
    >>> ts = env.step(env.action_spec().generate_value())
    >>> env.physics.named.data.qpos["left_knee_joint"]      # a dm_control.mujoco.Physics over the simulation

Each runs the Gymnasium env of the same id (:mod:`teleopit_envs.dm.env`), so both APIs give the same
observations and rewards step for step. Needs the ``dmc`` extra (``pip install -e ".[dmc]"``).
See docs/dm_control.md.
"""

from teleopit_envs.dm.env import GymnasiumDmEnv
from teleopit_envs.dm.tasks import TASKS, DmTask, load, task

__all__ = ["TASKS", "DmTask", "GymnasiumDmEnv", "load", "task"]
