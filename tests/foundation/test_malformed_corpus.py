"""Issue 20 item 5: every loader and CLI turns a malformed file into one named error line (exit 2).

The corpus (``malformed_corpus.py``, one file per failure kind per loader) goes through each file's loader,
which must raise its named exception with the file (and the field / value where meaningful) in the message,
and through its CLI entries in process (``main([...])``), which must return 2 with exactly one error line on
stderr naming the file, no traceback, no output holding NaN, within a generous time bound (a hang fails).
At the time of writing: 121 files in 12 groups, 161 CLI runs (``python tests/foundation/malformed_corpus.py``
prints the table).
"""

from __future__ import annotations

import atexit
import shutil
import tempfile
from collections import Counter
from pathlib import Path

import pytest
from malformed_corpus import build_corpus, run_cli, run_loader

_ROOT = Path(tempfile.mkdtemp(prefix="teleopit-malformed-"))
atexit.register(shutil.rmtree, _ROOT, True)
CASES = build_corpus(_ROOT)
CLI_RUNS = [(c, spec, argv) for c in CASES for spec, argv in c.cli_runs()]


def test_the_corpus_covers_every_loader():
    per = Counter(c.loader for c in CASES)
    assert set(per) >= {
        "motion_csv",
        "motion_pkl",
        "motion_npz",
        "clip_npz",
        "physical",
        "bvh",
        "spec",
        "hand",
        "session",
        "lerobot",
        "policy",
    }
    assert all(n >= 4 for k, n in per.items() if k != "motion_other"), per
    assert len({c.id for c in CASES}) == len(CASES)  # one file per kind per loader


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_loader_refuses_with_a_named_error(case):
    verdict, detail = run_loader(case)
    assert verdict == "ok", f"{case.id}: loader {verdict}: {detail}"


@pytest.mark.parametrize(
    "case,spec,argv", CLI_RUNS, ids=[f"{c.id}-{spec.split(':')[0].rsplit('.', 1)[-1]}" for c, spec, _ in CLI_RUNS]
)
def test_cli_exits_2_with_one_named_line(case, spec, argv):
    verdict, detail = run_cli(case, spec, argv)
    assert verdict == "ok", f"{case.id} via {spec}: {verdict}: {detail}"


def test_every_real_clip_passes_the_plausibility_checks(data_root):
    """No clip of the shared data (nor the project's own) is refused by the root-height, upside-down, speed and
    joint-excess checks (their thresholds keep a margin: root z 0.05-1.14 m, <= 15 % of frames upside down,
    root <= 6.8 m/s, joints <= 37 rad/s and <= 0.02 rad past a limit, measured when they were added)."""
    import warnings

    from teleopit_envs.motion.loaders import find_motion_files, load_motion
    from teleopit_envs.motion.synthetic import BUILTIN_DIR

    files = find_motion_files(data_root / "motions") + find_motion_files(BUILTIN_DIR)
    assert len(files) >= 60
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for f in files:
            load_motion(f)


def test_save_clip_never_writes_nan(tmp_path):
    import numpy as np

    from teleopit_envs.motion.clip import MotionClip, save_clip
    from teleopit_envs.motion.errors import MotionFileError

    joints = np.zeros((3, 29))
    joints[1, 4] = np.nan
    clip = MotionClip("c", 30.0, np.zeros((3, 3)), np.tile([1.0, 0, 0, 0], (3, 1)), joints)
    with pytest.raises(MotionFileError, match=r"c\.npz: not written: .*joint_pos holds NaN/inf from frame 1"):
        save_clip(clip, tmp_path / "c.npz")
    assert not (tmp_path / "c.npz").exists()
