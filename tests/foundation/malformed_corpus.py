"""A corpus of malformed input files: one per failure kind per loader (issue 20, item 5).

:func:`build_corpus` writes every file under a folder and returns the :class:`Case` table that
``test_malformed_corpus.py`` runs through each file's loader and its CLI entry. A case names the loader's
exception, the CLI's ``main`` and its arguments (``{file}`` and ``{out}`` are substituted), and the words
the one error line must carry besides the file name (the field or value, where one is meaningful).

Run as a script (``python tests/foundation/malformed_corpus.py``) it prints, per case, what the loader and
the CLI did (ok / traceback / silent / hang / unnamed), the tally the issue asks for.
"""

from __future__ import annotations

import gzip
import importlib
import io
import json
import pickle
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

FPS = 30.0
T = 60  # frames of a valid base clip


@dataclass
class Case:
    """One malformed file and where it goes."""

    loader: str  # corpus group: motion_csv, motion_pkl, motion_npz, clip_npz, physical, bvh, spec, hand, session, lerobot, policy
    kind: str  # failure kind
    path: Path
    load: Callable[[Path], object]  # the loader call; must raise ``exc``
    exc: type[BaseException]
    cli: str  # "module:function"
    argv: list[str]
    words: tuple[str, ...] = ()  # besides the file name, each must appear in the error (case-insensitive)
    out: Path | None = None  # an output the CLI must not write with NaN in it
    extra_cli: list[tuple[str, list[str]]] = field(default_factory=list)

    @property
    def id(self) -> str:
        return f"{self.loader}-{self.kind}"

    def cli_runs(self) -> list[tuple[str, list[str]]]:
        runs = [(self.cli, self.argv)] + self.extra_cli
        out = str(self.out) if self.out else ""
        return [(c, [a.replace("{file}", str(self.path)).replace("{out}", out) for a in argv]) for c, argv in runs]


def call_cli(spec: str, argv: list[str]) -> int:
    module, func = spec.split(":")
    return int(getattr(importlib.import_module(module), func)(argv) or 0)


# ---------------------------------------------------------------------------------------------- valid bases


