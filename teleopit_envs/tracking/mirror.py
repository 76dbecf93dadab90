"""Left-right mirror maps of the G1 tracking MDP: joints, actions, bodies, world states and observations.

The mirror is the reflection through the robot's sagittal plane, the x-z plane of the pelvis / anchor frame
(and, for world-frame quantities, of the world): ``S = diag(1, -1, 1)``, ``y -> -y``. Under it

* a polar vector (position, linear velocity, gravity direction) ``v -> S v``: signs (+1, -1, +1);
* an axial vector (angular velocity, rotation vector) ``w -> det(S) S w = -S w``: signs (-1, +1, -1);
* a rotation matrix ``R -> S R S`` (``R'_ij = s_i s_j R_ij``); a quaternion (w, x, y, z) -> (w, -x, y, -z);
  the project's 6-D rotation (``R[:, :2]`` row-major, (r00, r01, r10, r11, r20, r21)) -> signs
  (+1, -1, -1, +1, +1, -1);
* a hinge angle about a local axis ``a`` of a joint whose left and right frames are mirror images (true of
  every G1 joint, checked against the compiled model by the tests) maps to the partner joint with sign
  ``-a^T S a``: +1 for the y (pitch) axes, -1 for the x (roll) and z (yaw) axes. The waist joints are their
  own partners: yaw and roll flip, pitch keeps. The wrists: roll (x) and yaw (z) flip, pitch (y) keeps.
* a per-body quantity moves to the partner body (left_* <-> right_*; pelvis and torso_link stay).

Every map is a *signed permutation* of the last axis, ``y[..., i] = sign[i] * x[..., perm[i]]``, an
involution (``perm[perm] = id``, ``sign[perm] = sign``), so it applies to ``np.ndarray`` and ``torch.Tensor``
of any leading batch shape, and a (L, D) history is mirrored frame by frame by the same call.

Actions are joint-position offsets (PD target = clip(a) * scale + default): ``scale`` is the same for a
joint and its partner and the default pose is itself mirror-symmetric (``mirror_joint_pos(default) ==
default``), so the action map is the joint map. Joint *limits* map into each other exactly for this G1
(``mirror_joint_limits(range) == range``), so no clipping rule is needed.

Example:
    >>> import numpy as np
    >>> from teleopit_envs.tracking import mirror
    >>> obs = np.zeros((4, 10, 167), np.float32)           # a batch of policy histories
    >>> mirror.mirror_policy_obs(obs).shape
    (4, 10, 167)
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np
import torch

from teleopit_envs.math import quat as qm
from teleopit_envs.robots import g1_constants as g1
from teleopit_envs.tracking.observations import CRITIC_TERMS, POLICY_TERMS
from teleopit_envs.tracking.state import ReferenceFrame, RobotState

#: The reflection's diagonal (sagittal plane: y -> -y).
S_DIAG = np.array([1.0, -1.0, 1.0])
POLAR_SIGN = np.array([1.0, -1.0, 1.0])
AXIAL_SIGN = np.array([-1.0, 1.0, -1.0])
QUAT_SIGN = np.array([1.0, -1.0, 1.0, -1.0])  # (w, x, y, z)
#: 6-D = (r00, r01, r10, r11, r20, r21) of R; R' = S R S.
ROT6D_SIGN = np.array([S_DIAG[i] * S_DIAG[j] for i in range(3) for j in range(2)])

#: Each G1 joint's hinge axis in its body frame, as in ``g1_mjlab.xml`` (the tests compare with the model).
JOINT_AXES: dict[str, str] = {
    n: ("y" if ("pitch" in n or "knee" in n or "elbow" in n) else "x" if "roll" in n else "z") for n in g1.JOINT_NAMES
}
_AXIS_SIGN = {"x": -1.0, "y": 1.0, "z": -1.0}  # -a^T S a


def partner_name(name: str) -> str:
    """The mirror partner of a joint or body name (``left_*`` <-> ``right_*``; others are their own)."""
    if name.startswith("left_"):
        return "right_" + name[len("left_") :]
    if name.startswith("right_"):
        return "left_" + name[len("right_") :]
    return name


def _partner_index(names: tuple[str, ...]) -> np.ndarray:
    index = {n: i for i, n in enumerate(names)}
    return np.array([index[partner_name(n)] for n in names], dtype=np.int64)


class SignedPermutation:
    """``y[..., i] = sign[i] * x[..., perm[i]]`` over the last axis, for numpy arrays and torch tensors.

    ``perm`` and ``sign`` are public (int64 / float64 numpy arrays of length ``dim``) so a learner can fold
    them into its own gather or a (dim, dim) matrix (:meth:`matrix`, ``y = x @ M.T``).
    """

    def __init__(self, perm: np.ndarray, sign: np.ndarray, name: str = ""):
        self.perm = np.asarray(perm, dtype=np.int64)
        self.sign = np.asarray(sign, dtype=np.float64)
        self.name = name
        if self.perm.shape != self.sign.shape or self.perm.ndim != 1:
            raise ValueError(f"{name}: perm {self.perm.shape} and sign {self.sign.shape} must be equal 1-D shapes")
        if sorted(self.perm.tolist()) != list(range(len(self.perm))):
            raise ValueError(f"{name}: perm is not a permutation")
        self._torch: dict[tuple[Any, Any], tuple[Any, Any]] = {}

    @property
    def dim(self) -> int:
        return int(self.perm.shape[0])

    def __len__(self) -> int:
        return self.dim

    def __repr__(self) -> str:
        return f"SignedPermutation({self.name!r}, dim={self.dim})"

    def matrix(self) -> np.ndarray:
        """(dim, dim) signed permutation matrix ``M`` with ``mirror(x) = M @ x`` (symmetric and orthogonal)."""
        m = np.zeros((self.dim, self.dim))
        m[np.arange(self.dim), self.perm] = self.sign
        return m

    def is_involution(self) -> bool:
        return bool(np.array_equal(self.perm[self.perm], np.arange(self.dim)) and np.array_equal(self.sign[self.perm], self.sign))

    def __call__(self, x):
        if _is_torch(x):
            key = (x.device, x.dtype)
            if key not in self._torch:
                self._torch[key] = (
                    torch.as_tensor(self.perm, device=x.device),
                    torch.as_tensor(self.sign, dtype=x.dtype, device=x.device),
                )
            perm, sign = self._torch[key]
            if x.shape[-1] != self.dim:
                raise ValueError(f"{self.name}: last axis is {x.shape[-1]}, expected {self.dim}")
            return x.index_select(-1, perm) * sign
        x = np.asarray(x)
        if x.shape[-1] != self.dim:
            raise ValueError(f"{self.name}: last axis is {x.shape[-1]}, expected {self.dim}")
        dtype = x.dtype if np.issubdtype(x.dtype, np.floating) else np.float64
        return x[..., self.perm] * self.sign.astype(dtype)


def _is_torch(x) -> bool:
    return type(x).__module__.split(".")[0] == "torch"


def _tile(perm: np.ndarray, block: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A per-item map (item permutation ``perm``) of items that are each ``len(block)`` signed channels."""
    k = len(block)
    p = (perm[:, None] * k + np.arange(k)[None]).reshape(-1)
    return p, np.tile(block, len(perm))


