"""The G1 model the body retargeter solves on: the bare G1 plus one site per frame task.

Each task's target point is a site ``ik_<task>`` on its body at the mapping's ``robot_offset``
(identity orientation, so the site's frame is the body's); the head task uses a site
``ik_head`` on ``torso_link`` (the G1 has no head body).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from teleopit_envs.body.errors import BodyInputError
from teleopit_envs.body.mapping import SkeletonMapping
from teleopit_envs.robots import g1_constants as g1
from teleopit_envs.robots.g1_model import G1Indices, load_g1_spec

HEAD_SITE_BODY = "torso_link"
HEAD_SITE_POS = (0.0, 0.0, 0.45)


def task_site(name: str) -> str:
    """Site name of task ``name``."""
    return f"ik_{name}"


@dataclass(frozen=True, eq=False)
class IkModel:
    """A compiled G1 with the task sites and the indices the retargeter reads.

    Attributes:
        model: the MjModel (free base, 29 hinge joints, no floor).
        qpos_adr: (29,) qpos address of each joint in model order.
        joint_lower: (29,) lower joint limits (rad).
        joint_upper: (29,) upper joint limits (rad).
        foot_geom_ids: (14,) the foot collision capsules.
        foot_geom_halflen: (14,) capsule half lengths (m).
        foot_geom_radius: (14,) capsule radii (m).
        foot_site_ids: (2,) left / right foot sites.
    """

    model: mujoco.MjModel
    qpos_adr: np.ndarray
    joint_lower: np.ndarray
    joint_upper: np.ndarray
    foot_geom_ids: np.ndarray
    foot_geom_halflen: np.ndarray
    foot_geom_radius: np.ndarray
    foot_site_ids: np.ndarray

    def rest_qpos(self, joints: dict[str, float] | None = None) -> np.ndarray:
        """(nq,) identity root at the origin, joints zero except ``joints`` (clipped to the limits)."""
        q = np.zeros(self.model.nq)
        q[3] = 1.0
        for name, value in (joints or {}).items():
            if name not in g1.JOINT_NAMES:
                raise BodyInputError(f"robot_rest_joints: {name!r} is not a G1 joint; valid: {', '.join(g1.JOINT_NAMES)}")
            i = g1.JOINT_NAMES.index(name)
            q[self.qpos_adr[i]] = np.clip(value, self.joint_lower[i], self.joint_upper[i])
        return q

    def foot_capsule_bottom_z(self, data: mujoco.MjData) -> np.ndarray:
        """(14,) height (m) of each foot capsule's lowest point, from ``data``'s current kinematics.

        A capsule of half length ``h`` and radius ``r`` whose axis has world z-component ``a_z`` reaches
        down to ``z_centre - |a_z| h - r``.
        """
        g = self.foot_geom_ids
        axis_z = np.abs(data.geom_xmat[g, 8])
        return data.geom_xpos[g, 2] - axis_z * self.foot_geom_halflen - self.foot_geom_radius

    def lowest_foot_z(self, data: mujoco.MjData) -> float:
        """Height of the lowest point of the foot capsules (m): the minimum of :meth:`foot_capsule_bottom_z`."""
        return float(np.min(self.foot_capsule_bottom_z(data)))


def build_ik_model(mapping: SkeletonMapping) -> IkModel:
    """Compile the G1 with the sites of ``mapping``'s tasks.

    Raises:
        BodyInputError: a task names a body the G1 does not have.
    """

    spec = load_g1_spec()
    bodies = {b.name for b in spec.bodies}
    tasks = list(mapping.tasks)
    for t in tasks:
        if t.robot not in bodies:
            raise BodyInputError(
                f"{mapping.source}: task {t.name!r}: robot body {t.robot!r} is not in the G1; bodies: {sorted(bodies)}"
            )
        spec.body(t.robot).add_site(name=task_site(t.name), pos=list(t.robot_offset))
    if mapping.head is not None:
        spec.body(HEAD_SITE_BODY).add_site(name=task_site("head"), pos=list(HEAD_SITE_POS))
    model = spec.compile()
    idx = G1Indices.from_model(model)
    geoms = idx.foot_geom_ids
    if np.any(model.geom_type[geoms] != mujoco.mjtGeom.mjGEOM_CAPSULE):
        raise BodyInputError("G1 foot collision geoms are expected to be capsules")
    sites = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, s) for s in ("left_foot", "right_foot")])
    return IkModel(
        model=model,
        qpos_adr=idx.qpos_adr,
        joint_lower=idx.joint_range[:, 0].copy(),
        joint_upper=idx.joint_range[:, 1].copy(),
        foot_geom_ids=geoms,
        foot_geom_halflen=model.geom_size[geoms, 1].copy(),
        foot_geom_radius=model.geom_size[geoms, 0].copy(),
        foot_site_ids=sites,
    )
