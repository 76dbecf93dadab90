"""A small strict BVH reader (and writer, for round trips), with forward kinematics.

BVH facts this reader relies on (and checks):

* ``HIERARCHY``: ``ROOT``/``JOINT`` blocks with ``OFFSET x y z`` (parent frame, file units)
  and ``CHANNELS n ...``; ``End Site`` blocks carry an offset only.
* Rotation channels compose in the order listed, as intrinsic rotations:
  ``CHANNELS 3 Zrotation Xrotation Yrotation`` means ``R_local = Rz Rx Ry`` (degrees).
* Position channels replace the joint's offset (the root's world translation).
* ``MOTION``: ``Frames: N``, ``Frame Time: dt``, then N lines of exactly C numbers.

Forward kinematics: ``R_j = R_parent R_local_j``, ``p_j = p_parent + R_parent t_j``.
The result is converted once to the project frame: ``p' = M p * unit_scale`` and
``R' = M R`` with ``M`` the source-up to Z-up rotation (Y-up: ``M = [[1,0,0],[0,0,-1],[0,1,0]]``),
so the joint frames keep their own (BVH) axes and the offsets stay valid in them.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from teleopit_envs.body.errors import BodyInputError
from teleopit_envs.body.frame import HumanFrame, HumanMotion

_ROT_CHANNELS = {"Xrotation": "X", "Yrotation": "Y", "Zrotation": "Z"}
_POS_CHANNELS = {"Xposition": 0, "Yposition": 1, "Zposition": 2}

#: Source up axis -> rotation M taking source vectors to the Z-up project frame.
UP_AXIS_TO_ZUP: dict[str, np.ndarray] = {
    "y": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]),
    "z": np.eye(3),
}


@dataclass(frozen=True)
class BvhJoint:
    """One joint of a BVH hierarchy.

    Attributes:
        name: joint name.
        parent: index of the parent joint, -1 for the root.
        offset: (3,) offset in the parent frame (file units).
        channels: channel names in file order.
        end_offsets: offsets of the joint's End Sites (file units).
    """

    name: str
    parent: int
    offset: np.ndarray
    channels: tuple[str, ...]
    end_offsets: tuple[np.ndarray, ...] = ()


@dataclass(frozen=True)
class BvhData:
    """A parsed BVH file: hierarchy, frame time and the (T, C) channel values."""

    joints: tuple[BvhJoint, ...]
    frame_time: float
    values: np.ndarray
    source: str = ""

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def num_frames(self) -> int:
        return int(self.values.shape[0])

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time


class _Tokens:
    """Whitespace tokens with their line numbers, for error messages."""

    def __init__(self, text: str, source: str) -> None:
        self.items: list[tuple[str, int]] = []
        for lineno, line in enumerate(text.splitlines(), start=1):
            self.items.extend((tok, lineno) for tok in line.split())
        self.pos = 0
        self.source = source

    def error(self, message: str) -> BodyInputError:
        line = self.items[min(self.pos, len(self.items) - 1)][1] if self.items else 0
        return BodyInputError(f"{self.source}: line {line}: {message}")

    def next(self, what: str) -> str:
        if self.pos >= len(self.items):
            raise self.error(f"unexpected end of file, expected {what}")
        tok = self.items[self.pos][0]
        self.pos += 1
        return tok

    def expect(self, word: str) -> None:
        tok = self.next(repr(word))
        if tok != word:
            self.pos -= 1
            raise self.error(f"expected {word!r}, got {tok!r}")

    def number(self, what: str) -> float:
        tok = self.next(what)
        try:
            value = float(tok)
        except ValueError:
            self.pos -= 1
            raise self.error(f"{what} must be a number, got {tok!r}") from None
        if not np.isfinite(value):
            self.pos -= 1
            raise self.error(f"{what} must be finite, got {tok!r}")
        return value


def _parse_joint(tok: _Tokens, name: str, parent: int, out: list[BvhJoint]) -> None:
    tok.expect("{")
    tok.expect("OFFSET")
    offset = np.array([tok.number(f"OFFSET of {name!r}") for _ in range(3)])
    tok.expect("CHANNELS")
    n = tok.number(f"channel count of {name!r}")
    if n not in (0, 3, 6):
        raise tok.error(f"joint {name!r}: CHANNELS count must be 0, 3 or 6, got {n:g}")
    channels = tuple(tok.next(f"channel of {name!r}") for _ in range(int(n)))
    bad = [c for c in channels if c not in _ROT_CHANNELS and c not in _POS_CHANNELS]
    if bad:
        raise tok.error(f"joint {name!r}: unknown channels {bad}; valid: {sorted(_ROT_CHANNELS) + sorted(_POS_CHANNELS)}")
    index = len(out)
    out.append(BvhJoint(name, parent, offset, channels))
    ends: list[np.ndarray] = []
    while True:
        word = tok.next("JOINT, End Site or '}'")
        if word == "}":
            break
        if word == "JOINT":
            _parse_joint(tok, tok.next("joint name"), index, out)
        elif word == "End":
            tok.expect("Site")
            tok.expect("{")
            tok.expect("OFFSET")
            ends.append(np.array([tok.number(f"End Site OFFSET of {name!r}") for _ in range(3)]))
            tok.expect("}")
        else:
            tok.pos -= 1
            raise tok.error(f"in joint {name!r}: expected JOINT, End Site or '}}', got {word!r}")
    if ends:
        j = out[index]
        out[index] = BvhJoint(j.name, j.parent, j.offset, j.channels, tuple(ends))


def parse_bvh(text: str, source: str = "<string>") -> BvhData:
    """Parse BVH text.

    Raises:
        BodyInputError: malformed file (the message names the source, line and value).
    """
    tok = _Tokens(text, source)
    tok.expect("HIERARCHY")
    tok.expect("ROOT")
    joints: list[BvhJoint] = []
    _parse_joint(tok, tok.next("root name"), -1, joints)
    names = [j.name for j in joints]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise BodyInputError(f"{source}: duplicate joint names {dup}")
    tok.expect("MOTION")
    tok.expect("Frames:")
    n_frames = tok.number("Frames")
    if n_frames < 1 or n_frames != int(n_frames):
        raise tok.error(f"Frames must be a positive integer, got {n_frames:g}")
    tok.expect("Frame")
    tok.expect("Time:")
    frame_time = tok.number("Frame Time")
    if frame_time <= 0:
        raise tok.error(f"Frame Time must be > 0, got {frame_time:g}")
    n_channels = sum(len(j.channels) for j in joints)
    start_line = tok.items[tok.pos][1] if tok.pos < len(tok.items) else None
    rest = tok.items[tok.pos :]
    if start_line is None:
        raise BodyInputError(f"{source}: Frames: {int(n_frames)} but no motion lines")
    lines = text.splitlines()[start_line - 1 :]
    rows = [ln.split() for ln in lines if ln.strip()]
    if len(rows) != int(n_frames):
        raise BodyInputError(f"{source}: header says Frames: {int(n_frames)}, file has {len(rows)} motion lines")
    for k, row in enumerate(rows):
        if len(row) != n_channels:
            raise BodyInputError(
                f"{source}: line {start_line + k}: frame {k} has {len(row)} values, the hierarchy has {n_channels} channels"
            )
    del rest
    try:
        values = np.array(rows, dtype=np.float64)
    except ValueError as exc:
        raise BodyInputError(f"{source}: non-numeric motion value ({exc})") from None
    if not np.isfinite(values).all():
        k = int(np.argwhere(~np.isfinite(values))[0, 0])
        raise BodyInputError(f"{source}: line {start_line + k}: frame {k} has a non-finite value")
    return BvhData(tuple(joints), float(frame_time), values, source)


def read_bvh_file(path: str | Path) -> BvhData:
    """Parse a BVH file.

    Raises:
        BodyInputError: unreadable or malformed file.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8", errors="strict")
    except (OSError, UnicodeDecodeError) as exc:
        raise BodyInputError(f"{path}: cannot read BVH file ({exc})") from exc
    return parse_bvh(text, str(path))


