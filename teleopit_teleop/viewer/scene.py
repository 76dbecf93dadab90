"""What the meshcat viewer draws, as meshcat commands: the robot (with its hands) and the reference skeleton.

Scene tree (meshcat paths)::

    /meshcat/robot/<body>/g<geom>     the robot's visible geoms (hands included), fixed in their body
    /meshcat/reference/p<i>           a translucent sphere per tracked link of the reference (14)
    /meshcat/reference/b<i>           a translucent bone from each tracked link to its tracked parent

Loading sends the geometry once. :meth:`RobotScene.robot_commands` runs ``mj_kinematics`` on a robot
state row and returns one ``set_transform`` per body whose pose changed by more than ``tol`` since the
last pose sent (a robot lying still costs nothing); :meth:`RobotScene.reference_commands` does the same
for the reference's tracked links (FK of its root and 29 joints on the same model, by
:class:`~teleopit_envs.robots.g1_kinematics.G1Kinematics`). Commands are the
dicts meshcat's ``lower()`` produces, for :meth:`~teleopit_teleop.viewer.server.LocalMeshcatServer.send`.
"""

from __future__ import annotations

import meshcat.geometry as mg
import mujoco
import numpy as np
from meshcat.commands import SetObject
from meshcat.path import Path

from teleopit_envs.robots.g1_kinematics import G1Kinematics
from teleopit_teleop.viewer.geometry import GeomVisual, body_matrices, bone_matrix, model_visuals, rgb_int
from teleopit_teleop.viewer.model import RowToQpos

ROBOT = "/meshcat/robot"
REFERENCE = "/meshcat/reference"
REFERENCE_RGB = 0xFF7F0E
REFERENCE_OPACITY = 0.45


def set_object(path: str, geometry, rgba: np.ndarray | None = None, color: int | None = None, opacity: float = 1.0) -> dict:
    """``SetObject(geometry, MeshPhongMaterial(...), path).lower()``."""
    if rgba is not None:
        color, opacity = rgb_int(rgba), float(rgba[3])
    material = mg.MeshPhongMaterial(color=color if color is not None else 0xAAAAAA, opacity=opacity)
    return SetObject(geometry, material, Path(tuple(p for p in path.split("/") if p))).lower()


def set_transform(path: str, matrix: np.ndarray) -> dict:
    """``SetTransform(matrix, path).lower()`` (column-major 16 floats, as meshcat sends them)."""
    return {"type": "set_transform", "path": path, "matrix": [float(x) for x in np.asarray(matrix).T.reshape(-1)]}


def set_property(path: str, key: str, value) -> dict:
    """``SetProperty(key, value, path).lower()``."""
    return {"type": "set_property", "path": path, "property": key, "value": value}


def tracked_parents(model: mujoco.MjModel, bodies: np.ndarray) -> list[tuple[int, int]]:
    """``(child index, parent index)`` into ``bodies``: each tracked body's nearest tracked ancestor."""
    pos = {int(b): i for i, b in enumerate(bodies)}
    out = []
    for i, b in enumerate(bodies):
        p = int(model.body_parentid[int(b)])
        while p > 0 and p not in pos:
            p = int(model.body_parentid[p])
        if p in pos:
            out.append((i, pos[p]))
    return out


