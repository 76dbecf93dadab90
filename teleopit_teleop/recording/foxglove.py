"""Foxglove views of a recording: ``/log`` (``foxglove.Log``), ``/tf`` (``foxglove.FrameTransforms``) and
``/scene`` (``foxglove.SceneUpdate``), derived by the recorder from ``/events`` and ``/robot/state``.

Foxglove's Log panel reads ``foxglove.Log`` and its 3D panel reads transforms and scene primitives; the
recorder writes these beside its own topics (:class:`~teleopit_teleop.recording.mcap_writer.McapRecorder`
calls :meth:`FoxgloveViews.derive` after each message), so every recording opens in Foxglove with the
runtime's events in the Log panel and the robot moving in the 3D panel.

Transforms (one ``/tf`` message per ``/robot/state``): ``world -> pelvis`` is the measured root pose;
each tracked link (:data:`~teleopit_envs.robots.g1_constants.TRACKED_BODIES`) hangs off its nearest
tracked ancestor (``pelvis -> left_hip_roll_link -> left_knee_link -> ...``, ``pelvis -> torso_link ->
left_shoulder_roll_link -> ...``) and ``neck_camera`` off ``torso_link``, the camera's frame in the optical
convention (+z forward, +y down, as Foxglove's camera models expect). Poses come from forward kinematics
of the G1 (29 body joints, root pose and the 2 neck joints of the state) on a MuJoCo model built once per
process. The scene draws the same links as a stick figure in ``world``: a sphere per link and a line from
each link to its parent. Foxglove quaternions are x, y, z, w; MuJoCo's w, x, y, z are converted here.

Where the G1 model cannot be loaded (no menagerie data), ``/tf`` and ``/scene`` are not written and
:attr:`FoxgloveViews.unavailable` says why; ``/log`` is always written.
"""

from __future__ import annotations

import functools
import logging
from typing import Any

import mujoco
import numpy as np

from teleopit_envs.math import quat as qm
from teleopit_envs.robots import g1_constants as g1
from teleopit_envs.robots.g1_kinematics import G1Kinematics as Fk
from teleopit_envs.robots.g1_teleop import NECK_CAMERA, NECK_JOINTS, build_teleop_spec
from teleopit_teleop.recording.topics import EVENTS, ROBOT_STATE, TopicSpec

log = logging.getLogger(__name__)

LOG = "/log"
TF = "/tf"
SCENE = "/scene"
WORLD_FRAME = "world"
CAMERA_FRAME = "neck_camera"

LOG_LEVELS = {"DEBUG": 1, "INFO": 2, "WARNING": 3, "ERROR": 4, "FATAL": 5}
#: Event kinds shown above INFO in the Log panel (the rest are INFO; a mode change into DAMPING and a stale
#: reference are WARNINGs too).
EVENT_LEVELS: dict[str, str] = {
    "worker_restarted": "WARNING",
    "warm_up_timeout": "WARNING",
    "mode_refused": "WARNING",
    "hands_unavailable": "WARNING",
    "source_stop_failed": "WARNING",
    "failure_hook_error": "WARNING",
    "worker_failed": "ERROR",
    "worker_given_up": "ERROR",
    "recording_failed": "ERROR",
    "critical_failure": "ERROR",
}

_TIME = {
    "type": "object",
    "title": "time",
    "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}},
}
_VEC3 = {"type": "object", "title": "foxglove.Vector3", "properties": {k: {"type": "number"} for k in "xyz"}}
_POINT3 = {"type": "object", "title": "foxglove.Point3", "properties": {k: {"type": "number"} for k in "xyz"}}
_QUAT = {"type": "object", "title": "foxglove.Quaternion", "properties": {k: {"type": "number"} for k in "xyzw"}}
_POSE = {"type": "object", "title": "foxglove.Pose", "properties": {"position": _VEC3, "orientation": _QUAT}}
_COLOR = {"type": "object", "title": "foxglove.Color", "properties": {k: {"type": "number"} for k in "rgba"}}
_LIST = {"type": "array", "items": {"type": "object"}}

