"""The tracking scene: the G1 scene (or the teleop G1 with hands and neck mount) plus a self-collision contact sensor.

``model="twist2-xml"`` loads TWIST2's own MuJoCo G1 (``policies/twist2/model/g1_sim2sim_29dof.xml`` under the
data root, unedited apart from the sensors the env reads: the pelvis gyro and velocimeter) to check a
TWIST2 port against its authors' model. A policy contract's actuation is applied by
:func:`teleopit_envs.tracking.actuation.apply_actuation`.
"""

from __future__ import annotations

import copy
from functools import lru_cache

import mujoco

from teleopit_envs.robots.g1_model import SceneConfig, build_g1_spec
from teleopit_envs.robots.g1_teleop import build_teleop_spec
from teleopit_envs.tracking.actuation import apply_actuation
from teleopit_envs.tracking.contract import robot_xml_path

SELF_CONTACT_SENSOR = "self_contact"
SELF_CONTACT_SLOTS = 4  # the 4 strongest self-contacts, each (found, fx, fy, fz)


def build_tracking_spec(cfg: SceneConfig = SceneConfig(), model: str = "default", actuation=None) -> mujoco.MjSpec:
    """``model``: ``"default"`` (the training G1), ``"with-hands"`` (:mod:`teleopit_envs.robots.g1_teleop`) or
    ``"twist2-xml"`` (TWIST2's model; only ``cfg.timestep`` applies); ``actuation``: a contract's
    :class:`~teleopit_envs.tracking.contract.Actuation` (``None``: the paper's position actuators)."""

    if model == "twist2-xml":
        spec = _twist2_spec(cfg)
    elif model == "default":
        spec = build_g1_spec(cfg)
    elif model == "with-hands":
        spec, _ = build_teleop_spec(scene=cfg)
    else:
        raise ValueError(f"unknown tracking model {model!r}; expected 'default', 'with-hands' or 'twist2-xml'")
    apply_actuation(spec, actuation)
    # found (bit 0) + force (bit 1), reduce = maxforce (2), SELF_CONTACT_SLOTS slots.
    spec.add_sensor(
        name=SELF_CONTACT_SENSOR,
        type=mujoco.mjtSensor.mjSENS_CONTACT,
        objtype=mujoco.mjtObj.mjOBJ_XBODY,
        objname="pelvis",
        reftype=mujoco.mjtObj.mjOBJ_XBODY,
        refname="pelvis",
        intprm=[3, 2, SELF_CONTACT_SLOTS],
    )
    return spec


def _twist2_spec(cfg: SceneConfig) -> mujoco.MjSpec:
    spec = mujoco.MjSpec.from_file(str(robot_xml_path("twist2_g1_sim2sim_29dof")))
    spec.option.timestep = cfg.timestep
    spec.add_sensor(
        name="imu_ang_vel", type=mujoco.mjtSensor.mjSENS_GYRO, objtype=mujoco.mjtObj.mjOBJ_SITE, objname="imu_in_pelvis"
    )
    spec.add_sensor(
        name="imu_lin_vel", type=mujoco.mjtSensor.mjSENS_VELOCIMETER, objtype=mujoco.mjtObj.mjOBJ_SITE, objname="imu_in_pelvis"
    )
    return spec


@lru_cache(maxsize=4)
def _compiled(cfg: SceneConfig, model: str, actuation=None) -> mujoco.MjModel:
    return build_tracking_spec(cfg, model, actuation).compile()


def build_tracking_model(cfg: SceneConfig = SceneConfig(), model: str = "default", actuation=None) -> mujoco.MjModel:
    """A fresh copy of the compiled tracking model (compiled once per process, model and actuation)."""
    return _copy_model(_compiled(cfg, model, actuation))


def _copy_model(model: mujoco.MjModel) -> mujoco.MjModel:
    return copy.deepcopy(model)
