"""BVH inputs: ``replay:FILE.bvh`` (a take at its real rate) and ``bvh-udp[:PORT]`` (mocap suits).

Both convert channel rows with forward kinematics prepared once per hierarchy (the BVH reader's
conventions, :mod:`teleopit_envs.body.bvh`; one Euler conversion per channel order, so a live frame
is cheap) and the mapping's up axis and units
(``p' = M p * unit_scale``, ``R' = M R``), publish :class:`~teleopit_teleop.xr_frame.XRFrame` s whose
body is the file's hierarchy (``body_joint_names``) and declare a :class:`~.body.BodySpec` with the
mapping whose joints the hierarchy has (``xsens``, ``lafan1``; ``?mapping=NAME`` overrides).
``head_pos_w``/``head_quat_w`` are the head joint's pose (the view compares it with the torso
joint); hands and controllers are ``None``.

BVH over UDP, the wire format (one datagram = one message, UTF-8 text):

* **Header**: a datagram whose text starts with ``HIERARCHY``: the BVH file's text up to and
  including ``Frame Time:`` (anything after it is ignored; ``Frames:`` is ignored). A header
  identical to the current one changes nothing (senders repeat it so a late receiver can start); a
  different one replaces the skeleton. Alternatively the receiver reads the hierarchy from a file
  on this host (``bvh-udp:PORT?header=FILE.bvh``) and ignores header datagrams.
* **Frame**: one MOTION line, whitespace-separated numbers, in one of three shapes::

      v1 v2 ... vC                   # exactly the hierarchy's C channel values
      N v1 v2 ... vC                 # a frame counter N (integer >= 0) first
      I NAME v1 v2 ... vC ||         # Axis Neuron style: avatar index, avatar name, values

  A trailing ``||`` is stripped in every shape. With a counter, a frame whose counter is not
  above the last one is dropped (``reordered``) unless it is more than 240 frames back, which is
  taken as a sender restart (``restarts``). ``?avatar=I`` keeps only avatar ``I`` of the third shape.

Dropped and counted (``stats()['dropped_<reason>']``), never raised: ``no_header`` (a frame before any
header), ``count`` (wrong number of values), ``nonfinite`` (NaN/inf), ``garbage`` (not UTF-8, not
numbers, bad counter), ``reordered``, ``other_avatar``, ``bad_header`` (a header that does not parse).
The receiver binds 127.0.0.1 unless ``--listen`` names another address; nothing is sent back.

``teleopit bvh-send FILE [--port P] [--loop] [--duration S] [--no-counter | --axis-neuron]`` plays a
BVH file in that format to 127.0.0.1 (loopback only: it is a test and demo tool).
"""

from __future__ import annotations

import argparse
import functools
import ipaddress
import math
import re
import socket
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from teleopit_envs.body.bvh import (
    UP_AXIS_TO_ZUP,
    BvhData,
    FkPlan,
    check_positions,
    format_bvh,
    forward_kinematics,
    nominal_fps,
    parse_bvh,
    read_bvh_file,
)
from teleopit_envs.body.errors import BodyInputError
from teleopit_envs.body.frame import HumanFrame
from teleopit_envs.body.mapping import load_mapping
from teleopit_envs.math import quat as qm
from teleopit_teleop.errors import TeleopitTeleopError
from teleopit_teleop.inputs.body import BodySpec, detect_mapping, head_joint_of, torso_joint_of
from teleopit_teleop.inputs.source import XRSource
from teleopit_teleop.xr_frame import XRFrame

DEFAULT_UDP_PORT = 7002
"""Default ``bvh-udp`` port."""

REORDER_WINDOW = 240
"""A counter at most this many frames behind the last is a reordered datagram; further back, a restart."""

MAX_DATAGRAM = 65507
_DEFAULT_FRAME_TIME = 1.0 / 120.0