#: The Foxglove topics, with JSON schemas after Foxglove's published ones (the fields written here).
FOXGLOVE_TOPICS: tuple[TopicSpec, ...] = (
    TopicSpec(
        LOG,
        "foxglove.Log",
        {
            "type": "object",
            "title": "foxglove.Log",
            "description": "The runtime's /events as log lines (level from the event kind).",
            "properties": {
                "timestamp": _TIME,
                "level": {"type": "integer", "description": "1 DEBUG, 2 INFO, 3 WARNING, 4 ERROR, 5 FATAL"},
                "message": {"type": "string"},
                "name": {"type": "string"},
                "file": {"type": "string"},
                "line": {"type": "integer", "minimum": 0},
            },
            "required": ["timestamp", "level", "message", "name", "file", "line"],
        },
    ),
    TopicSpec(
        TF,
        "foxglove.FrameTransforms",
        {
            "type": "object",
            "title": "foxglove.FrameTransforms",
            "description": "world -> pelvis -> tracked links and neck_camera, from /robot/state.",
            "properties": {
                "transforms": {
                    "type": "array",
                    "items": {
                        "type": "object",
                        "title": "foxglove.FrameTransform",
                        "properties": {
                            "timestamp": _TIME,
                            "parent_frame_id": {"type": "string"},
                            "child_frame_id": {"type": "string"},
                            "translation": _VEC3,
                            "rotation": _QUAT,
                        },
                        "required": ["timestamp", "parent_frame_id", "child_frame_id", "translation", "rotation"],
                    },
                }
            },
            "required": ["transforms"],
        },
    ),
    TopicSpec(
        SCENE,
        "foxglove.SceneUpdate",
        {
            "type": "object",
            "title": "foxglove.SceneUpdate",
            "description": "The tracked links as a stick figure in the world frame.",
            "properties": {
                "deletions": _LIST,
                "entities": {
                    "type": "array",
                    "items": {
                        "type": "object",
                        "title": "foxglove.SceneEntity",
                        "properties": {
                            "timestamp": _TIME,
                            "frame_id": {"type": "string"},
                            "id": {"type": "string"},
                            "lifetime": {
                                "type": "object",
                                "title": "duration",
                                "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}},
                            },
                            "frame_locked": {"type": "boolean"},
                            "metadata": _LIST,
                            "arrows": _LIST,
                            "cubes": _LIST,
                            "spheres": {
                                "type": "array",
                                "items": {
                                    "type": "object",
                                    "title": "foxglove.SpherePrimitive",
                                    "properties": {"pose": _POSE, "size": _VEC3, "color": _COLOR},
                                },
                            },
                            "cylinders": _LIST,
                            "lines": {
                                "type": "array",
                                "items": {
                                    "type": "object",
                                    "title": "foxglove.LinePrimitive",
                                    "properties": {
                                        "type": {"type": "integer", "description": "0 LINE_STRIP, 1 LINE_LOOP, 2 LINE_LIST"},
                                        "pose": _POSE,
                                        "thickness": {"type": "number"},
                                        "scale_invariant": {"type": "boolean"},
                                        "points": {"type": "array", "items": _POINT3},
                                        "color": _COLOR,
                                        "colors": _LIST,
                                        "indices": {"type": "array", "items": {"type": "integer"}},
                                    },
                                },
                            },
                            "triangles": _LIST,
                            "texts": _LIST,
                            "models": _LIST,
                        },
                    },
                },
            },
            "required": ["deletions", "entities"],
        },
    ),
)