# ---------------------------------------------------------------------------------------------------------- joints
#: Joint map over the 29 joints in model order (``g1_constants.JOINT_NAMES``).
JOINT_PERM = _partner_index(g1.JOINT_NAMES)
JOINT_SIGN = np.array([_AXIS_SIGN[JOINT_AXES[n]] for n in g1.JOINT_NAMES])
JOINT_MIRROR = SignedPermutation(JOINT_PERM, JOINT_SIGN, "joint")
#: Actions are joint-position offsets from a symmetric default with symmetric scales: the joint map.
ACTION_MIRROR = JOINT_MIRROR

#: Body map over the 14 tracked bodies (``g1_constants.TRACKED_BODIES``).
BODY_PERM = _partner_index(g1.TRACKED_BODIES)


def mirror_joint_pos(q):
    """Mirror joint angles / offsets (..., 29) in model order (also joint velocities, torques, gains' deltas)."""
    return JOINT_MIRROR(q)


mirror_joint_vel = mirror_joint_pos


def mirror_action(a):
    """Mirror raw policy actions (..., 29) (joint-position offsets; = the joint map)."""
    return ACTION_MIRROR(a)


def mirror_joint_limits(limits: np.ndarray) -> np.ndarray:
    """Mirror per-joint intervals (29, 2) [lo, hi]: a flipped joint's interval is its partner's [-hi, -lo]."""
    limits = np.asarray(limits, dtype=np.float64)
    lo, hi = JOINT_MIRROR(limits[..., 0]), JOINT_MIRROR(limits[..., 1])
    return np.stack([np.minimum(lo, hi), np.maximum(lo, hi)], axis=-1)


