"""Load the G1 (menagerie's ``g1_mjlab`` entry) and build the paper's tracking scene in code.

The XML is never edited: :func:`build_g1_spec` loads it as an ``MjSpec`` and adds what the
paper's simulator adds (floor, actuators, armature, collision settings, sensors, solver options).

Collision setup (the reference implementation's ``FULL_COLLISION``, mjlab): every ``*_collision``
capsule collides (MuJoCo's default parent/child filter is the only exclusion, so self-collision
between non-adjacent links is on); the 14 foot capsules get ``condim=3``, ``priority=1`` and
friction 0.6, every other collision geom ``condim=1``. Because the foot geoms win the contact by
priority, their friction is the contact friction: domain randomisation writes it there.
"""

from __future__ import annotations

import hashlib
import warnings
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from teleopit_envs.paths import DataNotFoundError, ensure_menagerie_env
from teleopit_envs.robots import g1_constants as g1

MENAGERIE_ROBOT = "unitree_g1"
MENAGERIE_ENTRY = "g1_mjlab"


@dataclass(frozen=True)
class SceneConfig:
    """Simulator settings of the reference implementation (mjlab's tracking task)."""

    timestep: float = 0.005
    integrator: str = "implicitfast"
    solver: str = "newton"
    iterations: int = 10
    ls_iterations: int = 20
    nconmax: int = 500
    njmax: int = 500
    foot_friction: float = 0.6
    self_collision: bool = True
    floor: bool = True
    actuators: bool = True
    free_base: bool = True
    #: The XML's visual mesh geoms (density 0, no contacts, every body has an explicit inertial): False drops them
    #: and their mesh files, so the model compiles from the XML alone (a training burst on a machine that carries
    #: no meshes). Dynamics are unchanged; only rendering loses the robot's surface.
    visual_meshes: bool = True

    def __post_init__(self) -> None:
        if self.timestep <= 0:
            raise ValueError(f"SceneConfig.timestep must be > 0, got {self.timestep}")
        if self.integrator not in _INTEGRATORS:
            raise ValueError(f"SceneConfig.integrator={self.integrator!r}; valid: {sorted(_INTEGRATORS)}")
        if self.solver not in _SOLVERS:
            raise ValueError(f"SceneConfig.solver={self.solver!r}; valid: {sorted(_SOLVERS)}")


_INTEGRATORS = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}
_SOLVERS = {"pgs": mujoco.mjtSolver.mjSOL_PGS, "cg": mujoco.mjtSolver.mjSOL_CG, "newton": mujoco.mjtSolver.mjSOL_NEWTON}


def g1_xml_path() -> Path:
    """Path of ``g1_mjlab.xml`` (downloaded by ``mujoco_menagerie`` on first use).

    Raises:
        DataNotFoundError: the model is neither local (``MENAGERIE_ROOT``) nor downloadable.
    """
    ensure_menagerie_env()
    try:
        import mujoco_menagerie
    except ImportError as exc:  # pragma: no cover - dependency of the project
        raise DataNotFoundError("the G1 model comes from the 'mujoco-menagerie' package: pip install mujoco-menagerie") from exc
    try:
        return Path(mujoco_menagerie.get(MENAGERIE_ROBOT).xml(MENAGERIE_ENTRY))
    except Exception as exc:
        raise DataNotFoundError(
            f"cannot get the G1 model ({MENAGERIE_ROBOT}/{MENAGERIE_ENTRY}) from mujoco-menagerie: {exc}. "
            "With internet, the first call downloads it; offline, set MENAGERIE_ROOT to a folder holding "
            "unitree_g1/g1_mjlab.xml and assets_mjlab/ (e.g. ../shared/data/menagerie)."
        ) from exc


def xml_sha256(path: Path | None = None) -> str:
    """SHA-256 of the G1 XML file."""
    return hashlib.sha256(Path(path or g1_xml_path()).read_bytes()).hexdigest()


def check_xml_matches_trained(expected_sha256: str) -> bool:
    """Warn (and return False) when the user's g1_mjlab.xml differs from the one a policy was trained on."""
    actual = xml_sha256()
    if expected_sha256 and expected_sha256 != actual:
        warnings.warn(
            f"g1_mjlab.xml SHA-256 {actual[:12]}... differs from the one the policy was trained on "
            f"({expected_sha256[:12]}...): results may differ.",
            stacklevel=2,
        )
        return False
    return True


def load_g1_spec() -> mujoco.MjSpec:
    """The unmodified ``g1_mjlab`` spec."""
    return mujoco.MjSpec.from_file(str(g1_xml_path()))


def drop_visual_meshes(spec: mujoco.MjSpec) -> None:
    """Delete every mesh geom that takes part in no contact, then every mesh no geom uses any more."""
    for geom in list(spec.geoms):
        if geom.type == mujoco.mjtGeom.mjGEOM_MESH and geom.contype == 0 and geom.conaffinity == 0:
            spec.delete(geom)
    used = {g.meshname for g in spec.geoms if g.type == mujoco.mjtGeom.mjGEOM_MESH}
    for mesh in list(spec.meshes):
        if mesh.name not in used:
            spec.delete(mesh)


