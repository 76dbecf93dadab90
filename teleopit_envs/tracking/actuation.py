"""Actuation from a policy contract: torque PD as a pure function, and the scene edits it needs.

``torque_pd`` (TWIST2's deploy loop): every physics step

    tau = clip(Kp (q* - q) - Kd qdot, -tau_max, tau_max)

is written to ``ctrl`` of motor actuators (gear 1), with the PD targets ``q*`` held for the control period.
The paper's ``position_actuator`` kind needs no edit: :func:`teleopit_envs.robots.g1_model.build_g1_spec`
already adds those actuators.
"""

from __future__ import annotations

import mujoco
import numpy as np

from teleopit_envs.robots import g1_constants as g1
from teleopit_envs.tracking.contract import Actuation


def pd_torque(
    target_q: np.ndarray, joint_pos: np.ndarray, joint_vel: np.ndarray, kp: np.ndarray, kd: np.ndarray, torque_limit: np.ndarray
) -> np.ndarray:
    """(N, 29) tau = clip(Kp (q* - q) - Kd qdot, -tau_max, tau_max) (zero target velocity)."""
    tau = kp * (target_q - joint_pos) - kd * joint_vel
    return np.clip(tau, -torque_limit, torque_limit)


def apply_actuation(spec: mujoco.MjSpec, actuation: Actuation | None) -> mujoco.MjSpec:
    """Make ``spec``'s 29 body actuators what ``actuation`` needs (in place; ``None``: leave the paper's).

    ``torque_pd``: each actuator on a G1 joint becomes a motor (gain 1, no bias, ``ctrl`` unlimited,
    force range = the contract's torque limit); ``actuation.armature`` (when given) replaces the joints'
    armature. Hands and neck actuators are not touched.
    """
    if actuation is None:
        return spec
    if actuation.armature is not None:
        for name, arm in zip(g1.JOINT_NAMES, actuation.armature):
            spec.joint(name).armature = float(arm)
    if actuation.kind == "position_actuator":
        return spec
    limit = dict(zip(g1.JOINT_NAMES, actuation.torque_limit))
    for act in spec.actuators:
        if act.target not in limit:
            continue
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        act.biastype = mujoco.mjtBias.mjBIAS_NONE
        act.gainprm = [1.0] + [0.0] * 9
        act.biasprm = [0.0] * 10
        act.gear = [1.0, 0, 0, 0, 0, 0]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-float(limit[act.target]), float(limit[act.target])]
    return spec