# ---------------------------------------------------------------------------------------------------------- geometry
def mirror_vector(v):
    """Polar 3-vectors (..., 3): (x, -y, z)."""
    return v * _like(v, POLAR_SIGN)


def mirror_axial(w):
    """Axial 3-vectors (..., 3), e.g. angular velocities: (-x, y, -z)."""
    return w * _like(w, AXIAL_SIGN)


def mirror_quat(q):
    """Quaternions (..., 4) (w, x, y, z) of R -> quaternions of S R S: (w, -x, y, -z)."""
    return q * _like(q, QUAT_SIGN)


def mirror_rot6d(r):
    """The project's 6-D rotations (..., 6) (``R[:, :2]`` row-major) of R -> of S R S."""
    return r * _like(r, ROT6D_SIGN)


def mirror_bodies(x):
    """Per-tracked-body arrays (..., 14, C): the left/right bodies swap (values untouched; combine with a sign map)."""
    return x[..., BODY_PERM, :]


def _like(x, sign: np.ndarray):
    if _is_torch(x):
        return torch.as_tensor(sign, dtype=x.dtype, device=x.device)
    return sign.astype(np.asarray(x).dtype if np.issubdtype(np.asarray(x).dtype, np.floating) else np.float64)


#: The G1 free-base layout: qpos = pelvis pos 3, quat 4, 29 joints; qvel = world lin vel 3, local ang vel 3, 29.
NQ, NV = 7 + g1.NUM_JOINTS, 6 + g1.NUM_JOINTS
QPOS_MIRROR = SignedPermutation(
    np.concatenate([np.arange(7), 7 + JOINT_PERM]), np.concatenate([POLAR_SIGN, QUAT_SIGN, JOINT_SIGN]), "qpos"
)
QVEL_MIRROR = SignedPermutation(
    np.concatenate([np.arange(6), 6 + JOINT_PERM]), np.concatenate([POLAR_SIGN, AXIAL_SIGN, JOINT_SIGN]), "qvel"
)


def mirror_qpos(qpos):
    """A G1 MuJoCo ``qpos`` (..., 36) reflected through the world x-z plane (free base, then joints in model order)."""
    return QPOS_MIRROR(qpos)


def mirror_qvel(qvel):
    """A G1 MuJoCo ``qvel`` (..., 35): world linear velocity polar, the free joint's local angular velocity axial."""
    return QVEL_MIRROR(qvel)


# ---------------------------------------------------------------------------------------------------------- observations
#: How each observation term mirrors (by term name in ``observations.POLICY_TERMS`` / ``CRITIC_TERMS``).
TERM_KINDS: dict[str, str] = {
    "ref_joint_pos": "joint",
    "ref_joint_vel": "joint",
    "joint_pos_rel": "joint",
    "joint_vel": "joint",
    "last_action": "action",
    "ref_anchor_pos_b": "polar",
    "base_lin_vel": "polar",
    "projected_gravity": "polar",
    "ref_anchor_lin_vel_b": "polar",
    "ref_projected_gravity": "polar",
    "base_ang_vel": "axial",
    "ref_anchor_ang_vel_b": "axial",
    "ref_anchor_ori_b": "rot6d",
    "ref_anchor_height": "scalar",
    "robot_body_pos_b": "body_polar",
    "robot_body_ori_b": "body_rot6d",
}