def build_g1_spec(cfg: SceneConfig = SceneConfig()) -> mujoco.MjSpec:
    """The G1 tracking scene as a spec (callers may add more before compiling)."""
    spec = load_g1_spec()
    if not cfg.visual_meshes:
        drop_visual_meshes(spec)
    spec.modelname = "g1_tracking"
    opt = spec.option
    opt.timestep = cfg.timestep
    opt.integrator = _INTEGRATORS[cfg.integrator]
    opt.solver = _SOLVERS[cfg.solver]
    opt.iterations = cfg.iterations
    opt.ls_iterations = cfg.ls_iterations
    spec.nconmax = cfg.nconmax
    spec.njmax = cfg.njmax

    if not cfg.free_base:
        root = spec.body(g1.ROOT_BODY)
        for j in list(root.joints):
            if j.type == mujoco.mjtJoint.mjJNT_FREE:
                spec.delete(j)
        root.pos = [0.0, 0.0, g1.DEFAULT_ROOT_HEIGHT]

    for geom in spec.geoms:
        if not geom.name.endswith("_collision"):
            continue
        if g1.FOOT_GEOM_PATTERN.match(geom.name):
            geom.condim = 3
            geom.priority = 1
            geom.friction = [cfg.foot_friction, geom.friction[1], geom.friction[2]]
        else:
            geom.condim = 1
        if not cfg.self_collision:
            # Robot geoms collide with the floor only: contype 1 / conaffinity 2 vs floor 2 / 1.
            geom.contype, geom.conaffinity = 1, 2

    for name in g1.JOINT_NAMES:
        spec.joint(name).armature = g1.motor_for(name).armature

    if cfg.actuators:
        kp, kd, effort = g1.kp_array(), g1.kd_array(), g1.effort_limit_array()
        for i, name in enumerate(g1.JOINT_NAMES):
            act = spec.add_actuator(name=name.removesuffix("_joint"), target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
            act.set_to_position(kp=float(kp[i]), kv=float(kd[i]))
            act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.forcerange = [-float(effort[i]), float(effort[i])]
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE

    # Sensors: the XML's pelvis IMU (imu_ang_vel, imu_lin_vel, imu_lin_acc) plus a torso IMU.
    spec.add_sensor(
        name="torso_ang_vel", type=mujoco.mjtSensor.mjSENS_GYRO, objtype=mujoco.mjtObj.mjOBJ_SITE, objname=g1.TORSO_IMU_SITE
    )
    spec.add_sensor(
        name="torso_lin_vel",
        type=mujoco.mjtSensor.mjSENS_VELOCIMETER,
        objtype=mujoco.mjtObj.mjOBJ_SITE,
        objname=g1.TORSO_IMU_SITE,
    )
    spec.add_sensor(
        name="torso_lin_acc",
        type=mujoco.mjtSensor.mjSENS_ACCELEROMETER,
        objtype=mujoco.mjtObj.mjOBJ_SITE,
        objname=g1.TORSO_IMU_SITE,
    )

    if cfg.floor:
        _add_floor(spec)
    return spec


def _add_floor(spec: mujoco.MjSpec) -> None:
    tex = spec.add_texture(
        name="grid",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        rgb1=[0.25, 0.3, 0.35],
        rgb2=[0.35, 0.4, 0.45],
        width=256,
        height=256,
    )
    mat = spec.add_material(name="grid", texrepeat=[8, 8], reflectance=0.0)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex.name
    floor = spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05], material="grid")
    floor.condim = 3
    floor.contype, floor.conaffinity = 2, 1
    spec.worldbody.add_light(
        name="sun", pos=[0, 0, 4], dir=[0, 0, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, castshadow=0
    )


def build_g1_model(cfg: SceneConfig = SceneConfig()) -> mujoco.MjModel:
    """Compile the tracking scene."""
    return build_g1_spec(cfg).compile()


def build_kinematic_model() -> mujoco.MjModel:
    """The bare G1 (no floor, no actuators) for forward kinematics."""
    return load_g1_spec().compile()


@dataclass(frozen=True)
class G1Indices:
    """Name -> index maps of a compiled G1 model, resolved once."""

    qpos_adr: np.ndarray  # (29,) qpos address of each joint in JOINT_NAMES order
    dof_adr: np.ndarray  # (29,)
    actuator_ids: np.ndarray  # (29,) actuator driving each joint (empty without actuators)
    joint_range: np.ndarray  # (29, 2)
    tracked_body_ids: np.ndarray  # (14,)
    anchor_body_id: int
    root_body_id: int
    foot_geom_ids: np.ndarray  # (14,)
    ankle_dof_adr: np.ndarray  # (4,)
    robot_geom_ids: np.ndarray  # collision geoms of the robot
    floor_geom_id: int

    @staticmethod
    def from_model(model: mujoco.MjModel) -> G1Indices:
        def jid(name: str) -> int:
            i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if i < 0:
                raise KeyError(f"joint {name!r} not in model")
            return i

        def bid(name: str) -> int:
            i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
            if i < 0:
                raise KeyError(f"body {name!r} not in model")
            return i

        jids = [jid(n) for n in g1.JOINT_NAMES]
        act = []
        if model.nu:
            by_joint = {int(model.actuator_trnid[a, 0]): a for a in range(model.nu)}
            act = [by_joint[j] for j in jids]
        geom_names = [model.geom(i).name for i in range(model.ngeom)]
        return G1Indices(
            qpos_adr=np.array([model.jnt_qposadr[j] for j in jids]),
            dof_adr=np.array([model.jnt_dofadr[j] for j in jids]),
            actuator_ids=np.array(act, dtype=int),
            joint_range=np.array([model.jnt_range[j] for j in jids]),
            tracked_body_ids=np.array([bid(n) for n in g1.TRACKED_BODIES]),
            anchor_body_id=bid(g1.ANCHOR_BODY),
            root_body_id=bid(g1.ROOT_BODY),
            foot_geom_ids=np.array([i for i, n in enumerate(geom_names) if g1.FOOT_GEOM_PATTERN.match(n)], dtype=int),
            ankle_dof_adr=np.array([model.jnt_dofadr[jid(n)] for n in g1.ANKLE_JOINTS]),
            robot_geom_ids=np.array([i for i, n in enumerate(geom_names) if n.endswith("_collision")]),
            floor_geom_id=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor"),
        )
