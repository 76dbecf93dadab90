"""Left hands by mirroring a right model's MjSpec (for hands whose data has no left model).

The reflection ``M = diag(1, -1, 1)`` (the model's y axis) maps a right hand onto its mirror
image. Every frame ``(p, R)`` of a body, site or geom in its parent becomes ``(M p, M R M)``,
a proper rotation again, so local coordinates map by ``M`` too (a site offset ``o`` becomes
``M o``). A hinge axis is a pseudo-vector: it becomes ``-M a`` so that the same joint angle
gives the mirrored pose (``q`` keeps its sign; joint ranges and couplings carry over
unchanged); a slide axis becomes ``M a``. In quaternions, ``M R M`` of ``(w, x, y, z)`` is
``(w, -x, y, -z)``. Inertial frames map the same way (principal moments unchanged).

The mirrored model's keypoints in its canonical wrist frame are the right model's with ``z``
negated (``keypoints.mirror_left_to_right`` in wrist-frame coordinates): exactly the relation
between a left and a right human hand, so the left model retargets a left human hand to the
right model's joint angles on the mirrored hand (tested).

Where it is exact: kinematics and primitive geoms. Mesh geoms are dropped (``meshes=False``,
as the retargeter loads every hand): a mirrored mesh needs a negative scale, which MuJoCo
refuses, so rendering a mirrored hand is not done here. Specs with ``frame`` elements are
refused (their compiled poses would be applied twice). A real left hand's joint *signs* are
the vendor's convention (some joints turn the other way on the real part, see docs/hands.md
"Left hands"); this mirror keeps the right's: ``q_left = q_right`` for mirror-image poses.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np

from teleopit_envs.hands.config import HAND_CONFIG_DIR, HandConfig, HandConfigError, load_hand_config, resolve_model_path
from teleopit_envs.hands.coupling import coupling_from_model
from teleopit_envs.hands.keypoints import KEYPOINT_NAMES
from teleopit_envs.hands.model import HandModel, build_spec, load_hand

M = np.diag([1.0, -1.0, 1.0])


def mirror_vec(v: np.ndarray) -> np.ndarray:
    """``M v`` (a point or polar vector)."""
    return np.asarray(v, dtype=float) @ M


def mirror_quat(q: np.ndarray) -> np.ndarray:
    """The quaternion of ``M R M`` for ``R`` = ``q`` (w, x, y, z): ``(w, -x, y, -z)``."""
    w, x, y, z = np.asarray(q, dtype=float)
    return np.array([w, -x, y, -z])


def mirror_spec(spec: mujoco.MjSpec, where: str = "spec") -> mujoco.MjSpec:
    """Mirror ``spec`` in place through ``M`` (see the module docstring) and return it.

    Poses are taken from one compile of the spec (every orientation as a quaternion in its
    parent frame), mirrored and written back as quaternions.

    Raises:
        HandConfigError: the spec has ``frame`` elements, mesh geoms, or a ball / free joint.
    """
    if len(spec.frames):
        raise HandConfigError(f"{where}: mirroring a spec with frame elements is not supported")
    if any(g.type == mujoco.mjtGeom.mjGEOM_MESH for g in spec.geoms):
        raise HandConfigError(f"{where}: mesh geoms cannot be mirrored (negative scale): load without meshes")
    model = spec.compile()
    quat = mujoco.mjtOrientation.mjORIENTATION_QUAT
    for body in spec.bodies:
        i = body.id
        if i == 0:
            continue
        body.pos = mirror_vec(model.body_pos[i])
        body.alt.type = quat
        body.quat = mirror_quat(model.body_quat[i])
        body.explicitinertial = True
        body.mass = float(model.body_mass[i])
        body.ipos = mirror_vec(model.body_ipos[i])
        body.iquat = mirror_quat(model.body_iquat[i])
        body.inertia = np.array(model.body_inertia[i])
        body.fullinertia = np.full(6, np.nan)
    for joint in spec.joints:
        i = joint.id
        jt = model.jnt_type[i]
        if jt == mujoco.mjtJoint.mjJNT_HINGE:
            joint.axis = -mirror_vec(model.jnt_axis[i])
        elif jt == mujoco.mjtJoint.mjJNT_SLIDE:
            joint.axis = mirror_vec(model.jnt_axis[i])
        else:
            raise HandConfigError(f"{where}: joint {joint.name!r}: only hinge and slide joints can be mirrored")
        joint.pos = mirror_vec(model.jnt_pos[i])
    for site in spec.sites:
        i = site.id
        site.pos = mirror_vec(model.site_pos[i])
        site.alt.type = quat
        site.quat = mirror_quat(model.site_quat[i])
        site.fromto = np.full(6, np.nan)
    for geom in spec.geoms:
        i = geom.id
        geom.pos = mirror_vec(model.geom_pos[i])
        geom.alt.type = quat
        geom.quat = mirror_quat(model.geom_quat[i])
        geom.fromto = np.full(6, np.nan)
        geom.size = np.array(model.geom_size[i])
    return spec


def mirrored_config(right: HandConfig) -> HandConfig:
    """The left twin's config: ``<name>_left``, side left, same bodies and offsets (the sites
    mirror with their bodies), ``base_rotation`` conjugated by ``diag(1, 1, -1)``."""
    if right.side != "right":
        raise HandConfigError(f"{right.source_file or right.name}: mirrored_config needs a right hand, got side {right.side!r}")
    name = right.name.removesuffix("_right") + "_left"
    rot = right.base_rotation
    if rot is not None:
        w, x, y, z = rot
        rot = (w, -x, -y, z)
    return replace(right, name=name, side="left", base_rotation=rot,
                   notes=f"mirror image of {right.name} (teleopit_envs.hands.mirror)")  # fmt: skip


def mirrored_hand_spec(right: HandConfig | str, model_dir=None) -> tuple[HandConfig, Path, mujoco.MjSpec]:
    """The left twin's config, the right's model file and the mirrored spec (uncompiled; no meshes).

    Raises:
        HandConfigError: the right hand cannot be mirrored (see :func:`mirror_spec`).
    """
    cfg = load_hand_config(right) if isinstance(right, str) else right
    left = mirrored_config(cfg)
    path = resolve_model_path(cfg.model, model_dir)
    return left, path, mirror_spec(build_spec(cfg, path, meshes=False), cfg.source_file or cfg.name)


def load_mirrored_hand(right: HandConfig | str, model_dir=None) -> HandModel:
    """A left hand built by mirroring a right hand's model (kinematics; no meshes).

    Args:
        right: a right hand's config or configured name (e.g. ``"linkerhand_l6_right"``).
        model_dir: the hand-model folder (default as :func:`~teleopit_envs.hands.model.load_hand`).
    """
    left, path, spec = mirrored_hand_spec(right, model_dir)
    try:
        model = spec.compile()
    except ValueError as err:
        raise HandConfigError(f"{left.source_file}: mirrored model of {path} does not compile: {err}") from err
    site_ids = {k: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"kp_{k}") for k in KEYPOINT_NAMES if k in left.points}
    return HandModel(config=left, model=model, path=path, site_ids=site_ids, coupling=coupling_from_model(model))


def load_hand_or_mirror(name: str, model_dir=None) -> HandModel:
    """A configured hand, or for ``<base>_left`` with no config of its own but a configured
    ``<base>_right``, that right hand mirrored (:func:`load_mirrored_hand`).

    Raises:
        HandConfigError: neither exists (the message lists the configured hands).
    """
    if name.endswith("_left") and not (HAND_CONFIG_DIR / f"{name}.toml").is_file():
        twin = name.removesuffix("_left") + "_right"
        if (HAND_CONFIG_DIR / f"{twin}.toml").is_file():
            return load_mirrored_hand(twin, model_dir)
    return load_hand(name, model_dir)