def base_arrays(n: int = T) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A standing G1: root (n, 3), quaternion x,y,z,w (n, 4), joints (n, 29); passes ``validate_clip``."""
    from teleopit_envs.robots.g1_constants import NUM_JOINTS

    t = np.arange(n) / FPS
    root = np.stack([0.2 * t, np.zeros(n), np.full(n, 0.78)], axis=1)
    quat = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
    joints = np.zeros((n, NUM_JOINTS))
    joints[:, 3] = 0.1 * np.sin(t)  # a knee moving a little
    return root, quat, joints


def csv_text(root: np.ndarray, quat: np.ndarray, joints: np.ndarray) -> str:
    rows = np.concatenate([root, quat, joints], axis=1)
    return "\n".join(",".join(repr(float(v)) for v in r) for r in rows) + "\n"


def write_pkl(path: Path, obj: object) -> None:
    path.write_bytes(pickle.dumps(obj, protocol=4))


def base_pkl() -> dict:
    root, quat, joints = base_arrays()
    return {"fps": FPS, "root_pos": root, "root_rot": quat, "dof_pos": joints}


def base_mjlab() -> dict:
    from teleopit_envs.math.quat import xyzw_to_wxyz

    root, quat, joints = base_arrays()
    body_pos = np.repeat(root[:, None], 3, axis=1)
    body_quat = np.repeat(xyzw_to_wxyz(quat)[:, None], 3, axis=1)
    return {"fps": np.array([FPS]), "joint_pos": joints, "body_pos_w": body_pos, "body_quat_w": body_quat}


def base_clip_fields() -> dict:
    from teleopit_envs.math.quat import xyzw_to_wxyz
    from teleopit_envs.motion.clip import CLIP_FORMAT, CLIP_VERSION
    from teleopit_envs.robots.g1_constants import JOINT_NAMES

    root, quat, joints = base_arrays()
    return {
        "format": np.array(CLIP_FORMAT),
        "version": np.array(CLIP_VERSION),
        "fps": np.array(FPS),
        "root_pos": root,
        "root_quat_wxyz": xyzw_to_wxyz(quat),
        "joint_pos": joints,
        "joint_names": np.array(JOINT_NAMES),
        "name": np.array("c"),
        "source": np.array("corpus"),
    }


class _Evil:
    """Unpickling this calls ``os.system`` (refused by the numpy-only unpicklers before it runs)."""

    def __reduce__(self):
        import os

        return (os.system, ("true",))


GARBAGE = bytes(range(256)) * 4


# ---------------------------------------------------------------------------------------------- the corpus


def build_corpus(root: Path) -> list[Case]:
    from teleopit_envs.body.errors import BodyInputError
    from teleopit_envs.hands.recordings import RecordingError
    from teleopit_envs.motion.errors import MotionFileError
    from teleopit_teleop.lerobot_export import ExportError
    from teleopit_teleop.session import SessionError

    root = Path(root)
    cases: list[Case] = []

    # --- motion files: loaders.load_motion; CLI `data inspect FILE` and `play --clip FILE`
    mdir = root / "motions"  # a folder not in csv_formats.toml: 30 fps, x,y,z,w
    mdir.mkdir(parents=True, exist_ok=True)

    def motion(group: str, kind: str, name: str, content: bytes | str | Callable[[Path], None], *words: str) -> None:
        from teleopit_envs.motion.loaders import load_motion

        path = mdir / name
        if callable(content):
            content(path)
        elif isinstance(content, str):
            path.write_text(content)
        else:
            path.write_bytes(content)
        cases.append(
            Case(group, kind, path, load_motion, MotionFileError, "teleopit_envs.motion.inspect:main", ["{file}"], tuple(words))
        )

    r, q, j = base_arrays()
    good = csv_text(r, q, j)
    lines = good.splitlines()
    motion("motion_csv", "empty", "empty.csv", "", "rows")
    motion(
        "motion_csv",
        "truncated",
        "truncated.csv",
        "\n".join(lines[:30] + [",".join(lines[30].split(",")[:10])]),
        "line 31",
        "10 columns",
    )
    motion("motion_csv", "wrong_columns", "columns.csv", "\n".join(ln + ",0.0" for ln in lines) + "\n", "columns")
    motion(
        "motion_csv",
        "non_numeric",
        "text.csv",
        "\n".join(lines[:5] + [lines[5].replace("0.78", "abc", 1)] + lines[6:]),
        "line 6",
        "abc",
    )
    motion(
        "motion_csv",
        "nan",
        "nan.csv",
        "\n".join(lines[:5] + [lines[5].replace("0.78", "nan", 1)] + lines[6:]),
        "root_pos",
        "frame 5",
    )
    motion("motion_csv", "inf", "inf.csv", "\n".join(lines[:5] + [lines[5].replace("0.78", "inf", 1)] + lines[6:]), "root_pos")
    motion("motion_csv", "one_row", "one_row.csv", lines[0] + "\n", "rows")
    motion("motion_csv", "header_line", "header.csv", "x,y,z,qx,qy,qz,qw" + ",j" * 29 + "\n" + good, "line 1")
    motion("motion_csv", "binary", "binary.csv", GARBAGE, "utf-8")
    motion(
        "motion_csv", "huge_value", "huge.csv", "\n".join(lines[:5] + [lines[5].replace("0.78", "1e300", 1)] + lines[6:]), "root"
    )

    # physically impossible clips (each otherwise a well-formed CSV)
    def variant(kind: str, *words: str, root_=None, quat_=None, joints_=None) -> None:
        motion(
            "physical",
            kind,
            f"phys_{kind}.csv",
            csv_text(r if root_ is None else root_, q if quat_ is None else quat_, j if joints_ is None else joints_),
            *words,
        )

    up = r.copy()
    up[:, 2] = 1000.0
    variant("root_1km_up", "root height", "1000", root_=up)
    deep = r.copy()
    deep[:, 2] = -5.0
    variant("root_below_floor", "root height", root_=deep)
    flipped = np.tile([1.0, 0.0, 0.0, 0.0], (T, 1))  # 180 deg about x: upside down
    variant("upside_down", "upside down", quat_=flipped)
    wxyz = np.tile([1.0, 0.0, 0.0, 0.0], (T, 1))  # identity written w,x,y,z, read as x,y,z,w (the default)
    wxyz[:, 1] = 0.02  # near identity
    wxyz /= np.linalg.norm(wxyz, axis=1, keepdims=True)
    variant("wxyz_read_as_xyzw", "upside down", quat_=wxyz)
    big = j.copy()
    big[:, 0] = 100.0
    variant("joint_100_rad", "left_hip_pitch_joint", "limit", joints_=big)
    fast = j.copy()
    fast[0::2, 0], fast[1::2, 0] = -2.0, 2.0  # hip pitch swinging 4 rad every frame: 120 rad/s
    variant("joint_velocity", "left_hip_pitch_joint", "rad/s", joints_=fast)

    # pickles (TWIST2 layout)
    motion("motion_pkl", "garbage", "garbage.pkl", GARBAGE, "pickle")
    motion("motion_pkl", "empty", "empty.pkl", b"", "pickle")
    motion("motion_pkl", "truncated", "truncated.pkl", pickle.dumps(base_pkl())[:300], "pickle")
    motion("motion_pkl", "forbidden_global", "evil.pkl", lambda p: write_pkl(p, {"fps": _Evil()}), "os", "system")
    motion("motion_pkl", "not_a_dict", "list.pkl", lambda p: write_pkl(p, [1, 2, 3]), "dict", "list")
    d = base_pkl()
    del d["dof_pos"]
    motion("motion_pkl", "missing_field", "missing.pkl", lambda p, d=d: write_pkl(p, d), "dof_pos")
    d = base_pkl()
    d["dof_pos"] = d["dof_pos"][:, :20]
    motion("motion_pkl", "wrong_shape", "shape.pkl", lambda p, d=d: write_pkl(p, d), "dof_pos", "(60, 20)")
    d = base_pkl()
    d["root_pos"] = d["root_pos"][:, :2]
    motion("motion_pkl", "root_wrong_shape", "rootshape.pkl", lambda p, d=d: write_pkl(p, d), "root_pos")
    d = base_pkl()
    d["root_pos"] = d["root_pos"][:30]
    motion("motion_pkl", "length_mismatch", "length.pkl", lambda p, d=d: write_pkl(p, d), "root_pos", "30")
    for kind, fps in (("fps_nan", float("nan")), ("fps_negative", -30.0), ("fps_text", "fast")):
        d = base_pkl()
        d["fps"] = fps
        motion("motion_pkl", kind, f"{kind}.pkl", lambda p, d=d: write_pkl(p, d), "fps")
    d = base_pkl()
    d["dof_pos"] = [["a"] * 29] * T
    motion("motion_pkl", "non_numeric", "strings.pkl", lambda p, d=d: write_pkl(p, d), "dof_pos")
    d = base_pkl()
    d["root_pos"] = d["root_pos"].copy()
    d["root_pos"][4] = np.nan
    motion("motion_pkl", "nan", "nanpkl.pkl", lambda p, d=d: write_pkl(p, d), "root_pos", "frame 4")
    d = base_pkl()
    d["fps"] = 1000.0  # 0.2 m per frame, under the 0.3 m glitch threshold, at 1 kHz: 200 m/s
    d["root_pos"] = d["root_pos"].copy()
    d["root_pos"][:, 0] = 0.2 * np.arange(T)
    motion("physical", "root_speed", "speed.pkl", lambda p, d=d: write_pkl(p, d), "root speed", "m/s")

    # mjlab / BeyondMimic NPZ
    def npz(p: Path, fields: dict) -> None:
        with open(p, "wb") as f:
            np.savez(f, **fields)

    motion("motion_npz", "garbage", "garbage.npz", GARBAGE, "npz")
    motion("motion_npz", "empty", "empty.npz", b"", "npz")
    buf = io.BytesIO()
    np.savez(buf, **base_mjlab())
    motion("motion_npz", "truncated", "truncated.npz", buf.getvalue()[: len(buf.getvalue()) // 2], "npz")
    d = base_mjlab()
    del d["body_quat_w"]
    motion("motion_npz", "missing_field", "missing.npz", lambda p, d=d: npz(p, d), "body_quat_w")
    d = base_mjlab()
    d["body_pos_w"] = d["body_pos_w"][:, :, :2]
    motion("motion_npz", "wrong_shape", "shape.npz", lambda p, d=d: npz(p, d), "body_pos_w")
    d = base_mjlab()
    d["fps"] = np.array([])
    motion("motion_npz", "fps_empty", "fpsempty.npz", lambda p, d=d: npz(p, d), "fps")
    d = base_mjlab()
    d["joint_pos"] = np.array([[object()] * 29] * T, dtype=object)
    motion("motion_npz", "object_array", "object.npz", lambda p, d=d: npz(p, d), "joint_pos")
    d = base_mjlab()
    d["joint_names"] = np.array([f"j{i}" for i in range(29)])
    motion("motion_npz", "unknown_joint_names", "names.npz", lambda p, d=d: npz(p, d), "joint")
    d = base_mjlab()
    d["joint_pos"] = d["joint_pos"].copy()
    d["joint_pos"][7, 2] = np.inf
    motion("motion_npz", "inf", "inf.npz", lambda p, d=d: npz(p, d), "joint_pos", "frame 7")

    # the project's clip NPZ
    d = base_clip_fields()
    d["version"] = np.array(99)
    motion("clip_npz", "wrong_version", "version.npz", lambda p, d=d: npz(p, d), "version", "99")
    d = base_clip_fields()
    del d["joint_pos"]
    motion("clip_npz", "missing_field", "clipmissing.npz", lambda p, d=d: npz(p, d), "joint_pos")
    d = base_clip_fields()
    d["root_quat_wxyz"] = d["root_quat_wxyz"] * 3.0
    motion("clip_npz", "quat_not_unit", "quatnorm.npz", lambda p, d=d: npz(p, d), "quaternion norm")
    d = base_clip_fields()
    d["fps"] = np.array([30.0, 50.0])
    motion("clip_npz", "fps_array", "fpsarray.npz", lambda p, d=d: npz(p, d), "fps")
    motion("motion_other", "unknown_suffix", "clip.txt", "1,2,3\n", ".txt")

    # the `play --clip` entry for a few (it builds the env: a few cases, not all)
    for c in cases:
        if c.kind in ("nan", "upside_down", "forbidden_global", "missing_field") and c.loader in (
            "motion_csv",
            "physical",
            "motion_pkl",
        ):
            c.extra_cli.append(("teleopit_agents.play:main", ["--clip", "{file}", "--seconds", "0.1"]))

    # ... and `train motions=FILE` for a few (it builds the env from the motions: ~10 s each)
    train = ("teleopit_agents.train:main", ["motions={file}", "log_dir={file}.runs", "--max-iterations", "1", "--no-progress"])
    for c in cases:
        if c.id in ("motion_csv-wrong_columns", "physical-wxyz_read_as_xyzw", "motion_pkl-forbidden_global"):
            c.extra_cli.append(train)

    # --- BVH: body.bvh.load_bvh; CLI `retarget-body FILE --out OUT`
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "body"))
    from body_skeletons import xsens_walk_bvh

    from teleopit_envs.body.bvh import load_bvh

    bdir = root / "bvh"
    bdir.mkdir(exist_ok=True)
    bvh = xsens_walk_bvh(seconds=0.5)
    head, motion_part = bvh.split("MOTION", 1)
    mlines = motion_part.strip().splitlines()  # Frames:, Frame Time:, rows

    def bvh_case(kind: str, text: str | bytes, *words: str) -> None:
        path = bdir / f"{kind}.bvh"
        path.write_bytes(text if isinstance(text, bytes) else text.encode())
        out = bdir / f"{kind}_out.npz"
        cases.append(
            Case(
                "bvh",
                kind,
                path,
                load_bvh,
                BodyInputError,
                "teleopit_envs.body.cli:retarget_main",
                ["{file}", "--out", "{out}"],
                tuple(words),
                out=out,
            )
        )

    def with_rows(rows: list[str]) -> str:
        return head + "MOTION\n" + "\n".join(mlines[:2] + rows) + "\n"

    bvh_case("empty", "", "end of file")
    bvh_case("binary", GARBAGE)
    bvh_case("bad_hierarchy", head.replace("}", "", 2) + "MOTION\n" + "\n".join(mlines) + "\n")
    bvh_case("no_root", "HIERARCHY\nFOO Hips\n{\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n0\n", "ROOT")
    bvh_case("channel_mismatch", with_rows([" ".join(row.split()[:-2]) for row in mlines[2:]]), "values")
    bad = mlines[2:]
    bad[3] = bad[3].replace(bad[3].split()[4], "zz", 1)
    bvh_case("non_numeric_motion", with_rows(bad), "zz")
    bad = mlines[2:]
    bad[2] = " ".join(["nan"] + bad[2].split()[1:])
    bvh_case("nan_motion", with_rows(bad), "non-finite")
    bvh_case("frames_mismatch", with_rows(mlines[2:-3]), "Frames")
    bvh_case("truncated", bvh[: len(head) // 2], "line")
    bvh_case("frame_time_zero", head + "MOTION\n" + mlines[0] + "\nFrame Time: 0\n" + "\n".join(mlines[2:]) + "\n", "Frame Time")
    bad = [" ".join(["1e300"] + row.split()[1:]) for row in mlines[2:]]
    bvh_case("huge_root", with_rows(bad), "frame 0", "joint positions")
    zero = "\n".join(("OFFSET 0 0 0" if ln.strip().startswith("OFFSET") else ln) for ln in head.splitlines()) + "\n"
    bvh_case("zero_offsets", zero + "MOTION\n" + "\n".join(mlines) + "\n", "height")

    teleop = (
        "teleopit_teleop.cli:teleop_main",
        ["--input", "replay:{file}", "--robot", "fake", "--camera", "off", "--no-keyboard", "--duration", "0.2"],
    )
    for c in cases:
        if c.loader == "bvh" and c.kind in ("binary", "channel_mismatch", "huge_root", "zero_offsets"):
            c.extra_cli.append(teleop)

    # --- dataset specs: DatasetSpec.load + load_split; CLI `bench tracking --motions SPEC --subset train`
    from teleopit_envs.motion.dataset import DatasetSpec, load_split

    sdir = root / "specs"
    sdir.mkdir(exist_ok=True)
    good_clip = sdir / "good.csv"
    good_clip.write_text(good)

    def spec_case(kind: str, text: str, *words: str, split: str = "train") -> None:
        path = sdir / f"{kind}.toml"
        for name in ("good.csv", "bad.csv", "nosuch.csv"):  # absolute: the CLI resolves against TELEOPIT_DATA
            text = text.replace(f'"{name}"', f'"{sdir / name}"')
        path.write_text(text)

        def load(p: Path, split=split) -> object:
            return load_split(split, spec=DatasetSpec.load(p), root=sdir)

        out = sdir / f"{kind}_out"
        cases.append(
            Case(
                "spec",
                kind,
                path,
                load,
                MotionFileError,
                "benchmarks.bench_tracking:main",
                ["--motions", "{file}", "--subset", split, "--out", "{out}"],
                tuple(words),
                out=out,
            )
        )

    spec_case("toml_syntax", "[splits.train\nclips = [", "TOML")
    spec_case("unknown_split", '[splits.train]\nclips = [{ file = "good.csv" }]\n', "nosuch", split="nosuch")
    spec_case("bad_range", '[splits.train]\nclips = [{ file = "good.csv", range = [0.8, 0.2] }]\n', "range", "0.8")
    spec_case("range_not_pair", '[splits.train]\nclips = [{ file = "good.csv", range = "all" }]\n', "range", "all")
    spec_case("range_text", '[splits.train]\nclips = [{ file = "good.csv", range = ["a", "b"] }]\n', "range")
    spec_case("missing_file_key", "[splits.train]\nclips = [{ range = [0.0, 1.0] }]\n", "file")
    spec_case("file_not_string", "[splits.train]\nclips = [{ file = 3 }]\n", "file", "3")
    spec_case("missing_file", '[splits.train]\nclips = [{ file = "nosuch.csv" }]\n', "nosuch.csv")
    spec_case("clips_not_list", '[splits.train]\nclips = "good.csv"\n', "clips")
    spec_case(
        "overlap",
        '[splits.train]\nclips = [{ file = "good.csv", range = [0.0, 0.6] }]\n'
        '[splits.val]\nclips = [{ file = "good.csv", range = [0.5, 1.0] }]\n',
        "overlap",
    )
    spec_case("unknown_field", '[splits.train]\nclips = [{ file = "good.csv", rnage = [0.0, 0.5] }]\n', "rnage")
    spec_case("bad_clip_inside", '[splits.train]\nclips = [{ file = "bad.csv" }]\n', "bad.csv")
    (sdir / "bad.csv").write_text("1,2,3\n")
    spec_case("empty", "", "train")
    for c in cases:
        if c.id in ("spec-bad_range", "spec-missing_file"):
            c.extra_cli.append(train)

    # --- hand recordings: hands.recordings.load_recording; CLI `bench hands --recording FILE`
    from teleopit_envs.hands.recordings import load_recording

    hdir = root / "hands"
    hdir.mkdir(exist_ok=True)
    rng = np.random.default_rng(0)
    kp = np.array([np.r_[[[0, 0, 0]], rng.normal(0, 0.05, (20, 3))] for _ in range(10)])

    def hand_case(kind: str, name: str, content: bytes | Callable[[Path], None], *words: str) -> None:
        path = hdir / name
        if callable(content):
            content(path)
        else:
            path.write_bytes(content)
        out = hdir / f"{kind}_out"
        cases.append(
            Case(
                "hand",
                kind,
                path,
                load_recording,
                RecordingError,
                "teleopit_envs.hands.cli:bench_hands_main",
                [
                    "--recording",
                    "{file}",
                    "--out",
                    "{out}",
                    "--hands",
                    "inspire_dfq_right",
                    "--methods",
                    "ours",
                    "--max-frames",
                    "2",
                    "--no-plots",
                ],
                tuple(words),
                out=out,
            )
        )

    hand_case("npz_garbage", "garbage.npz", GARBAGE, "npz")
    hand_case("npz_empty", "empty.npz", b"", "npz")
    hand_case("npz_missing_keypoints", "nokp.npz", lambda p: npz(p, {"fps": np.array(30.0)}), "keypoints")
    hand_case("npz_wrong_shape", "shape.npz", lambda p: npz(p, {"keypoints": kp[:, :20]}), "keypoints", "(10, 20, 3)")
    hand_case("npz_fps_nan", "fpsnan.npz", lambda p: npz(p, {"keypoints": kp, "fps": np.array(np.nan)}), "fps", "nan")
    hand_case("npz_fps_negative", "fpsneg.npz", lambda p: npz(p, {"keypoints": kp, "fps": np.array(-30.0)}), "fps", "-30")
    hand_case("npz_fps_array", "fpsarr.npz", lambda p: npz(p, {"keypoints": kp, "fps": np.array([30.0, 60.0])}), "fps")
    hand_case("npz_all_nan", "allnan.npz", lambda p: npz(p, {"keypoints": np.full_like(kp, np.nan)}), "usable")
    hand_case("npz_object", "object.npz", lambda p: npz(p, {"keypoints": np.array([[object()]] * 3, dtype=object)}), "keypoints")
    hand_case("pkl_garbage", "garbage.pkl", GARBAGE, "load key")
    hand_case("pkl_empty", "empty.pkl", b"", "pickle")
    hand_case("pkl_forbidden_global", "evil.pkl", lambda p: write_pkl(p, [_Evil()]), "os", "system")
    hand_case("pkl_not_a_list", "dict.pkl", lambda p: write_pkl(p, {"a": 1}), "list", "dict")
    hand_case("pkl_truncated", "trunc.pkl", pickle.dumps(list(kp))[:200], "pickle")
    hand_case("mcap_garbage", "garbage.mcap", GARBAGE, "MCAP")
    hand_case("mcap_truncated", "trunc.mcap", lambda p: p.write_bytes(_xr_mcap_bytes()[:600]), "MCAP")
    hand_case("mcap_no_xr_raw", "noraw.mcap", lambda p: _robot_only_mcap(p), "/xr/raw")
    hand_case("unknown_suffix", "rec.txt", b"1 2 3", ".txt")

    # --- teleop sessions: session.load_session; CLI `retarget-session FILE --out OUT` (+ `teleop --input replay:FILE`)
    from teleopit_teleop.bridge.tracking import encode_tracking
    from teleopit_teleop.recording import topics as TP
    from teleopit_teleop.recording.mcap_writer import McapRecorder
    from teleopit_teleop.session import load_session
    from teleopit_teleop.synthetic import synthetic_operator

    tdir = root / "sessions"
    tdir.mkdir(exist_ok=True)
    op = synthetic_operator(duration_s=0.5)
    wire = [encode_tracking(f) for f in op.frames]
    header = json.dumps({"format": "teleopit-xr-session", "version": 1, "rate_hz": 72.0})
    body = [json.dumps({"t": t, "value": v}) for t, v in zip(op.times_s, wire)]

    def session_case(kind: str, name: str, content: bytes | str | Callable[[Path], None], *words: str) -> None:
        path = tdir / name
        if callable(content):
            content(path)
        elif isinstance(content, str):
            path.write_text(content)
        else:
            path.write_bytes(content)
        out = tdir / f"{kind}_out.npz"
        cases.append(
            Case(
                "session",
                kind,
                path,
                load_session,
                SessionError,
                "teleopit_teleop.session_clip:main",
                ["{file}", "--out", "{out}"],
                tuple(words),
                out=out,
            )
        )

    session_case("empty", "empty.jsonl", "", "header")
    session_case("header_not_json", "nojson.jsonl", "hello\n" + "\n".join(body), "header")
    session_case("wrong_format", "format.jsonl", json.dumps({"format": "other"}) + "\n" + "\n".join(body), "format", "other")
    session_case("binary", "binary.jsonl", GARBAGE, "utf-8")
    session_case("gz_garbage", "garbage.jsonl.gz", GARBAGE, "gzip")
    session_case("gz_truncated", "trunc.jsonl.gz", gzip.compress(("\n".join([header] + body)).encode())[:400], "ended")
    for kind, rate in (("rate_text", '"fast"'), ("rate_nan", "NaN"), ("rate_negative", "-72"), ("rate_huge", "1e300")):
        session_case(kind, f"{kind}.jsonl", header.replace("72.0", rate) + "\n" + "\n".join(body), "rate_hz")
    session_case("no_usable_message", "nomsg.jsonl", header + "\n" + "\n".join('{"t": 0, "value": 5}' for _ in body), "usable")
    nan_t = body[:3] + [json.dumps({"t": float("nan"), "value": wire[3]})] + body[4:]
    session_case("time_nan", "tnan.jsonl", header + "\n" + "\n".join(nan_t), "t", "nan")
    huge_t = body[:3] + [json.dumps({"t": 1e300, "value": wire[3]})] + body[4:]
    session_case("time_huge", "thuge.jsonl", header + "\n" + "\n".join(huge_t), "t", "1e+300")
    back_t = body[:3] + [json.dumps({"t": -5.0, "value": wire[3]})] + body[4:]
    session_case("time_backwards", "tback.jsonl", header + "\n" + "\n".join(back_t), "t", "-5")

    def mcap_session(p: Path, n: int | None = None, topic: str = TP.XR_RAW, times=None) -> None:
        with McapRecorder(p) as rec:
            for k, v in enumerate(wire[:n]):
                t = int(1e9 + k * 1e9 / 72) if times is None else times[k]
                rec.write(topic, TP.xr_raw_msg(t, v) if topic == TP.XR_RAW else TP.event_msg(t, "x"), t)

    session_case("mcap_garbage", "garbage.mcap", GARBAGE, "MCAP")
    session_case("mcap_empty", "empty.mcap", b"", "MCAP")
    good_mcap = tdir / "good.mcap"
    mcap_session(good_mcap)
    raw = good_mcap.read_bytes()
    session_case("mcap_truncated", "trunc.mcap", raw[: len(raw) // 2], "MCAP")
    session_case("mcap_no_xr_raw", "noraw.mcap", lambda p: mcap_session(p, topic=TP.EVENTS), "/xr/raw")
    session_case(
        "mcap_huge_time",
        "mhuge.mcap",
        lambda p: mcap_session(p, times=[int(1e9 + k * 1e7) if k != 3 else 2**63 - 1 for k in range(len(wire))]),
        "time",
    )
    for c in cases:
        if c.loader == "session" and c.kind in ("gz_garbage", "time_nan", "mcap_garbage", "rate_text"):
            c.extra_cli.append(("teleopit_teleop.cli:xr_send_main", ["{file}", "--port", "1", "--duration", "0.1"]))
        if c.loader == "session" and c.kind in ("rate_nan", "time_huge", "mcap_truncated", "binary"):
            c.extra_cli.append(
                (
                    "teleopit_teleop.cli:teleop_main",
                    ["--input", "replay:{file}", "--robot", "fake", "--camera", "off", "--no-keyboard", "--duration", "0.2"],
                )
            )

    # --- recorded sessions for the LeRobot export / inspect: lerobot_export.read_session;
    #     CLI `export-lerobot FILE --out OUT` and `recording inspect FILE`
    from teleopit_teleop.lerobot_export import read_session

    ldir = root / "lerobot"
    ldir.mkdir(exist_ok=True)

    def robot_session(p: Path, state=lambda k: np.sin(0.1 * k + np.arange(43.0)), n: int = 40, width: int = 43) -> None:
        with McapRecorder(p) as rec:
            for k in range(n):
                t = int(1e9 + k * 33_333_333)
                qs = np.asarray(state(k), dtype=float)
                ref = np.concatenate([[0.0, 0.0, 0.78, 1.0, 0.0, 0.0, 0.0], np.zeros(width)])
                rec.write(
                    TP.ROBOT_STATE,
                    TP.robot_state_msg(t, qs, np.zeros(len(qs)), np.zeros(3), np.array([1.0, 0, 0, 0]), "MOCAP"),
                    t,
                )
                rec.write(TP.REFERENCE_ACTION, TP.reference_action_msg(t, ref), t)

    def lerobot_case(kind: str, content: bytes | Callable[[Path], None], *words: str) -> None:
        path = ldir / f"{kind}.mcap"
        if callable(content):
            content(path)
        else:
            path.write_bytes(content)
        out = ldir / f"{kind}_out"
        cases.append(
            Case(
                "lerobot",
                kind,
                path,
                read_session,
                ExportError,
                "teleopit_teleop.lerobot_export:main",
                ["{file}", "--out", "{out}"],
                tuple(words),
                out=out,
                extra_cli=[("teleopit_teleop.recording.inspect:main", ["{file}"])],
            )
        )

    lerobot_case("garbage", GARBAGE, "MCAP")
    lerobot_case("empty", b"", "MCAP")
    for c in cases[-2:]:  # `recording repair` on what is not an MCAP at all (an unfinished one is its job)
        c.extra_cli.append(("teleopit_teleop.cli:recording_repair_main", ["{file}", "--out", "{out}.mcap"]))
    good_rec = ldir / "good_rec.mcap"
    robot_session(good_rec)
    raw = good_rec.read_bytes()
    lerobot_case("truncated", raw[: len(raw) // 2], "MCAP")
    lerobot_case("no_ticks", lambda p: mcap_session(p), "/robot/state")

    lerobot_case("nan_state", lambda p: _raw_json_session(p, nan_at=7), "joint_pos", "NaN", "tick 7")
    lerobot_case("width_varies", lambda p: robot_session(p, lambda k: np.zeros(43 if k < 20 else 41)), "width")
    lerobot_case("non_numeric_state", lambda p: _text_state_session(p), "joint_pos")
    # --- policy files: agents.policy.TrackingPolicy.load / load_policy; CLI `play --policy FILE`, `bench tracking --policy FILE`
    from teleopit_agents.policy import load_policy
    from teleopit_envs.paths import ASSETS_DIR

    pdir = root / "policies"
    pdir.mkdir(exist_ok=True)
    real_pt = (ASSETS_DIR / "policies" / "g1track.pt").read_bytes()

    def policy_case(kind: str, name: str, content: bytes, *words: str, sidecar: str | None = None) -> None:
        path = pdir / name
        path.write_bytes(content)
        if sidecar is not None:
            path.with_suffix(".json").write_text(sidecar)
        out = pdir / f"{kind}_out"
        cases.append(
            Case(
                "policy",
                kind,
                path,
                load_policy,
                ValueError,
                "teleopit_agents.play:main",
                ["--policy", "{file}", "--seconds", "0.1"],
                tuple(words),
                out=out,
                extra_cli=[
                    (
                        "benchmarks.bench_tracking:main",
                        ["--policy", "{file}", "--motions", "builtin", "--subset", "b", "--out", "{out}"],
                    )
                ],
            )
        )

    policy_case("pt_garbage", "garbage.pt", GARBAGE, "TorchScript")
    policy_case("pt_empty", "empty.pt", b"", "TorchScript")
    policy_case("pt_truncated", "trunc.pt", real_pt[: len(real_pt) // 2], "TorchScript")
    policy_case("pt_bad_sidecar", "sidecar.pt", real_pt, ".json", "JSON", sidecar="{not json")
    policy_case("pt2_garbage", "garbage.pt2", GARBAGE, "torch.export")
    policy_case("onnx_garbage", "garbage.onnx", GARBAGE, "ONNX")
    policy_case("unknown_suffix", "policy.bin", b"x", ".bin")
    for c in cases:
        if c.id in ("policy-pt_truncated", "policy-pt2_garbage"):
            c.extra_cli.append(
                (
                    "teleopit_teleop.cli:teleop_main",
                    ["--policy", "{file}", "--robot", "fake", "--camera", "off", "--no-keyboard", "--duration", "0.2"],
                )
            )
    return cases


def _xr_mcap_bytes() -> bytes:
    """A finished session with a few ``/xr/raw`` messages of the synthetic operator."""
    import tempfile

    from teleopit_teleop.bridge.tracking import encode_tracking
    from teleopit_teleop.recording import topics as TP
    from teleopit_teleop.recording.mcap_writer import McapRecorder
    from teleopit_teleop.synthetic import synthetic_operator

    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "s.mcap"
        with McapRecorder(p) as rec:
            for k, f in enumerate(synthetic_operator(duration_s=0.3).frames):
                t = int(1e9 + k * 1e9 / 72)
                rec.write(TP.XR_RAW, TP.xr_raw_msg(t, encode_tracking(f)), t)
        return p.read_bytes()


def _robot_only_mcap(p: Path) -> None:
    from teleopit_teleop.recording import topics as TP
    from teleopit_teleop.recording.mcap_writer import McapRecorder

    with McapRecorder(p) as rec:
        for k in range(5):
            t = int(1e9 + k * 33_333_333)
            rec.write(TP.ROBOT_STATE, TP.robot_state_msg(t, np.zeros(43)), t)


def _raw_json_session(p: Path, nan_at: int, n: int = 20) -> None:
    """A session written with the plain MCAP writer, ``/robot/state`` JSON carrying NaN at tick ``nan_at``
    (the project's recorder refuses NaN; another writer, or a hand-edited file, need not)."""
    from mcap.writer import Writer

    from teleopit_teleop.recording import topics as TP

    with open(p, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("json", "jsonschema", b"{}")
        ch = {t: w.register_channel(t, "json", sid) for t in (TP.ROBOT_STATE, TP.REFERENCE_ACTION)}
        for k in range(n):
            t = int(1e9 + k * 33_333_333)
            q = [0.1] * 43
            if k == nan_at:
                q[2] = float("nan")
            state = {"timestamp_ns": t, "joint_pos": q, "mode": "MOCAP"}
            ref = {"timestamp_ns": t, "action": [0.0, 0.0, 0.78, 1.0, 0.0, 0.0, 0.0] + [0.0] * 43}
            w.add_message(ch[TP.ROBOT_STATE], log_time=t, data=json.dumps(state).encode(), publish_time=t)
            w.add_message(ch[TP.REFERENCE_ACTION], log_time=t, data=json.dumps(ref).encode(), publish_time=t)
        w.finish()


def _text_state_session(p: Path) -> None:
    from teleopit_teleop.recording import topics as TP
    from teleopit_teleop.recording.mcap_writer import McapRecorder

    with McapRecorder(p) as rec:
        for k in range(10):
            t = int(1e9 + k * 33_333_333)
            msg = TP.robot_state_msg(t, np.zeros(43), np.zeros(43), np.zeros(3), np.array([1.0, 0, 0, 0]), "MOCAP")
            msg["joint_pos"] = ["x"] * 43
            rec.write(TP.ROBOT_STATE, msg, t)
            rec.write(TP.REFERENCE_ACTION, TP.reference_action_msg(t, np.zeros(50)), t)


def zip_bytes(files: dict[str, bytes]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        for k, v in files.items():
            z.writestr(k, v)
    return buf.getvalue()


# ---------------------------------------------------------------------------------------------- running a case

HANG_S = 120.0  # generous: a hang, not a speed test


class Hang(Exception):
    """A case ran past :data:`HANG_S`."""


def _alarm(seconds: float):
    import contextlib
    import signal

    @contextlib.contextmanager
    def guard():
        def handler(signum, frame):
            raise Hang(f"ran past {seconds:g} s")

        old = signal.signal(signal.SIGALRM, handler)
        signal.setitimer(signal.ITIMER_REAL, seconds)
        try:
            yield
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, old)

    return guard()


def _names_file(text: str, case: Case) -> bool:
    return str(case.path) in text or case.path.name in text


def _missing_words(text: str, case: Case) -> list[str]:
    low = text.lower()
    return [w for w in case.words if w.lower() not in low]


def run_loader(case: Case) -> tuple[str, str]:
    """(verdict, detail): ok | traceback (another exception) | silent (no error) | hang | unnamed (no file / field)."""
    import traceback
    import warnings

    try:
        with _alarm(HANG_S), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            case.load(case.path)
    except Hang as exc:
        return "hang", str(exc)
    except case.exc as exc:
        msg = str(exc)
        if "\n" in msg.strip():
            return "unnamed", f"several lines: {msg!r}"
        if not _names_file(msg, case) or _missing_words(msg, case):
            return "unnamed", f"{msg} (missing {'the file' if not _names_file(msg, case) else _missing_words(msg, case)})"
        return "ok", msg
    except BaseException as exc:  # noqa: BLE001 - classify it
        return "traceback", f"{type(exc).__name__}: {exc} | {traceback.format_exc(limit=-2).splitlines()[-3:]}"
    return "silent", "no error"


def _has_nan(path: Path) -> bool:
    """Any NaN in a written clip / parquet / json under ``path``."""
    files = [path] if path.is_file() else list(path.rglob("*")) if path.is_dir() else []
    for f in files:
        if f.suffix == ".npz":
            with np.load(f, allow_pickle=False) as z:
                if any(np.issubdtype(z[k].dtype, np.floating) and not np.isfinite(z[k]).all() for k in z):
                    return True
        elif f.suffix == ".parquet":
            import pyarrow.parquet as pq

            for row in pq.read_table(f).to_pylist():
                for v in row.values():
                    try:
                        a = np.asarray(v, dtype=float)
                    except (TypeError, ValueError):
                        continue  # text columns
                    if not np.isfinite(a).all():
                        return True
    return False


def run_cli(case: Case, spec: str, argv: list[str]) -> tuple[str, str]:
    """(verdict, detail) of one CLI run, in process, stdout / stderr captured."""
    import contextlib
    import logging
    import traceback
    import warnings

    out, err = io.StringIO(), io.StringIO()
    handler = logging.StreamHandler(err)
    logging.getLogger().addHandler(handler)
    rc: object = None
    try:
        with _alarm(HANG_S), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                rc = call_cli(spec, argv)
            except SystemExit as exc:
                rc = exc.code
    except Hang as exc:
        return "hang", str(exc)
    except BaseException as exc:  # noqa: BLE001
        return "traceback", f"{type(exc).__name__}: {exc} | {traceback.format_exc(limit=-2).splitlines()[-3:]}"
    finally:
        logging.getLogger().removeHandler(handler)
    text = err.getvalue()
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lower().startswith("warning:")]
    if case.out is not None and case.out.exists() and _has_nan(case.out):
        return "silent", f"rc {rc}: NaN written to {case.out}"
    if "Traceback" in text:
        return "traceback", text[-600:]
    if rc == 0:
        return "silent", f"rc 0; stdout {out.getvalue()[-300:]!r}"
    if rc != 2:
        return "unnamed", f"rc {rc}; stderr {text[-400:]!r}; stdout {out.getvalue()[-200:]!r}"
    if len(lines) != 1:
        return "unnamed", f"{len(lines)} stderr lines: {lines[:4]}"
    if not _names_file(lines[0], case) or _missing_words(lines[0], case):
        return (
            "unnamed",
            f"{lines[0]} (missing {'the file' if not _names_file(lines[0], case) else _missing_words(lines[0], case)})",
        )
    return "ok", lines[0]


def main() -> int:
    import collections
    import sys
    import tempfile
    import time

    only = sys.argv[1:]
    with tempfile.TemporaryDirectory() as tmp:
        cases = build_corpus(Path(tmp))
        tally: collections.Counter = collections.Counter()
        n_runs = 0
        for case in cases:
            if only and not any(o in case.id for o in only):
                continue
            t0 = time.perf_counter()
            v, d = run_loader(case)
            tally["loader " + v] += 1
            print(f"{case.id:<36} loader {v:<9} {d[:220]}", flush=True)
            for spec, argv in case.cli_runs():
                v, d = run_cli(case, spec, argv)
                n_runs += 1
                tally["cli " + v] += 1
                print(f"{'':<36} {spec.split(':')[0].rsplit('.', 1)[-1]:<6} {v:<9} {d[:220]}", flush=True)
            print(f"{'':<36} ({time.perf_counter() - t0:.1f} s)", flush=True)
        per = collections.Counter(c.loader for c in cases if not only or any(o in c.id for o in only))
        print(f"{sum(per.values())} cases ({dict(per)}), {n_runs} CLI runs; {dict(sorted(tally.items()))}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