def _term_map(kind: str, size: int) -> tuple[np.ndarray, np.ndarray]:
    ident = lambda block: (np.arange(len(block)), block)
    maps = {
        "joint": lambda: (JOINT_PERM, JOINT_SIGN),
        "action": lambda: (ACTION_MIRROR.perm, ACTION_MIRROR.sign),
        "polar": lambda: ident(POLAR_SIGN),
        "axial": lambda: ident(AXIAL_SIGN),
        "rot6d": lambda: ident(ROT6D_SIGN),
        "scalar": lambda: ident(np.ones(1)),
        "body_polar": lambda: _tile(BODY_PERM, POLAR_SIGN),
        "body_rot6d": lambda: _tile(BODY_PERM, ROT6D_SIGN),
    }
    perm, sign = maps[kind]()
    if len(perm) != size:
        raise ValueError(f"mirror kind {kind!r} has {len(perm)} channels, the term has {size}")
    return perm, sign


def observation_mirror(terms) -> SignedPermutation:
    """The signed permutation of an observation concatenated from ``terms`` ((name, fn, size, noise) tuples).

    Raises:
        KeyError: a term whose mirror rule is unknown (add it to :data:`TERM_KINDS`).
    """
    perms, signs, offset = [], [], 0
    for name, _fn, size, _noise in terms:
        if name not in TERM_KINDS:
            raise KeyError(f"no mirror rule for observation term {name!r}; known: {', '.join(sorted(TERM_KINDS))}")
        p, s = _term_map(TERM_KINDS[name], size)
        perms.append(p + offset)
        signs.append(s)
        offset += size
    return SignedPermutation(np.concatenate(perms), np.concatenate(signs), "obs")


POLICY_MIRROR = observation_mirror(POLICY_TERMS)  # 167
CRITIC_MIRROR = observation_mirror(CRITIC_TERMS)  # 299
POLICY_MIRROR.name, CRITIC_MIRROR.name = "policy", "critic"


def mirror_policy_obs(obs):
    """Mirror actor observations (..., 167); a (..., L, 167) ``policy_history`` is mirrored frame by frame."""
    return POLICY_MIRROR(obs)


def mirror_critic_obs(obs):
    """Mirror critic observations (..., 299); a (..., L, 299) ``critic_history`` is mirrored frame by frame."""
    return CRITIC_MIRROR(obs)


mirror_policy_history = mirror_policy_obs
mirror_critic_history = mirror_critic_obs

#: Observation-dict key -> map (the env's keys; histories have the frame axis before the channel axis).
OBS_KEY_MIRRORS: dict[str, SignedPermutation] = {
    "policy": POLICY_MIRROR,
    "policy_history": POLICY_MIRROR,
    "critic": CRITIC_MIRROR,
    "critic_history": CRITIC_MIRROR,
}


def mirror_obs_dict(obs: dict) -> dict:
    """Mirror every known key of an env observation dict (``policy``, ``critic`` and their histories).

    Raises:
        KeyError: a key with no mirror rule.
    """
    out = {}
    for k, v in obs.items():
        if k not in OBS_KEY_MIRRORS:
            raise KeyError(f"no mirror rule for observation key {k!r}; known: {', '.join(OBS_KEY_MIRRORS)}")
        out[k] = OBS_KEY_MIRRORS[k](v)
    return out


# ---------------------------------------------------------------------------------------------------------- MDP state
def mirror_robot_state(r):
    """A :class:`~teleopit_envs.tracking.state.RobotState` reflected through the world x-z plane (numpy)."""

    return RobotState(
        joint_pos=mirror_joint_pos(r.joint_pos),
        joint_vel=mirror_joint_vel(r.joint_vel),
        body_pos_w=mirror_vector(mirror_bodies(r.body_pos_w)),
        body_quat_w=mirror_quat(mirror_bodies(r.body_quat_w)),
        body_lin_vel_w=mirror_vector(mirror_bodies(r.body_lin_vel_w)),
        body_ang_vel_w=mirror_axial(mirror_bodies(r.body_ang_vel_w)),
        base_lin_vel_b=mirror_vector(r.base_lin_vel_b),
        base_ang_vel_b=mirror_axial(r.base_ang_vel_b),
        pelvis_quat_w=mirror_quat(r.pelvis_quat_w),
        last_action=mirror_action(r.last_action),
        default_joint_pos=mirror_joint_pos(r.default_joint_pos),
    )


