"""``teleopit data inspect PATH``: a clip's duration, fps, joint ranges, trims and the FK foot-height check.

A refused file gets one line on stderr (``REFUSED FILE: ...``) and the exit status is 2.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import numpy as np

from teleopit_envs.motion.errors import MotionFileError
from teleopit_envs.motion.fk import foot_heights
from teleopit_envs.motion.loaders import find_motion_files, load_motion
from teleopit_envs.robots.g1_limits import joint_limits


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="teleopit data inspect", description=__doc__.splitlines()[0])
    parser.add_argument("paths", nargs="+", type=Path, help="motion files or folders")
    args = parser.parse_args(argv)

    refused = 0
    for root in args.paths:
        files = find_motion_files(root) if root.exists() else [root]
        for path in files:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                try:
                    clip = load_motion(path)
                except (MotionFileError, OSError) as exc:
                    msg = str(exc) if str(path) in str(exc) else f"{path}: {exc}"
                    print(f"REFUSED {msg}", file=sys.stderr)  # one line naming the file, field and value
                    refused += 1
                    continue
            feet = foot_heights(clip)
            lo, hi = joint_limits(clip.joint_names)
            jmin, jmax = clip.joint_pos.min(0), clip.joint_pos.max(0)
            use = np.maximum((jmax - jmin) / (hi - lo), 0)
            print(f"{path}")
            print(f"  name {clip.name}  frames {clip.num_frames}  fps {clip.fps:.3f}  duration {clip.duration:.2f} s")
            print(
                f"  root z [{clip.root_pos[:, 2].min():.3f}, {clip.root_pos[:, 2].max():.3f}] m  "
                f"travel {np.linalg.norm(clip.root_pos[-1, :2] - clip.root_pos[0, :2]):.2f} m"
            )
            print(f"  foot sole height (FK) min {feet.min():.3f} m  max {feet.max():.3f} m")
            widest = np.argsort(-use)[:3]
            print("  widest joint ranges: " + ", ".join(f"{clip.joint_names[j]} [{jmin[j]:.2f}, {jmax[j]:.2f}]" for j in widest))
            for note in clip.notes:
                print(f"  note: {note}")
    return 2 if refused else 0


if __name__ == "__main__":
    sys.exit(main())
