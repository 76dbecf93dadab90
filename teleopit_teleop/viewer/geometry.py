"""MuJoCo geoms -> meshcat objects, and the rigid transforms the viewer sends.

Each visible geom (group 0-2, MuJoCo's default visible groups; the G1's collision capsules are
group 3) becomes one meshcat object under its body's node, with its fixed pose in the body
(``geom_pos``/``geom_quat``, compiled) as the object's transform. Meshes come from the model's own
``mesh_vert``/``mesh_face`` (no files are read); primitives are meshcat's (box, sphere, ellipsoid,
cylinder rotated from meshcat's y axis to MuJoCo's z axis) or, for capsules, a generated triangle mesh.
Planes and height fields are skipped (meshcat draws its own ground grid at z = 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import meshcat.geometry as mg
import mujoco
import numpy as np

VISIBLE_GROUPS = (0, 1, 2)
_T = mujoco.mjtGeom


@dataclass(frozen=True)
class GeomVisual:
    """One drawable geom.

    Attributes:
        geom_id, body_id: Ids in the model.
        local: (4, 4) pose of the geom in its body.
        geometry: The meshcat geometry.
        rgba: (4,) colour.
    """

    geom_id: int
    body_id: int
    local: np.ndarray
    geometry: object
    rgba: np.ndarray


def pose_matrix(pos: np.ndarray, quat: np.ndarray) -> np.ndarray:
    """(4, 4) homogeneous transform from a position and a unit quaternion (w, x, y, z)."""
    w, x, y, z = (float(v) for v in quat)
    out = np.eye(4)
    out[:3, :3] = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]
    out[:3, 3] = pos
    return out


def body_matrices(data: mujoco.MjData, body_ids: np.ndarray) -> np.ndarray:
    """(N, 4, 4) world transforms of bodies from ``xpos`` and ``xmat`` (after ``mj_kinematics``)."""
    out = np.zeros((len(body_ids), 4, 4))
    out[:, :3, :3] = data.xmat[body_ids].reshape(-1, 3, 3)
    out[:, :3, 3] = data.xpos[body_ids]
    out[:, 3, 3] = 1.0
    return out


def capsule_mesh(radius: float, half_length: float, segments: int = 16, rings: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 3) and faces (F, 3) of a capsule along z: a cylinder of ``2 half_length`` with hemispherical caps."""
    profile = []  # (r, z) from the bottom pole to the top pole
    for k in range(rings + 1):
        a = -np.pi / 2 + (np.pi / 2) * k / rings
        profile.append((radius * np.cos(a), -half_length + radius * np.sin(a)))
    for k in range(rings + 1):
        a = (np.pi / 2) * k / rings
        profile.append((radius * np.cos(a), half_length + radius * np.sin(a)))
    phi = 2 * np.pi * np.arange(segments) / segments
    verts = np.array([[r * np.cos(p), r * np.sin(p), z] for r, z in profile for p in phi])
    faces = []
    for i in range(len(profile) - 1):
        for j in range(segments):
            a, b = i * segments + j, i * segments + (j + 1) % segments
            c, d = a + segments, b + segments
            faces += [(a, b, d), (a, d, c)]
    return verts, np.array(faces, dtype=np.uint32)