def mirror_reference_frame(f):
    """A :class:`~teleopit_envs.tracking.state.ReferenceFrame` reflected through the world x-z plane (numpy)."""

    return ReferenceFrame(
        joint_pos=mirror_joint_pos(f.joint_pos),
        joint_vel=mirror_joint_vel(f.joint_vel),
        body_pos_w=mirror_vector(mirror_bodies(f.body_pos_w)),
        body_quat_w=mirror_quat(mirror_bodies(f.body_quat_w)),
        body_lin_vel_w=mirror_vector(mirror_bodies(f.body_lin_vel_w)),
        body_ang_vel_w=mirror_axial(mirror_bodies(f.body_ang_vel_w)),
    )


# ---------------------------------------------------------------------------------------------------------- the model
def model_asymmetries(model, tol: float = 1e-9) -> dict[str, float]:
    """Where a compiled G1 model departs from its own mirror image, by more than ``tol``.

    Compares every body with its partner (``S p`` / ``S R S`` of the frame, mass, centre of mass, the inertia
    tensor ``S I S`` in the body frame; a body on the plane is its own partner), every hinge's range under the
    joint map, every collision geom with the nearest mirrored geom of the partner body (position, orientation,
    size), and every site. Returns ``{"<kind> <name>": max abs difference}`` for each entry above ``tol``, each
    pair once (named by its left member or the plane body).
    """
    out: dict[str, float] = {}

    def note(key: str, value: float) -> None:
        if value > tol:
            out[key] = float(value)

    def qdiff(a, b) -> float:
        return float(min(np.abs(a - b).max(), np.abs(a + b).max()))

    def inertia(b) -> np.ndarray:
        r = qm.to_matrix(model.body_iquat[b])
        return r @ np.diag(model.body_inertia[b]) @ r.T

    s = np.diag(S_DIAG)
    for b in range(1, model.nbody):
        name = model.body(b).name
        if name.startswith("right_"):
            continue
        o = model.body(partner_name(name)).id
        note(f"body_pos {name}", np.abs(S_DIAG * model.body_pos[b] - model.body_pos[o]).max())
        note(f"body_quat {name}", qdiff(QUAT_SIGN * model.body_quat[b], model.body_quat[o]))
        note(f"body_mass {name}", abs(model.body_mass[b] - model.body_mass[o]))
        note(f"body_ipos {name}", np.abs(S_DIAG * model.body_ipos[b] - model.body_ipos[o]).max())
        note(f"body_inertia {name}", np.abs(s @ inertia(b) @ s - inertia(o)).max())
    for j in range(model.njnt):
        name = model.joint(j).name
        if model.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE or name.startswith("right_"):
            continue
        o = model.joint(partner_name(name)).id
        a = model.jnt_axis[j]
        sign = -float(a @ s @ a)
        lo, hi = sorted(sign * model.jnt_range[j])
        note(f"jnt_range {name}", np.abs(np.array([lo, hi]) - model.jnt_range[o]).max())
        note(f"jnt_axis {name}", np.abs(a - model.jnt_axis[o]).max())
    collide = [g for g in range(model.ngeom) if model.geom_contype[g] or model.geom_conaffinity[g]]
    for g in collide:
        body = model.body(model.geom_bodyid[g]).name
        if body.startswith("right_") or model.geom_bodyid[g] == 0:
            continue
        o_body = model.body(partner_name(body)).id
        cands = [h for h in collide if model.geom_bodyid[h] == o_body and model.geom_type[h] == model.geom_type[g]]
        errs = [
            max(
                np.abs(S_DIAG * model.geom_pos[g] - model.geom_pos[h]).max(),
                qdiff(QUAT_SIGN * model.geom_quat[g], model.geom_quat[h]),
                np.abs(model.geom_size[g] - model.geom_size[h]).max(),
            )
            for h in cands
        ]
        note(f"geom {model.geom(g).name or g}", min(errs) if errs else np.inf)
    for k in range(model.nsite):
        name = model.site(k).name
        if name.startswith("right_"):
            continue
        o = model.site(partner_name(name)).id
        note(
            f"site {name}",
            max(
                np.abs(S_DIAG * model.site_pos[k] - model.site_pos[o]).max(),
                qdiff(QUAT_SIGN * model.site_quat[k], model.site_quat[o]),
            ),
        )
    return out
