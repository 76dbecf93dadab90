"""Load a robot hand (URDF or MJCF) with MjSpec the way a ROS user's tools would.

Mesh files are resolved like ROS does (``package://NAME/...`` -> the model's own folder,
``meshes/...`` relative to the model file, else the file's base name anywhere in the model
folder); geoms whose mesh file is absent are dropped (kinematics stay complete). Fixed
URDF links are kept as bodies (``fusestatic`` off) so fingertip links remain addressable.
Couplings (URDF mimic tags, another URDF's mimic tags, or a config table) are injected as
joint equalities, so this solver, mink and the metrics all see the same hand. One site per
semantic keypoint (``kp_<name>``) is added at its configured body and offset.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from itertools import pairwise
from pathlib import Path

import mujoco
import numpy as np

from teleopit_envs.hands.config import (
    CouplingSpec,
    HandConfig,
    HandConfigError,
    load_hand_config,
    resolve_model_path,
)
from teleopit_envs.hands.coupling import CouplingMap, coupling_from_model
from teleopit_envs.hands.keypoints import KEYPOINT_NAMES


@dataclass(frozen=True)
class HandModel:
    """A compiled robot hand with its keypoint sites and coupling map.

    Attributes:
        config: the hand's config.
        model: compiled MuJoCo model (couplings as joint equalities, ``kp_*`` sites).
        path: model file loaded.
        site_ids: keypoint name -> site id, for the configured keypoints.
        coupling: independent -> full joint map.
    """

    config: HandConfig
    model: mujoco.MjModel
    path: Path
    site_ids: dict[str, int]
    coupling: CouplingMap

    @property
    def name(self) -> str:
        """Hand name."""
        return self.config.name


def _resolve_mesh(file: str, model_file: Path, meshdir: str) -> Path | None:
    folder = model_file.parent
    rel = file
    if rel.startswith("package://"):
        rel = rel.removeprefix("package://").split("/", 1)[-1]
    for cand in (folder / rel, folder / meshdir / rel, Path(rel)):
        if cand.is_file():
            return cand.resolve()
    hits = sorted(folder.rglob(Path(rel).name))
    return hits[0].resolve() if hits else None


def mimic_couplings_from_urdf(urdf: Path) -> list[CouplingSpec]:
    """Mimic tags of a URDF as couplings ``q_j = offset + multiplier · q_src``."""
    root = ET.parse(urdf).getroot()
    out = []
    for joint in root.iter("joint"):
        mimic = joint.find("mimic")
        if mimic is None:
            continue
        out.append(
            CouplingSpec(
                joint=str(joint.get("name")),
                source=str(mimic.get("joint")),
                poly=(float(mimic.get("offset", 0.0)), float(mimic.get("multiplier", 1.0))),
            )
        )
    return out


def _add_couplings(spec: mujoco.MjSpec, couplings: list[CouplingSpec], where: str) -> None:
    joint_names = {j.name for j in spec.joints}
    coupled = {c.joint for c in couplings}
    for eq in list(spec.equalities):  # a config's couplings replace the model's own for a joint
        if eq.type == mujoco.mjtEq.mjEQ_JOINT and eq.name1 in coupled:
            spec.delete(eq)
    for c in couplings:
        for role, name in (("joint", c.joint), ("source", c.source)):
            if name not in joint_names:
                raise HandConfigError(
                    f"{where}: coupling {role} {name!r} is not a joint of the model; valid: {sorted(joint_names)}"
                )
        data = np.zeros(12)
        data[: len(c.poly)] = c.poly
        spec.add_equality(
            type=mujoco.mjtEq.mjEQ_JOINT, name1=c.joint, name2=c.source, data=data,
            objtype=mujoco.mjtObj.mjOBJ_JOINT,
        )  # fmt: skip


def keep_subtree(spec: mujoco.MjSpec, root_name: str, where: str) -> None:
    """Reduce ``spec`` to the subtree of body ``root_name``, welded where it sits at ``qpos0``:
    other branches, the joints of the root and its ancestors, and every actuator, tendon,
    sensor, keyframe and contact pair/exclude (which may name removed elements) are deleted."""
    root = spec.body(root_name)
    if root is None:
        raise HandConfigError(
            f"{where}: root_body {root_name!r} is not a body; valid: {sorted(b.name for b in spec.bodies if b.name)}"
        )
    for group in (spec.actuators, spec.sensors, spec.tendons, spec.keys, spec.excludes, spec.pairs, spec.equalities):
        for item in list(group):
            spec.delete(item)
    chain = [root]
    while chain[-1].parent is not None and chain[-1].parent.name != "world":
        chain.append(chain[-1].parent)
    for body in chain:
        for joint in list(body.joints):
            spec.delete(joint)
    for child, parent in pairwise(chain):
        for other in list(parent.bodies):
            if other.name != child.name:
                spec.delete(other)
    top = chain[-1]
    for other in list(spec.worldbody.bodies):
        if other.name != top.name:
            spec.delete(other)


def build_spec(config: HandConfig, path: Path, meshes: bool = True) -> mujoco.MjSpec:
    """Parse the model file into an MjSpec with meshes resolved, couplings and sites added."""
    spec = mujoco.MjSpec.from_file(str(path))
    spec.compiler.fusestatic = False
    if config.root_body is not None:
        keep_subtree(spec, config.root_body, config.source_file or config.name)
    meshdir = spec.meshdir or spec.compiler.meshdir or ""
    spec.meshdir = ""
    spec.compiler.meshdir = ""
    missing: set[str] = set()
    for mesh in list(spec.meshes):
        found = _resolve_mesh(mesh.file, path, meshdir) if meshes else None
        if found is None:
            missing.add(mesh.name)
            spec.delete(mesh)
        else:
            mesh.file = str(found)
    for geom in list(spec.geoms):
        if geom.type == mujoco.mjtGeom.mjGEOM_MESH and geom.meshname in missing:
            spec.delete(geom)
    if missing:  # bodies whose mass came from dropped mesh geoms: a floor keeps them compilable
        spec.compiler.boundmass = max(spec.compiler.boundmass, 1e-4)
        spec.compiler.boundinertia = max(spec.compiler.boundinertia, 1e-9)
    where = config.source_file or config.name
    if config.coupling == "none":
        for eq in list(spec.equalities):
            spec.delete(eq)
    elif config.coupling == "urdf":
        assert config.coupling_file is not None
        urdf = path.parent / config.coupling_file
        if not urdf.is_file():
            raise HandConfigError(f"{where}: coupling urdf {str(urdf)!r} does not exist")
        _add_couplings(spec, mimic_couplings_from_urdf(urdf), where)
    elif config.coupling == "table":
        _add_couplings(spec, list(config.couplings), where)
    bodies = {b.name: b for b in spec.bodies if b.name}
    for key, point in config.points.items():
        body = bodies.get(point.body)
        if body is None:
            raise HandConfigError(f"{where}: points.{key} names unknown body {point.body!r}; valid bodies: {sorted(bodies)}")
        body.add_site(name=f"kp_{key}", pos=list(point.offset), size=[0.004, 0, 0], rgba=[1, 0, 0, 1])
    return spec


def load_hand(config: HandConfig | str, model_dir: Path | None = None, meshes: bool = False) -> HandModel:
    """Load a hand by config or name.

    Args:
        config: a :class:`HandConfig` or a configured hand name.
        model_dir: the hand-model folder (default ``$TELEOPIT_HAND_MODELS`` or ``<data>/hands``).
        meshes: load mesh geoms (needed for rendering only; kinematics do not use them).

    Returns:
        The compiled :class:`HandModel`.
    """
    if isinstance(config, str):
        config = load_hand_config(config)
    path = resolve_model_path(config.model, model_dir)
    spec = build_spec(config, path, meshes=meshes)
    try:
        model = spec.compile()
    except ValueError as err:
        raise HandConfigError(f"{config.source_file}: model {path} does not compile: {err}") from err
    site_ids = {k: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"kp_{k}") for k in KEYPOINT_NAMES
                if k in config.points}  # fmt: skip
    return HandModel(config=config, model=model, path=path, site_ids=site_ids,
                     coupling=coupling_from_model(model))  # fmt: skip


def farthest_vertex_offset(model: mujoco.MjModel, body: str) -> np.ndarray:
    """A fingertip guess: the body's mesh vertex farthest from its origin, in the body frame.

    Used once to write tip offsets into the configs (needs a model loaded with meshes).
    """
    bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
    best, best_d = np.zeros(3), -1.0
    for g in range(model.ngeom):
        if model.geom_bodyid[g] != bid or model.geom_type[g] != mujoco.mjtGeom.mjGEOM_MESH:
            continue
        mid = model.geom_dataid[g]
        verts = model.mesh_vert[model.mesh_vertadr[mid] : model.mesh_vertadr[mid] + model.mesh_vertnum[mid]]
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, model.geom_quat[g])
        pts = verts @ rot.reshape(3, 3).T + model.geom_pos[g]
        d = np.linalg.norm(pts, axis=1)
        if d.max() > best_d:
            best_d, best = float(d.max()), pts[int(np.argmax(d))]
    return best