def stamp(timestamp_ns: int) -> dict[str, int]:
    """Foxglove ``time`` of a nanosecond stamp."""
    sec, nsec = divmod(int(timestamp_ns), 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def log_msg(timestamp_ns: int, kind: str, detail: str = "") -> dict[str, Any]:
    """A ``foxglove.Log`` line for one runtime event (level from :data:`EVENT_LEVELS`, else INFO)."""
    level = EVENT_LEVELS.get(kind, "INFO")
    if (kind == "mode" and detail.split(" (")[0].endswith("DAMPING")) or (kind == "reference" and detail == "stale"):
        level = "WARNING"
    return {"timestamp": stamp(timestamp_ns), "level": LOG_LEVELS[level], "message": f"{kind}: {detail}" if detail else kind,
            "name": "teleopit", "file": "", "line": 0}  # fmt: skip


def _xyz(v: np.ndarray) -> dict[str, float]:
    x, y, z = v.tolist()
    return {"x": round(x, 6), "y": round(y, 6), "z": round(z, 6)}  # 1 um: shorter JSON


def _quat_xyzw(q_wxyz: np.ndarray) -> dict[str, float]:
    w, x, y, z = q_wxyz.tolist()
    return {"x": round(x, 7), "y": round(y, 7), "z": round(z, 7), "w": round(w, 7)}


#: MuJoCo camera frame (looks along -z, +y up) -> optical frame (+z forward, +y down): 180 deg about x.
_CAM_TO_OPTICAL = np.array([0.0, 1.0, 0.0, 0.0])


class G1Kinematics:
    """The published frames' world poses: :class:`teleopit_envs.robots.g1_kinematics.G1Kinematics` on the
    teleop G1 (body and neck, no hands; :func:`kinematic_model`) plus the neck camera.

    Attributes:
        frames: Published frames, parents first: (name, parent name), ``pelvis`` under ``world``.
    """

    def __init__(self) -> None:
        self.fk = Fk(kinematic_model())
        m = self.fk.model
        self._neck_qadr = np.array([m.jnt_qposadr[m.joint(n).id] for n in NECK_JOINTS])
        self._cam = m.camera(NECK_CAMERA).id
        tracked = list(g1.TRACKED_BODIES)
        self._bodies = self.fk.idx.tracked_body_ids
        parents: list[str] = []
        for bid in self._bodies:
            p = int(m.body_parentid[bid])
            while p > 0 and m.body(p).name not in tracked:
                p = int(m.body_parentid[p])
            parents.append(m.body(p).name if p > 0 else WORLD_FRAME)
        cam_parent = int(m.cam_bodyid[self._cam])
        while m.body(cam_parent).name not in tracked:
            cam_parent = int(m.body_parentid[cam_parent])
        self.frames: list[tuple[str, str]] = [*zip(tracked, parents), (CAMERA_FRAME, m.body(cam_parent).name)]
        self._num_body = len(g1.JOINT_NAMES)

    def poses_w(self, state: dict[str, Any]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """World poses (position, quaternion w,x,y,z) of :attr:`frames` for one ``/robot/state`` message.

        Raises:
            ValueError: fewer than 29 joint positions.
        """
        q = np.asarray(state["joint_pos"], dtype=np.float64)
        if q.size < self._num_body:
            raise ValueError(f"/robot/state has {q.size} joint positions, fewer than the G1's {self._num_body}")
        m, fk = self.fk.model, self.fk
        # The neck (absent from a state without it: qpos0), then the root and the 29 body joints.
        fk.data.qpos[self._neck_qadr] = q[-2:] if q.size >= self._num_body + 2 else m.qpos0[self._neck_qadr]
        d = fk.set_pose(
            state.get("root_pos_w") or (0.0, 0.0, 0.0), state.get("root_quat_w") or (1.0, 0.0, 0.0, 0.0), q[: self._num_body]
        )
        out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        for (name, _), bid in zip(self.frames, self._bodies):
            out[name] = (d.xpos[bid].copy(), d.xquat[bid].copy())
        # mj_kinematics does not place cameras (mj_camlight does): compose the camera's body pose and its offset.
        b = int(m.cam_bodyid[self._cam])
        b_pos, b_quat = d.xpos[b], d.xquat[b]
        cam_pos = b_pos + qm.apply(b_quat, m.cam_pos[self._cam])
        cam_quat = qm.multiply(qm.multiply(b_quat, m.cam_quat[self._cam]), _CAM_TO_OPTICAL)
        out[CAMERA_FRAME] = (cam_pos, cam_quat)
        return out


@functools.cache
def kinematic_model() -> mujoco.MjModel:
    """The teleop G1 without hands, with the neck mount and camera (compiled once per process)."""

    spec, _ = build_teleop_spec(None, neck=True)
    return spec.compile()


def transforms_msg(
    timestamp_ns: int, frames: list[tuple[str, str]], poses_w: dict[str, tuple[np.ndarray, np.ndarray]]
) -> dict[str, Any]:
    """A ``foxglove.FrameTransforms`` message: each frame's pose in its parent's frame.

    ``p_rel = R_parent^T (p - p_parent)``, ``q_rel = conj(q_parent) q`` (MuJoCo's quaternion routines, for speed).
    """
    t = stamp(timestamp_ns)
    out = []
    inv, p_rel, q_rel = np.empty(4), np.empty(3), np.empty(4)
    for name, parent in frames:
        p, q = poses_w[name]
        if parent != WORLD_FRAME:
            pp, pq = poses_w[parent]
            mujoco.mju_negQuat(inv, pq)
            mujoco.mju_rotVecQuat(p_rel, p - pp, inv)
            mujoco.mju_mulQuat(q_rel, inv, q)
            p, q = p_rel, q_rel
        out.append(
            {"timestamp": t, "parent_frame_id": parent, "child_frame_id": name, "translation": _xyz(p), "rotation": _quat_xyzw(q)}
        )
    return {"transforms": out}


_IDENTITY_POSE = {"position": {"x": 0.0, "y": 0.0, "z": 0.0}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}


def scene_msg(
    timestamp_ns: int, frames: list[tuple[str, str]], poses_w: dict[str, tuple[np.ndarray, np.ndarray]]
) -> dict[str, Any]:
    """A ``foxglove.SceneUpdate``: one entity ``g1`` in ``world``, a sphere per frame and a line to its parent."""
    t = stamp(timestamp_ns)
    spheres, points = [], []
    for name, parent in frames:
        p = poses_w[name][0]
        size = 0.04 if name == CAMERA_FRAME else 0.06
        spheres.append({"pose": {"position": _xyz(p), "orientation": _IDENTITY_POSE["orientation"]},
                        "size": {"x": size, "y": size, "z": size}, "color": {"r": 0.2, "g": 0.6, "b": 1.0, "a": 1.0}})  # fmt: skip
        if parent != WORLD_FRAME:
            points += [_xyz(poses_w[parent][0]), _xyz(p)]
    line = {"type": 2, "pose": _IDENTITY_POSE, "thickness": 0.02, "scale_invariant": False, "points": points,
            "color": {"r": 0.9, "g": 0.9, "b": 0.9, "a": 1.0}, "colors": [], "indices": []}  # fmt: skip
    entity = {"timestamp": t, "frame_id": WORLD_FRAME, "id": "g1", "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": False,
              "metadata": [], "arrows": [], "cubes": [], "spheres": spheres, "cylinders": [], "lines": [line], "triangles": [],
              "texts": [], "models": []}  # fmt: skip
    return {"deletions": [], "entities": [entity]}


class FoxgloveViews:
    """Turns recorded messages into their Foxglove views (see the module docstring).

    Args:
        transforms: Derive ``/tf`` and ``/scene`` from ``/robot/state`` (needs the G1 model).
    """

    def __init__(self, transforms: bool = True) -> None:
        self.kinematics: G1Kinematics | None = None
        self.unavailable: str | None = None
        if transforms:
            try:
                self.kinematics = G1Kinematics()
            except Exception as exc:  # noqa: BLE001 - no G1 model: record without transforms, say why
                self.unavailable = f"no /tf or /scene: the G1 model cannot be loaded ({exc})"
                log.warning(self.unavailable)
        else:
            self.unavailable = "no /tf or /scene: transforms disabled"

    def derive(self, topic: str, message: dict[str, Any], log_time_ns: int) -> list[tuple[str, dict[str, Any]]]:
        """The Foxglove messages that ``message`` on ``topic`` adds (none for other topics or bad input)."""
        if topic == EVENTS:
            kind, detail = str(message.get("kind", "")), str(message.get("detail", ""))
            return [(LOG, log_msg(message.get("timestamp_ns", log_time_ns), kind, detail))]
        if topic == ROBOT_STATE and self.kinematics is not None:
            try:
                poses = self.kinematics.poses_w(message)
            except (KeyError, TypeError, ValueError):
                return []
            frames = self.kinematics.frames
            return [(TF, transforms_msg(log_time_ns, frames, poses)), (SCENE, scene_msg(log_time_ns, frames, poses))]
        return []