def cluster_mesh(verts: np.ndarray, faces: np.ndarray, cell: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertex-clustering simplification: vertices in one ``cell``-sized grid cube merge into their mean.

    Faces that collapse (two corners in one cell) and duplicates are dropped. Every output vertex lies
    within ``sqrt(3) cell`` of an input vertex and vice versa. ``cell <= 0`` returns the input.
    """
    verts, faces = np.asarray(verts, float), np.asarray(faces, dtype=np.int64)
    if cell <= 0 or len(verts) == 0:
        return verts, faces.astype(np.uint32)
    keys = np.floor(verts / cell).astype(np.int64)
    _, inv = np.unique(keys, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    counts = np.bincount(inv)
    out = np.zeros((len(counts), 3))
    np.add.at(out, inv, verts)
    out /= counts[:, None]
    f = inv[faces]
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]
    _, first = np.unique(np.sort(f, axis=1), axis=0, return_index=True)
    return out, f[np.sort(first)].astype(np.uint32)


def mesh_arrays(model: mujoco.MjModel, mesh_id: int) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 3) and faces (F, 3) of a model mesh, in the mesh frame."""
    v0, nv = int(model.mesh_vertadr[mesh_id]), int(model.mesh_vertnum[mesh_id])
    f0, nf = int(model.mesh_faceadr[mesh_id]), int(model.mesh_facenum[mesh_id])
    return model.mesh_vert[v0 : v0 + nv], model.mesh_face[f0 : f0 + nf]


def _geometry(model: mujoco.MjModel, g: int, mesh_cell: float):
    """The meshcat geometry of geom ``g`` and an extra local rotation (or ``None`` for skipped types)."""
    t, size = int(model.geom_type[g]), model.geom_size[g]
    extra = np.eye(4)
    if t == _T.mjGEOM_MESH:
        verts, faces = cluster_mesh(*mesh_arrays(model, int(model.geom_dataid[g])), mesh_cell)
        return mg.TriangularMeshGeometry(verts, faces), extra
    if t == _T.mjGEOM_BOX:
        return mg.Box(2.0 * size[:3]), extra
    if t == _T.mjGEOM_SPHERE:
        return mg.Sphere(float(size[0])), extra
    if t == _T.mjGEOM_ELLIPSOID:
        return mg.Ellipsoid(size[:3]), extra
    if t == _T.mjGEOM_CYLINDER:  # meshcat's cylinder is along y; MuJoCo's along z: +90 deg about x
        extra[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]
        return mg.Cylinder(2.0 * float(size[1]), float(size[0])), extra
    if t == _T.mjGEOM_CAPSULE:
        v, f = capsule_mesh(float(size[0]), float(size[1]))
        return mg.TriangularMeshGeometry(v, f), extra
    return None, extra


def model_visuals(model: mujoco.MjModel, groups: tuple[int, ...] = VISIBLE_GROUPS, mesh_cell: float = 0.0) -> list[GeomVisual]:
    """The drawable geoms of ``model`` not on the world body (see the module docstring).

    Args:
        model: The model.
        groups: Geom groups drawn.
        mesh_cell: Meshes are simplified with :func:`cluster_mesh` at this cell size (m; 0: as they are).
    """
    out = []
    for g in range(model.ngeom):
        body = int(model.geom_bodyid[g])
        if body == 0 or int(model.geom_group[g]) not in groups or model.geom_rgba[g][3] == 0:
            continue
        geometry, extra = _geometry(model, g, mesh_cell)
        if geometry is None:
            continue
        rgba = model.mat_rgba[model.geom_matid[g]] if model.geom_matid[g] >= 0 else model.geom_rgba[g]
        local = pose_matrix(model.geom_pos[g], model.geom_quat[g]) @ extra
        out.append(GeomVisual(g, body, local, geometry, np.array(rgba, dtype=float)))
    return out


def rgb_int(rgba: np.ndarray) -> int:
    """0xRRGGBB of an rgba in [0, 1]."""
    r, g, b = (round(255 * float(np.clip(c, 0, 1))) for c in rgba[:3])
    return (r << 16) | (g << 8) | b


def bone_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(4, 4) transform taking a unit-length cylinder along y centred at the origin onto the segment a-b.

    ``M = [R diag(1, |b - a|, 1) | (a + b) / 2]`` with ``R`` a rotation taking +y to ``(b - a) / |b - a|``.
    """
    d = np.asarray(b, float) - np.asarray(a, float)
    length = float(np.linalg.norm(d))
    out = np.eye(4)
    out[:3, 3] = (np.asarray(a, float) + np.asarray(b, float)) / 2
    if length < 1e-9:
        out[:3, :3] = np.diag([1.0, 1e-6, 1.0])
        return out
    y = d / length
    helper = np.array([1.0, 0.0, 0.0]) if abs(y[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    x = np.cross(y, helper)
    x /= np.linalg.norm(x)
    z = np.cross(x, y)
    out[:3, :3] = np.column_stack([x, y * length, z])
    return out
