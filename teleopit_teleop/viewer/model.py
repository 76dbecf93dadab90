"""The viewer's MuJoCo model: the teleop G1 scene with the hands' visual meshes, and the row -> qpos map.

The simulation's model (:func:`teleopit_envs.robots.g1_teleop.build_teleop_spec`) attaches the hands
without their meshes (kinematics and contacts do not need them). The viewer needs them, so it builds
the same spec, loads the hand model once with its meshes (:func:`teleopit_envs.hands.model.load_hand`
``meshes=True``) and copies each visual mesh geom's vertices and faces *from that MjModel* into the
spec (``add_mesh(uservert=..., userface=...)``) as a non-colliding group-2 geom on the same hand body
of each wrist; where the left wrist carries the mirror image of the right model (``HandLayout.left_mirrored``)
its copies are reflected too (vertices and geom pose through ``mirror.M``, faces in reverse order so the
normals stay outward: no negative scale needed). Joints are unchanged, so the viewer model's ``qpos`` is
the simulation's.

A *state row* is what the runtime publishes for the robot and for the reference (the layout of
``/reference/action``): root position 3, root quaternion 4 (w, x, y, z), the 29 body joints, the hands'
active joints (left then right), the 2 neck joints. :class:`RowToQpos` maps one onto ``qpos``; the
hands' passive joints follow the active ones through the hand's coupling polynomials.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from teleopit_envs.hands.mirror import mirror_quat, mirror_vec
from teleopit_envs.hands.model import load_hand
from teleopit_envs.robots import g1_constants as g1
from teleopit_envs.robots.g1_model import G1Indices
from teleopit_envs.robots.g1_teleop import HAND_SIDES, NECK_JOINTS, build_teleop_spec
from teleopit_teleop.errors import TeleopitTeleopError

ROOT_DIM = 7


class ViewerModelError(TeleopitTeleopError, ValueError):
    """A state row does not fit the viewer model."""


def row_dim(num_hand_joints: int) -> int:
    """Length of a state row with ``num_hand_joints`` active hand joints (both hands)."""
    return ROOT_DIM + g1.NUM_JOINTS + num_hand_joints + 2


def build_viewer_model(hand: str | None = "linkerhand_l6_right") -> tuple[mujoco.MjModel, tuple[str, ...]]:
    """The teleop scene plus the hands' visual meshes (see the module docstring).

    Returns:
        The compiled model and the active hand joint names in row order (``left_hand_*`` then ``right_hand_*``).
    """

    spec, layout = build_teleop_spec(hand, neck=True)
    names: tuple[str, ...] = ()
    if hand is not None and layout is not None:
        names = tuple(f"{side}_hand_{j}" for side in HAND_SIDES for j in layout.joints)
        if not layout.stand_in:
            _add_hand_meshes(spec, hand, HAND_SIDES, layout.left_mirrored)
    return spec.compile(), names


def _add_hand_meshes(spec: mujoco.MjSpec, hand: str, sides: tuple[str, ...], left_mirrored: bool = False) -> None:
    hm = load_hand(hand, meshes=True).model
    for side in sides:
        flip = left_mirrored and side == "left"
        for g in range(hm.ngeom):
            if hm.geom_type[g] != mujoco.mjtGeom.mjGEOM_MESH or hm.geom_group[g] > 2:
                continue
            mid = int(hm.geom_dataid[g])
            v0, nv = int(hm.mesh_vertadr[mid]), int(hm.mesh_vertnum[mid])
            f0, nf = int(hm.mesh_faceadr[mid]), int(hm.mesh_facenum[mid])
            vert, face = hm.mesh_vert[v0 : v0 + nv], hm.mesh_face[f0 : f0 + nf]
            pos, quat = hm.geom_pos[g], hm.geom_quat[g]
            if flip:
                vert, face, pos, quat = mirror_vec(vert), face[:, ::-1], mirror_vec(pos), mirror_quat(quat)
            name = f"viewer_{side}_hand_geom{g}"
            spec.add_mesh(name=name, uservert=vert.ravel().tolist(), userface=face.ravel().tolist())
            body = spec.body(f"{side}_hand_{hm.body(int(hm.geom_bodyid[g])).name}")
            rgba = hm.mat_rgba[hm.geom_matid[g]] if hm.geom_matid[g] >= 0 else hm.geom_rgba[g]
            geom = body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=name, pos=pos.tolist(),
                                 quat=quat.tolist(), rgba=[float(x) for x in rgba], group=2)  # fmt: skip
            geom.contype, geom.conaffinity, geom.mass = 0, 0, 0.0


@dataclass(frozen=True)
class HandCoupling:
    """Passive hand joints as polynomials of active ones, in viewer-model ``qpos`` addresses."""

    passive_adr: np.ndarray  # (P,)
    source_adr: np.ndarray  # (P,) qpos address of the active joint each follows
    poly: np.ndarray  # (P, 5): q_p - q0_p = sum_k poly[k] (q_s - q0_s)^k (MuJoCo's joint equality)


def hand_coupling(model: mujoco.MjModel) -> HandCoupling:
    """Every active joint equality ``q1 = poly(q2)`` between two joints of ``model`` (the hands' couplings)."""
    passive, source, poly = [], [], []
    for e in range(model.neq):
        if model.eq_type[e] != mujoco.mjtEq.mjEQ_JOINT or not model.eq_active0[e] or model.eq_obj2id[e] < 0:
            continue
        passive.append(model.jnt_qposadr[model.eq_obj1id[e]])
        source.append(model.jnt_qposadr[model.eq_obj2id[e]])
        poly.append(model.eq_data[e, :5])
    return HandCoupling(np.array(passive, dtype=int), np.array(source, dtype=int), np.array(poly, dtype=float).reshape(-1, 5))


class RowToQpos:
    """Write state rows into a ``qpos`` vector of the viewer model (see the module docstring).

    Args:
        model: The viewer model.
        hand_joints: Active hand joint names in row order.
    """

    def __init__(self, model: mujoco.MjModel, hand_joints: tuple[str, ...]) -> None:
        self.model = model
        self.idx = G1Indices.from_model(model)
        self.hand_adr = np.array([model.jnt_qposadr[model.joint(n).id] for n in hand_joints], dtype=int)
        self.neck_adr = np.array([model.jnt_qposadr[model.joint(n).id] for n in NECK_JOINTS], dtype=int)
        self.coupling = hand_coupling(model)
        self.dim = row_dim(len(self.hand_adr))

    def __call__(self, row: np.ndarray, qpos: np.ndarray, body_only: bool = False) -> np.ndarray:
        """Fill ``qpos`` from ``row`` (``body_only``: root and the 29 joints; hands and neck keep ``qpos0``)."""
        row = np.asarray(row, dtype=float)
        if row.shape != (self.dim,):
            raise ViewerModelError(f"viewer state row has shape {row.shape}, expected ({self.dim},) "
                                   f"(7 root + {g1.NUM_JOINTS} body + {len(self.hand_adr)} hand + 2 neck)")  # fmt: skip
        qpos[:] = self.model.qpos0
        qpos[:ROOT_DIM] = row[:ROOT_DIM]
        norm = np.linalg.norm(qpos[3:7])
        qpos[3:7] = qpos[3:7] / norm if norm > 1e-9 else (1.0, 0.0, 0.0, 0.0)
        j = ROOT_DIM + g1.NUM_JOINTS
        qpos[self.idx.qpos_adr] = row[ROOT_DIM:j]
        if not body_only:
            qpos[self.hand_adr] = row[j : j + len(self.hand_adr)]
            qpos[self.neck_adr] = row[j + len(self.hand_adr) :]
            c = self.coupling
            if len(c.passive_adr):
                q0 = self.model.qpos0
                x = qpos[c.source_adr] - q0[c.source_adr]
                qpos[c.passive_adr] = q0[c.passive_adr] + np.sum(c.poly * x[:, None] ** np.arange(5), axis=1)
        return qpos
