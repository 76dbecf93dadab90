"""Checks that refuse bad motion data with a message naming the file, frame and problem.

Nothing is half-loaded: a check either returns a (possibly trimmed / normalised) clip with its
warnings in ``clip.notes``, or raises :class:`MotionFileError`.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from teleopit_envs.motion.clip import MotionClip
from teleopit_envs.motion.errors import MotionFileError
from teleopit_envs.motion.fk import foot_heights
from teleopit_envs.robots.g1_limits import joint_limits


@dataclass(frozen=True)
class ValidationConfig:
    """Thresholds of :func:`validate_clip`."""

    quat_norm_tol: float = 0.05  # refuse beyond, normalise (with a warning) within
    glitch_jump_m: float = 0.3  # root jump between two frames that counts as a glitch
    max_end_glitch_frames: int = 3  # glitches this close to an end are trimmed, deeper ones refused
    joint_limit_tol: float = 1e-3  # rad
    clip_to_limits: bool = False
    min_foot_height_m: float = -0.10  # feet below this: a sign of a wrong quaternion order
    check_feet: bool = True
    # physical plausibility (issue 20): thresholds well outside every clip in the shared data (docs in the test)
    min_root_height_m: float = -0.10  # pelvis below the floor
    max_root_height_m: float = 3.0  # the highest real clip (a BONES-SEED flip) peaks at 1.14 m
    max_inverted_share: float = 0.5  # frames with the pelvis up axis pointing down (real clips: <= 0.15)
    max_root_speed_m_s: float = 10.0  # between two frames, after the glitch trimming (real clips: <= 6.8)
    max_joint_speed_rad_s: float = 100.0  # between two frames (real clips: <= 37)
    max_joint_excess_rad: float = 0.5  # beyond a joint limit: refused, not clipped (real clips: <= 0.02)


def _warn(notes: list[str], msg: str) -> None:
    notes.append(msg)
    warnings.warn(msg, stacklevel=3)


def validate_clip(clip: MotionClip, cfg: ValidationConfig = ValidationConfig()) -> MotionClip:
    """Validate and repair what may be repaired (see module doc).

    Raises:
        MotionFileError: NaN/inf, non-unit quaternions, a glitch inside the clip, feet far below the floor.
    """
    src = clip.source or clip.name
    notes = list(clip.notes)
    for field in ("root_pos", "root_quat_wxyz", "joint_pos"):
        arr = getattr(clip, field)
        bad = ~np.isfinite(arr).all(axis=1)
        if bad.any():
            frame = int(np.argmax(bad))
            raise MotionFileError(f"{src}: frame {frame}: field {field} holds NaN or inf ({int(bad.sum())} bad frames)")

    norm = np.linalg.norm(clip.root_quat_wxyz, axis=1)
    off = np.abs(norm - 1.0)
    if (off > cfg.quat_norm_tol).any():
        frame = int(np.argmax(off > cfg.quat_norm_tol))
        raise MotionFileError(
            f"{src}: frame {frame}: root quaternion norm {norm[frame]:.4f} is not unit (tolerance {cfg.quat_norm_tol})"
        )
    quat = clip.root_quat_wxyz / norm[:, None]
    if (off > 1e-3).any():
        _warn(notes, f"{src}: root quaternions normalised (largest norm error {off.max():.4f} at frame {int(np.argmax(off))})")

    start, stop = 0, clip.num_frames
    jumps = np.nonzero(np.linalg.norm(np.diff(clip.root_pos, axis=0), axis=1) > cfg.glitch_jump_m)[0]
    for j in jumps:  # jump between frame j and j+1
        if j < cfg.max_end_glitch_frames:
            start = max(start, int(j) + 1)
        elif j >= clip.num_frames - 1 - cfg.max_end_glitch_frames:
            stop = min(stop, int(j) + 1)
        else:
            raise MotionFileError(
                f"{src}: frame {int(j) + 1}: root jumps {np.linalg.norm(clip.root_pos[j + 1] - clip.root_pos[j]):.2f} m "
                f"inside the clip (glitch threshold {cfg.glitch_jump_m} m)"
            )
    if start > 0:
        _warn(notes, f"{src}: trimmed glitch frame(s) 0..{start - 1} at the start (root jump > {cfg.glitch_jump_m} m)")
    if stop < clip.num_frames:
        _warn(
            notes, f"{src}: trimmed glitch frame(s) {stop}..{clip.num_frames - 1} at the end (root jump > {cfg.glitch_jump_m} m)"
        )
    if stop - start < 2:
        raise MotionFileError(f"{src}: fewer than 2 frames left after trimming glitches")

    joint_pos = clip.joint_pos
    if clip.joint_names:
        lo, hi = joint_limits(clip.joint_names)
        below = joint_pos < lo - cfg.joint_limit_tol
        above = joint_pos > hi + cfg.joint_limit_tol
        viol = below | above
        if viol.any():
            excess = np.maximum(lo - joint_pos, joint_pos - hi)
            f, j = np.unravel_index(int(np.argmax(excess)), excess.shape)
            kept = excess[start:stop]  # glitch frames trimmed above are not judged
            if kept.max() > cfg.max_joint_excess_rad:
                kf, kj = np.unravel_index(int(np.argmax(kept)), kept.shape)
                raise MotionFileError(
                    f"{src}: frame {kf + start}: field joint_pos: {clip.joint_names[kj]} = "
                    f"{joint_pos[kf + start, kj]:.4g} rad, {kept[kf, kj]:.3g} rad outside its limit "
                    f"[{lo[kj]:.3f}, {hi[kj]:.3f}] "
                    f"(refused beyond {cfg.max_joint_excess_rad} rad: wrong units or columns?)"
                )
            msg = (
                f"{src}: {int(viol.any(axis=1).sum())} frames outside joint limits; worst {clip.joint_names[j]} "
                f"by {excess[f, j]:.3f} rad at frame {f}"
            )
            if cfg.clip_to_limits:
                joint_pos = np.clip(joint_pos, lo, hi)
                msg += " (clipped to the limits)"
            _warn(notes, msg)

    out = MotionClip(
        clip.name,
        clip.fps,
        clip.root_pos[start:stop],
        quat[start:stop],
        joint_pos[start:stop],
        clip.joint_names,
        clip.source,
        tuple(notes),
    )
    check_plausible(out, cfg, src, start)
    if cfg.check_feet:
        feet = foot_heights(out)
        low = feet.min(axis=1)
        if (low < cfg.min_foot_height_m).any():
            frame = int(np.argmin(low))
            raise MotionFileError(
                f"{src}: frame {frame + start}: foot {-low[frame]:.2f} m below the floor; "
                "a sign of a wrong quaternion order (x,y,z,w vs w,x,y,z) or units"
            )
    return out


def check_plausible(clip: MotionClip, cfg: ValidationConfig = ValidationConfig(), src: str = "", first: int = 0) -> None:
    """Refuse a physically impossible clip: root height, an upside-down pelvis, root / joint speeds.

    ``first`` is the frame index of ``clip``'s frame 0 in the file (after a trim), for the messages.

    Raises:
        MotionFileError: naming the frame, the field and the value.
    """
    src = src or clip.source or clip.name
    z = clip.root_pos[:, 2]
    for bad, bound, what in (
        (z < cfg.min_root_height_m, cfg.min_root_height_m, "below"),
        (z > cfg.max_root_height_m, cfg.max_root_height_m, "above"),
    ):
        if bad.any():
            f = int(np.argmax(bad))
            raise MotionFileError(
                f"{src}: frame {f + first}: field root_pos: root height {z[f]:.4g} m is {what} "
                f"{bound} m ({int(bad.sum())} frames; units or axes?)"
            )
    q = clip.root_quat_wxyz
    up_z = 1.0 - 2.0 * (q[:, 1] ** 2 + q[:, 2] ** 2)  # world z of the pelvis z axis
    share = float((up_z < 0.0).mean())
    if share > cfg.max_inverted_share:
        f = int(np.argmax(up_z < 0.0))
        raise MotionFileError(
            f"{src}: frame {f + first}: field root_quat: pelvis upside down in {100 * share:.0f} % of the "
            f"frames (limit {100 * cfg.max_inverted_share:.0f} %); a sign of a quaternion read in the wrong "
            "order (w,x,y,z vs x,y,z,w: declare the folder's order in assets/datasets/csv_formats.toml; "
            "acrobatic = true for a clip that does turn over)"
        )
    speed = np.linalg.norm(np.diff(clip.root_pos, axis=0), axis=1) * clip.fps
    if len(speed) and speed.max() > cfg.max_root_speed_m_s:
        f = int(np.argmax(speed > cfg.max_root_speed_m_s))
        raise MotionFileError(
            f"{src}: frame {f + 1 + first}: field root_pos: root speed {speed[f]:.3g} m/s "
            f"(limit {cfg.max_root_speed_m_s:g} m/s at {clip.fps:g} fps; frame rate or units?)"
        )
    jspeed = np.abs(np.diff(clip.joint_pos, axis=0)) * clip.fps
    if jspeed.size and jspeed.max() > cfg.max_joint_speed_rad_s:
        f = int(np.argmax((jspeed > cfg.max_joint_speed_rad_s).any(axis=1)))
        j = int(np.argmax(jspeed[f]))
        name = clip.joint_names[j] if clip.joint_names else f"joint {j}"
        raise MotionFileError(
            f"{src}: frame {f + 1 + first}: field joint_pos: {name} moves {jspeed[f, j]:.3g} rad/s "
            f"(limit {cfg.max_joint_speed_rad_s:g} rad/s at {clip.fps:g} fps)"
        )