# ---------------------------------------------------------------------------------------- skeleton
@dataclass(frozen=True, eq=False)
class BvhSkeleton:
    """A BVH hierarchy ready to convert channel rows.

    Attributes:
        bvh: the hierarchy (with the rows it was read with).
        spec: what the runtime needs to retarget it.
        up: (3, 3) source-up to Z-up rotation of the mapping.
        unit_scale: metres per file unit of the mapping.
        header_text: the hierarchy as text (what ``bvh-send`` sends).
    """

    bvh: BvhData
    spec: BodySpec
    up: np.ndarray
    unit_scale: float
    header_text: str

    @property
    def n_channels(self) -> int:
        return int(sum(len(j.channels) for j in self.bvh.joints))

    @property
    def head_index(self) -> int:
        return self.spec.index(self.spec.head_joint) if self.spec.head_joint else -1

    @functools.cached_property
    def _plan(self) -> FkPlan:
        return FkPlan.build(self.bvh)

    def decode(self, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Channel rows ``(T, C)`` -> project-frame joint positions ``(T, J, 3)`` and quaternions ``(T, J, 4)``."""
        pos, rot = self._plan.fk(np.atleast_2d(np.asarray(values, dtype=np.float64)))
        pos_w = pos @ self.up.T * self.unit_scale
        rot_w = np.einsum("ab,tjbc->tjac", self.up, rot)
        return pos_w, qm.from_matrix(rot_w)

    def frame(self, pos_w: np.ndarray, quat_w: np.ndarray, timestamp_ns: int) -> XRFrame:
        """One :class:`XRFrame` of this skeleton (arrays made read-only)."""
        for a in (pos_w, quat_w):
            a.setflags(write=False)
        h = self.head_index
        return XRFrame(
            timestamp_ns=int(timestamp_ns),
            head_pos_w=pos_w[h] if h >= 0 else None,
            head_quat_w=quat_w[h] if h >= 0 else None,
            body_joint_pos_w=pos_w,
            body_quat_w=quat_w,
            body_joint_names=self.spec.joint_names,
        )


def header_text(bvh: BvhData) -> str:
    """``HIERARCHY ... MOTION / Frames: 0 / Frame Time: dt`` of a parsed file (the UDP header)."""
    return format_bvh(bvh.joints, bvh.frame_time, np.zeros((0, 0)))


def parse_bvh_header(text: str, source: str) -> BvhData:
    """A BVH hierarchy from header text (``MOTION`` and its frame lines optional).

    Returns the hierarchy with one all-zero row (the rest pose).

    Raises:
        BodyInputError: malformed hierarchy or frame time (the message names ``source`` and the line).
    """
    m = re.search(r"\bMOTION\b", text)
    hier = text[: m.start()] if m else text
    frame_time = _DEFAULT_FRAME_TIME
    if m:
        ft = re.search(r"Frame\s+Time:\s*(\S+)", text[m.end() :])
        if ft:
            try:
                frame_time = float(ft.group(1))
            except ValueError:
                raise BodyInputError(f"{source}: Frame Time must be a number, got {ft.group(1)!r}") from None
            if not (math.isfinite(frame_time) and frame_time > 0):
                raise BodyInputError(f"{source}: Frame Time must be > 0, got {ft.group(1)!r}")
    n_channels = sum(int(n) for n in re.findall(r"CHANNELS\s+(\d+)", hier))
    full = f"{hier.rstrip()}\nMOTION\nFrames: 1\nFrame Time: {frame_time!r}\n{' '.join(['0'] * n_channels)}\n"
    return parse_bvh(full, source)


def skeleton_from_bvh(bvh: BvhData, mapping: str | None = None, where: str = "") -> BvhSkeleton:
    """Bind a hierarchy to its body mapping (detected from the joint names unless given).

    Raises:
        BodyInputError: no fitting mapping, or the mapping reads joints the hierarchy lacks.
    """
    where = where or bvh.source
    names = bvh.joint_names
    mapping_name = mapping or detect_mapping(names, where)
    m = load_mapping(mapping_name)
    m.check_joints(names, where)
    up = UP_AXIS_TO_ZUP[m.up_axis]
    zero = np.zeros((1, sum(len(j.channels) for j in bvh.joints)))
    rest_bvh = BvhData(bvh.joints, bvh.frame_time, zero, bvh.source)
    pos, rot, ends = forward_kinematics(rest_bvh)
    rest_pos = pos[0] @ up.T * m.unit_scale
    rest_quat = qm.from_matrix(np.einsum("ab,jbc->jac", up, rot[0]))
    rest = HumanFrame(0.0, names, rest_pos, rest_quat, np.ones(len(names), dtype=bool))
    if m.calibration == "rest":
        z = np.concatenate([rest_pos[:, 2], (ends[0] @ up.T * m.unit_scale)[:, 2]])
        height = float(z.max() - z.min())
    else:
        height = m.nominal_height  # the zero pose of an explicit-calibration skeleton is not standing
    spec = BodySpec(mapping_name, names, rest, height, torso_joint_of(m), head_joint_of(m, names), where)
    return BvhSkeleton(bvh, spec, up, m.unit_scale, header_text(bvh))


# ---------------------------------------------------------------------------------------- replay
class BvhReplaySource(XRSource):
    """A BVH take played at its real rate (``1 / nominal_fps(Frame Time)``).

    Args:
        path: the BVH file.
        mapping: body mapping name or ``.toml`` (default: detected from the joint names).
        loop: repeat (timestamps keep increasing across passes).
        max_loops: stop after this many passes when looping (``None``: never).

    Frame ``k`` is published at ``start + k / fps`` (host monotonic) with ``timestamp_ns`` =
    wall-clock start + ``k / fps``. A frame more than one period late is skipped (``skipped_late``).
    """

    def __init__(self, path: str | Path, mapping: str | None = None, loop: bool = True, max_loops: int | None = None) -> None:
        bvh = read_bvh_file(path)
        super().__init__(f"replay:{Path(path).name}")
        self.path = str(path)
        self.skeleton = skeleton_from_bvh(bvh, mapping, self.path)
        pos, quat = self.skeleton.decode(bvh.values)
        check_positions(pos, self.path, self.skeleton.unit_scale)  # a corrupt take is refused here, not frame by frame
        pos.setflags(write=False)
        quat.setflags(write=False)
        self.joint_pos_w, self.joint_quat_w = pos, quat
        self.fps = nominal_fps(bvh.frame_time)
        self.num_frames = bvh.num_frames
        self.loop = loop
        self.max_loops = max_loops
        self.finished = threading.Event()
        self.skipped_late = 0
        self.t_start_ns = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def body_spec(self) -> BodySpec:
        return self.skeleton.spec

    @property
    def duration_s(self) -> float:
        return (self.num_frames - 1) / self.fps

    def start(self) -> None:
        self._stop.clear()
        self.finished.clear()
        self._thread = threading.Thread(target=self._run, name=f"xr-{self.name}", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        n, dt = self.num_frames, 1.0 / self.fps
        end = None if self.loop and self.max_loops is None else n * (self.max_loops if self.loop else 1)
        t0 = time.monotonic()
        self.t_start_ns = int(t0 * 1e9)
        unix0 = time.time_ns()
        k = 0
        try:
            while end is None or k < end:
                delay = t0 + k * dt - time.monotonic()
                if delay > 0 and self._stop.wait(delay):
                    break
                if self._stop.is_set():
                    break
                late = int((time.monotonic() - (t0 + k * dt)) / dt)
                if late >= 1:  # behind by whole periods: jump to the frame due now
                    late = late if end is None else min(late, end - 1 - k)
                    self.skipped_late += late
                    k += late
                i = k % n
                frame = self.skeleton.frame(self.joint_pos_w[i], self.joint_quat_w[i], unix0 + round(k * dt * 1e9))
                self.channel.publish(frame, time.monotonic_ns())
                k += 1
        finally:
            self.finished.set()

    def stop(self) -> None:
        self._stop_thread()

    def stats(self) -> dict[str, int]:
        return {**super().stats(), "skipped_late": self.skipped_late}


# ---------------------------------------------------------------------------------------- UDP
class DatagramError(TeleopitTeleopError, ValueError):
    """A datagram that is dropped; ``reason`` is the counter key."""

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


def parse_frame_datagram(data: bytes, n_channels: int, avatar: int | None = None) -> tuple[int | None, np.ndarray]:
    """``(counter or None, (C,) values)`` of a frame datagram (see the module docstring).

    Raises:
        DatagramError: ``garbage``, ``count``, ``nonfinite`` or ``other_avatar``.
    """
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise DatagramError("garbage", "datagram is not UTF-8 text") from None
    tokens = text.strip().removesuffix("||").split()
    if len(tokens) >= 2 and _is_int(tokens[0]) and not _is_float(tokens[1]):
        if avatar is not None and int(tokens[0]) != avatar:
            raise DatagramError("other_avatar", f"avatar {tokens[0]} (keeping {avatar})")
        tokens = tokens[2:]
    try:
        values = np.array([float(t) for t in tokens], dtype=np.float64)
    except ValueError:
        bad = next(t for t in tokens if not _is_float(t))
        raise DatagramError("garbage", f"non-number {bad[:20]!r}") from None
    counter = None
    if values.size == n_channels + 1:
        c = values[0]
        if not (math.isfinite(c) and c >= 0 and c == int(c)):
            raise DatagramError("garbage", f"frame counter must be an integer >= 0, got {tokens[0]!r}")
        counter, values = int(c), values[1:]
    elif values.size != n_channels:
        raise DatagramError("count", f"{values.size} values, the hierarchy has {n_channels} channels")
    if not np.isfinite(values).all():
        raise DatagramError("nonfinite", "NaN or inf in the channel values")
    return counter, values


def _is_float(tok: str) -> bool:
    try:
        float(tok)
        return True
    except ValueError:
        return False


def _is_int(tok: str) -> bool:
    return tok.isdigit()


class BvhUdpSource(XRSource):
    """Receive BVH frames over UDP (wire format in the module docstring).

    Args:
        host: listen address (127.0.0.1 by default; ``--listen`` widens it).
        port: UDP port (0: ephemeral, see :attr:`address` after :meth:`start`).
        header_path: read the hierarchy from this file instead of header datagrams.
        mapping: body mapping (default: detected from the hierarchy's joint names).
        avatar: keep only this avatar index of Axis-Neuron-style frames (``None``: any).
    """

    def __init__(self, host: str = "127.0.0.1", port: int = DEFAULT_UDP_PORT, header_path: str | None = None,
                 mapping: str | None = None, avatar: int | None = None) -> None:  # fmt: skip
        if not 0 <= int(port) <= 65535:
            raise ValueError(f"bvh-udp port must be 0..65535, got {port}")
        super().__init__(f"bvh-udp:{port}")
        self.host, self.port = host, int(port)
        self.mapping = mapping
        self.avatar = avatar
        self.header_path = header_path
        self._skeleton: BvhSkeleton | None = None
        if header_path is not None:
            path = Path(header_path)
            try:
                text = path.read_text(encoding="utf-8")
            except (OSError, UnicodeDecodeError) as exc:
                raise BodyInputError(f"bvh-udp header={path}: cannot read ({exc})") from exc
            self._skeleton = skeleton_from_bvh(parse_bvh_header(text, str(path)), mapping, str(path))
        self.received = 0
        self.headers = 0
        self.headers_ignored = 0
        self.restarts = 0
        self.last_header_error = ""
        self.dropped: dict[str, int] = {}
        self._last_counter: int | None = None
        self._sock: socket.socket | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def skeleton(self) -> BvhSkeleton | None:
        return self._skeleton

    @property
    def body_spec(self) -> BodySpec | None:
        return None if self._skeleton is None else self._skeleton.spec

    @property
    def address(self) -> tuple[str, int]:
        """The bound ``(host, port)`` (after :meth:`start`)."""
        if self._sock is None:
            return self.host, self.port
        return self._sock.getsockname()[:2]

    def start(self) -> tuple[str, int]:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.bind((self.host, self.port))
        except OSError as exc:
            sock.close()
            raise OSError(f"bvh-udp: cannot bind {self.host}:{self.port}: {exc}") from exc
        sock.settimeout(0.1)
        self._sock = sock
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name=f"xr-{self.name}", daemon=True)
        self._thread.start()
        return self.address

    def _run(self) -> None:
        sock = self._sock
        assert sock is not None
        while not self._stop.is_set():
            try:
                data, _addr = sock.recvfrom(MAX_DATAGRAM + 1)
            except TimeoutError:
                continue
            except OSError:
                break  # closed by stop()
            self.handle(data, time.monotonic_ns())

    def _drop(self, reason: str) -> None:
        self.dropped[reason] = self.dropped.get(reason, 0) + 1

    def handle(self, data: bytes, recv_ns: int) -> XRFrame | None:
        """Process one datagram; returns the published frame (``None``: header or dropped)."""
        self.received += 1
        if data.lstrip()[:9] == b"HIERARCHY":
            self._header(data)
            return None
        skel = self._skeleton
        if skel is None:
            self._drop("no_header")
            return None
        try:
            counter, values = parse_frame_datagram(data, skel.n_channels, self.avatar)
        except DatagramError as exc:
            self._drop(exc.reason)
            return None
        if counter is not None:
            last = self._last_counter
            if last is not None and counter <= last:
                if last - counter <= REORDER_WINDOW:
                    self._drop("reordered")
                    return None
                self.restarts += 1
            self._last_counter = counter
        pos, quat = skel.decode(values[None])
        frame = skel.frame(pos[0], quat[0], time.time_ns())
        self.channel.publish(frame, recv_ns)
        return frame

    def _header(self, data: bytes) -> None:
        if self.header_path is not None:
            self.headers_ignored += 1
            return
        try:
            text = data.decode("utf-8")
            if self._skeleton is not None and text.strip() == self._skeleton.header_text.strip():
                self.headers += 1
                return
            bvh = parse_bvh_header(text, f"bvh-udp:{self.port} header")
            new = skeleton_from_bvh(bvh, self.mapping, f"bvh-udp:{self.port} header")
        except (UnicodeDecodeError, BodyInputError) as exc:
            self._drop("bad_header")
            self.last_header_error = str(exc)
            return
        self.headers += 1
        if self._skeleton is None or new.header_text != self._skeleton.header_text:
            self._skeleton = new
            self._last_counter = None

    def stop(self) -> None:
        self._stop.set()
        if self._sock is not None:
            self._sock.close()
        if self._thread is not None:
            self._thread.join(timeout=2.0)

    def stats(self) -> dict[str, int]:
        out = {**super().stats(), "received": self.received, "headers": self.headers, "restarts": self.restarts,
               "headers_ignored": self.headers_ignored}  # fmt: skip
        out.update({f"dropped_{k}": v for k, v in self.dropped.items()})
        return out


# ---------------------------------------------------------------------------------------- sender
def format_frame(values: np.ndarray, counter: int | None = None, axis_neuron: bool = False) -> bytes:
    """One frame datagram: values as shortest round-trip decimals (so they arrive identical)."""
    body = " ".join(repr(float(v)) for v in np.asarray(values).reshape(-1))
    if axis_neuron:
        return f"0 Avatar00 {body} ||".encode()
    return (body if counter is None else f"{counter} {body}").encode()


def send_bvh(path: str | Path | BvhData, port: int = DEFAULT_UDP_PORT, *, host: str = "127.0.0.1", loop: bool = False,
             duration_s: float | None = None, counter: bool = True, axis_neuron: bool = False,
             header_every_s: float = 1.0, stop: threading.Event | None = None) -> int:  # fmt: skip
    """Play a BVH file (or a parsed one) over UDP at its real rate (header first and every ``header_every_s``).

    Returns:
        Frames sent.

    Raises:
        ValueError: a host that is not a loopback address (this is a test and demo tool).
        BodyInputError: unreadable BVH file.
    """
    try:
        loopback = ipaddress.ip_address(host).is_loopback
    except ValueError:
        loopback = False
    if not loopback:
        raise ValueError(f"bvh-send sends to loopback addresses only, got host {host!r}")
    bvh = path if isinstance(path, BvhData) else read_bvh_file(path)
    header = header_text(bvh).encode()
    if len(header) > MAX_DATAGRAM:
        raise ValueError(f"{path}: header is {len(header)} bytes, over one datagram; give the receiver ?header=FILE")
    dt = 1.0 / nominal_fps(bvh.frame_time)
    stop = stop or threading.Event()
    sent = 0
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.sendto(header, (host, port))
        t0 = last_header = time.monotonic()
        k = 0
        while not stop.is_set():
            if k >= bvh.num_frames and not loop:
                break
            t_k = k * dt
            if duration_s is not None and t_k > duration_s:
                break
            delay = t0 + t_k - time.monotonic()
            if delay > 0 and stop.wait(delay):
                break
            now = time.monotonic()
            if now - last_header >= header_every_s:
                sock.sendto(header, (host, port))
                last_header = now
            row = bvh.values[k % bvh.num_frames]
            sock.sendto(format_frame(row, k if counter and not axis_neuron else None, axis_neuron), (host, port))
            sent += 1
            k += 1
    return sent


def bvh_send_main(argv: list[str] | None = None) -> int:
    """``teleopit bvh-send FILE [--port P] [--loop] [--duration S] [--no-counter | --axis-neuron]``."""
    p = argparse.ArgumentParser(prog="teleopit bvh-send", description="Play a BVH file over UDP to 127.0.0.1 "
                                "(the bvh-udp wire format; loopback only, for tests and demos).")  # fmt: skip
    p.add_argument("file", help="BVH file")
    p.add_argument("--port", type=int, default=DEFAULT_UDP_PORT, help=f"UDP port on 127.0.0.1 (default {DEFAULT_UDP_PORT})")
    p.add_argument("--loop", action="store_true", help="repeat the take (counters keep increasing)")
    p.add_argument("--duration", type=float, default=None, help="stop after S seconds")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--no-counter", action="store_true", help="send bare channel values (no frame counter)")
    g.add_argument("--axis-neuron", action="store_true", help="send '0 Avatar00 values ||' lines (no counter)")
    args = p.parse_args(argv)
    try:
        sent = send_bvh(args.file, args.port, loop=args.loop, duration_s=args.duration, counter=not args.no_counter,
                        axis_neuron=args.axis_neuron)  # fmt: skip
    except (BodyInputError, ValueError, OSError) as exc:
        print(f"bvh-send: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 0
    print(f"bvh-send: sent {sent} frames to 127.0.0.1:{args.port}")
    return 0