@dataclass(frozen=True, eq=False)
class FkPlan:
    """Forward kinematics of one hierarchy, prepared once: one Euler conversion per rotation order.

    Intrinsic rotations in channel order, position channels replace the offset, ``R_j = R_parent R_local``,
    ``p_j = p_parent + R_parent t_j``. Built for streaming too: a live frame (``bvh-udp``) costs one
    ``from_euler`` call per distinct channel order instead of one per joint.
    """

    parents: tuple[int, ...]
    offsets: np.ndarray
    pos_cols: tuple[tuple[int, int, int], ...]  # (joint, column, axis)
    groups: tuple[tuple[str, np.ndarray, np.ndarray], ...]  # (order, joints (n,), columns (n, k))

    @staticmethod
    def build(bvh: BvhData) -> FkPlan:
        pos_cols: list[tuple[int, int, int]] = []
        by_order: dict[str, tuple[list[int], list[list[int]]]] = {}
        col = 0
        for j, joint in enumerate(bvh.joints):
            order, cols = "", []
            for ch in joint.channels:
                if ch.endswith("position"):
                    pos_cols.append((j, col, "XYZ".index(ch[0])))
                else:
                    order += ch[0]
                    cols.append(col)
                col += 1
            if order:
                js, cs = by_order.setdefault(order, ([], []))
                js.append(j)
                cs.append(cols)
        groups = tuple((o, np.array(js), np.array(cs)) for o, (js, cs) in by_order.items())
        offsets = np.array([j.offset for j in bvh.joints], dtype=np.float64)
        return FkPlan(tuple(j.parent for j in bvh.joints), offsets, tuple(pos_cols), groups)

    def fk(self, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(T, C)`` channel rows -> world positions ``(T, J, 3)`` and rotations ``(T, J, 3, 3)`` (file frame and units)."""
        t, nj = values.shape[0], len(self.parents)
        local = np.broadcast_to(np.eye(3), (t, nj, 3, 3)).copy()
        for order, js, cols in self.groups:
            angles = values[:, cols].reshape(-1, len(order))
            local[:, js] = Rotation.from_euler(order, angles, degrees=True).as_matrix().reshape(t, len(js), 3, 3)
        trans = np.broadcast_to(self.offsets, (t, nj, 3)).copy()
        for j, c, axis in self.pos_cols:
            trans[:, j, axis] = values[:, c]
        pos = np.empty((t, nj, 3))
        rot = np.empty((t, nj, 3, 3))
        for j, p in enumerate(self.parents):  # BVH order: parents first
            if p < 0:
                pos[:, j], rot[:, j] = trans[:, j], local[:, j]
            else:
                rot[:, j] = rot[:, p] @ local[:, j]
                pos[:, j] = pos[:, p] + np.einsum("tab,tb->ta", rot[:, p], trans[:, j])
        return pos, rot


def forward_kinematics(bvh: BvhData, values: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World poses in the file's own frame and units.

    Args:
        bvh: the parsed file.
        values: (T, C) channel values; default the file's.

    Returns:
        ``(pos (T, J, 3), rot (T, J, 3, 3), end_pos (T, E, 3))``.
    """
    values = bvh.values if values is None else np.atleast_2d(values)
    pos, rot = FkPlan.build(bvh).fk(values)
    ends = [pos[:, j] + np.einsum("tab,b->ta", rot[:, j], off) for j, joint in enumerate(bvh.joints) for off in joint.end_offsets]
    end_pos = np.stack(ends, axis=1) if ends else np.zeros((values.shape[0], 0, 3))
    return pos, rot, end_pos


def _to_project(pos: np.ndarray, rot: np.ndarray, up: np.ndarray, scale: float) -> tuple[np.ndarray, np.ndarray]:
    pos_w = pos @ up.T * scale
    rot_w = np.einsum("ab,...bc->...ac", up, rot)
    quat_xyzw = Rotation.from_matrix(rot_w.reshape(-1, 3, 3)).as_quat()
    quat_wxyz = np.concatenate([quat_xyzw[:, 3:], quat_xyzw[:, :3]], axis=-1).reshape(*rot.shape[:-2], 4)
    return pos_w, quat_wxyz


MAX_POSITION_M = 1e4  # a joint farther than 10 km from the origin: wrong units or a corrupt frame
MIN_SKELETON_M = 0.05  # a rest skeleton smaller than this has no usable height


def check_positions(pos_w: np.ndarray, source: str, unit_scale: float) -> None:
    """Refuse joint positions ``(T, J, 3)`` (m) that are not finite or beyond :data:`MAX_POSITION_M`.

    Raises:
        BodyInputError: naming the source, the first bad frame and its farthest joint distance.
    """
    bad = ~np.isfinite(pos_w).all(axis=(1, 2)) | (np.abs(np.nan_to_num(pos_w, nan=np.inf)).max(axis=(1, 2)) > MAX_POSITION_M)
    if bad.any():
        k = int(np.argmax(bad))
        raise BodyInputError(
            f"{source}: frame {k}: joint positions reach {np.abs(pos_w[k]).max():.3g} m "
            f"(limit {MAX_POSITION_M:g} m from the origin; unit_scale {unit_scale:g} m per unit)"
        )


def nominal_fps(frame_time: float) -> float:
    """``1 / frame_time``, snapped to the nearest integer when within 0.01 (files print 0.008333 for 120 Hz)."""
    fps = 1.0 / frame_time
    return float(round(fps)) if abs(fps - round(fps)) < 0.01 else fps


def bvh_to_motion(bvh: BvhData, up_axis: str = "y", unit_scale: float = 0.01, name: str = "") -> HumanMotion:
    """Convert a parsed BVH to a :class:`HumanMotion` in the project frame.

    Args:
        bvh: parsed file.
        up_axis: the file's up axis, ``"y"`` or ``"z"``.
        unit_scale: metres per file unit (0.01 for centimetres).
        name: motion name (default: the file stem).

    Raises:
        BodyInputError: bad ``up_axis`` or ``unit_scale``, joints beyond :data:`MAX_POSITION_M`, a rest
            skeleton smaller than :data:`MIN_SKELETON_M`.
    """
    if up_axis not in UP_AXIS_TO_ZUP:
        raise BodyInputError(f"{bvh.source}: up_axis={up_axis!r}; valid: {sorted(UP_AXIS_TO_ZUP)}")
    if not unit_scale > 0:
        raise BodyInputError(f"{bvh.source}: unit_scale must be > 0, got {unit_scale}")
    up = UP_AXIS_TO_ZUP[up_axis]
    pos, rot, _ = forward_kinematics(bvh)
    pos_w, quat_w = _to_project(pos, rot, up, unit_scale)
    check_positions(pos_w, bvh.source, unit_scale)
    rest_pos, rest_rot, rest_end = forward_kinematics(bvh, np.zeros((1, bvh.values.shape[1])))
    rest_pos_w, rest_quat_w = _to_project(rest_pos, rest_rot, up, unit_scale)
    extent = np.ptp(np.concatenate([rest_pos_w[0], rest_end[0] @ up.T * unit_scale]), axis=0).max()
    if not extent > MIN_SKELETON_M:
        raise BodyInputError(
            f"{bvh.source}: the rest skeleton spans {extent:.3g} m (OFFSETs all zero or tiny; "
            f"need > {MIN_SKELETON_M} m: no body height)"
        )
    names = bvh.joint_names
    rest = HumanFrame(0.0, names, rest_pos_w[0], rest_quat_w[0], np.ones(len(names), dtype=bool))
    return HumanMotion(
        name=name or Path(bvh.source).stem,
        fps=nominal_fps(bvh.frame_time),
        joint_names=names,
        joint_pos_w=pos_w,
        joint_quat_w=quat_w,
        rest=rest,
        rest_end_sites_w=rest_end[0] @ up.T * unit_scale,
        source=bvh.source,
    )


def load_bvh(path: str | Path, up_axis: str = "y", unit_scale: float = 0.01) -> HumanMotion:
    """Read a BVH file into a :class:`HumanMotion` (Z up, metres)."""
    return bvh_to_motion(read_bvh_file(path), up_axis, unit_scale)


def format_bvh(joints: tuple[BvhJoint, ...], frame_time: float, values: np.ndarray) -> str:
    """BVH text of a hierarchy and (T, C) channel values (the inverse of :func:`parse_bvh`)."""
    children: dict[int, list[int]] = {i: [] for i in range(len(joints))}
    for i, j in enumerate(joints):
        if j.parent >= 0:
            children[j.parent].append(i)
    lines: list[str] = ["HIERARCHY"]

    def emit(i: int, depth: int) -> None:
        pad = "  " * depth
        j = joints[i]
        lines.append(f"{pad}{'ROOT' if j.parent < 0 else 'JOINT'} {j.name}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}  OFFSET {' '.join(f'{v:.6f}' for v in j.offset)}")
        lines.append(f"{pad}  CHANNELS {len(j.channels)} {' '.join(j.channels)}".rstrip())
        for c in children[i]:
            emit(c, depth + 1)
        for off in j.end_offsets:
            lines.extend([f"{pad}  End Site", f"{pad}  {{", f"{pad}    OFFSET {' '.join(f'{v:.6f}' for v in off)}", f"{pad}  }}"])
        lines.append(f"{pad}}}")

    emit(0, 0)
    lines += ["MOTION", f"Frames: {values.shape[0]}", f"Frame Time: {frame_time:.6f}"]
    lines += [" ".join(f"{v:.6f}" for v in row) for row in values]
    return "\n".join(lines) + "\n"