class RobotScene:
    """The viewer model's drawing state (see the module docstring).

    Args:
        model: The viewer model (:func:`~teleopit_teleop.viewer.model.build_viewer_model`).
        hand_joints: Active hand joint names in state-row order.
        tol: A body transform entry must change by more than this to be sent again.
        mesh_cell: Mesh simplification cell (m) for the browser (:func:`~teleopit_teleop.viewer.geometry.cluster_mesh`).
    """

    def __init__(self, model: mujoco.MjModel, hand_joints: tuple[str, ...], tol: float = 1e-4, mesh_cell: float = 0.0) -> None:
        self.model = model
        self.rows = RowToQpos(model, hand_joints)
        self.data = mujoco.MjData(model)
        self.ref_kinematics = G1Kinematics(model)  # the reference's own MjData on the viewer model
        self._ref_qpos = model.qpos0.copy()
        self.tol = tol
        self.visuals: list[GeomVisual] = model_visuals(model, mesh_cell=mesh_cell)
        self.bodies = np.array(sorted({v.body_id for v in self.visuals}), dtype=int)
        self.body_paths = [f"{ROBOT}/{model.body(int(b)).name or f'body{int(b)}'}" for b in self.bodies]
        self.tracked = self.rows.idx.tracked_body_ids
        self.bones = tracked_parents(model, self.tracked)
        self._sent_robot = np.full((len(self.bodies), 4, 4), np.nan)
        self._sent_ref = np.full((len(self.tracked) + len(self.bones), 4, 4), np.nan)
        self.reference_visible = False

    def load_commands(self) -> list[dict]:
        """The geometry, sent once (robot geoms with their local poses, reference spheres and bones)."""
        cmds = []
        names = {int(b): p for b, p in zip(self.bodies, self.body_paths, strict=True)}
        for v in self.visuals:
            path = f"{names[v.body_id]}/g{v.geom_id}"
            cmds.append(set_object(path, v.geometry, rgba=v.rgba))
            cmds.append(set_transform(path, v.local))
        for i in range(len(self.tracked)):
            cmds.append(set_object(f"{REFERENCE}/p{i}", mg.Sphere(0.035), color=REFERENCE_RGB, opacity=REFERENCE_OPACITY))
        for k in range(len(self.bones)):
            cmds.append(set_object(f"{REFERENCE}/b{k}", mg.Cylinder(1.0, 0.012), color=REFERENCE_RGB, opacity=REFERENCE_OPACITY))
        cmds.append(set_property(REFERENCE, "visible", False))  # until the first reference arrives
        self.reference_visible = False
        return cmds

    def _changed(self, new: np.ndarray, sent: np.ndarray, paths: list[str]) -> list[dict]:
        diff = np.abs(new - sent).reshape(len(new), -1).max(axis=1)
        moved = ~(diff <= self.tol)  # NaN (never sent) counts as moved
        sent[moved] = new[moved]
        return [set_transform(paths[i], new[i]) for i in np.flatnonzero(moved)]

    def robot_commands(self, row: np.ndarray) -> list[dict]:
        """``set_transform`` for every robot body that moved, from a robot state row."""
        d = self.data
        self.rows(row, d.qpos)
        mujoco.mj_kinematics(self.model, d)
        return self._changed(body_matrices(d, self.bodies), self._sent_robot, self.body_paths)

    def reference_points(self, row: np.ndarray) -> np.ndarray:
        """(14, 3) world positions of the reference's tracked links (FK of root + 29 joints; hands, neck at rest)."""
        q = self.rows(row, self._ref_qpos, body_only=True)
        pos, _ = self.ref_kinematics.tracked_body_poses(q[:3], q[3:7], q[self.rows.idx.qpos_adr])
        return pos

    def reference_commands(self, row: np.ndarray | None) -> list[dict]:
        """Spheres and bones of the reference skeleton (hidden while there is no reference)."""
        if row is None:
            if self.reference_visible:
                self.reference_visible = False
                return [set_property(REFERENCE, "visible", False)]
            return []
        pts = self.reference_points(row)
        mats = np.tile(np.eye(4), (len(self.tracked) + len(self.bones), 1, 1))
        mats[: len(pts), :3, 3] = pts
        for k, (c, p) in enumerate(self.bones):
            mats[len(pts) + k] = bone_matrix(pts[p], pts[c])
        paths = [f"{REFERENCE}/p{i}" for i in range(len(pts))] + [f"{REFERENCE}/b{k}" for k in range(len(self.bones))]
        cmds = self._changed(mats, self._sent_ref, paths)
        if not self.reference_visible:
            self.reference_visible = True
            cmds.append(set_property(REFERENCE, "visible", True))
        return cmds

    def resend_all(self) -> None:
        """Forget what was sent, so the next update sends every transform (e.g. after a new browser connected)."""
        self._sent_robot[:] = np.nan
        self._sent_ref[:] = np.nan

    def robot_screen_points(self, row: np.ndarray, max_points: int = 20000) -> np.ndarray:
        """(N, 3) world points on the robot's geometry at a state row (mesh vertices, primitive centres), for tests."""
        d = mujoco.MjData(self.model)
        self.rows(row, d.qpos)
        mujoco.mj_kinematics(self.model, d)
        pts = []
        m = self.model
        for v in self.visuals:
            g = v.geom_id
            R, t = d.geom_xmat[g].reshape(3, 3), d.geom_xpos[g]
            if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
                mid = int(m.geom_dataid[g])
                local = m.mesh_vert[m.mesh_vertadr[mid] : m.mesh_vertadr[mid] + m.mesh_vertnum[mid]]
            else:
                local = np.vstack([np.zeros(3), np.diag(m.geom_size[g][[0, 0, 0]]), -np.diag(m.geom_size[g][[0, 0, 0]])])
            pts.append(local @ R.T + t)
        out = np.vstack(pts)
        step = max(1, len(out) // max_points)
        return out[::step]


def camera_commands(position: np.ndarray) -> list[dict]:
    """Put meshcat's default camera at ``position`` (world, z up); it looks at the world origin.

    meshcat's orbit controls always aim at the world origin (a translation of ``/Cameras/default``
    moves the camera, not its aim), so the origin is the view's centre. The camera sits in
    ``/Cameras/default/rotated`` (three.js, y up: ``(x, y, z)`` there is ``(x, -z, y)`` in the world), so
    its position property is ``(p_x, p_z, -p_y)``. Vertical field of view: 75 deg (meshcat's default).
    """
    p = np.asarray(position, float)
    return [set_transform("/Cameras/default", np.eye(4)),
            set_property("/Cameras/default/rotated/<object>", "position", [float(p[0]), float(p[2]), float(-p[1])])]  # fmt: skip
