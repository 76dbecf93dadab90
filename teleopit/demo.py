"""The main job (for now): PD replay of a motion clip on the simulated G1, written to an MP4.

Left: the root driven kinematically (welded to the reference) and the 29 joints under the paper's PD
model (targets = the reference joints). Right: the free-base robot under the same PD replay, labelled
"no policy": the paper's gains cannot hold a free-base G1, it falls within about 1.5 s, which is why the
learned tracker exists. The translucent blue figure is the reference.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

import imageio
import mujoco
import numpy as np

from teleopit_envs.math.quat import apply_inverse, slerp
from teleopit_envs.motion.fk import build_reference
from teleopit_envs.motion.loaders import load_motion
from teleopit_envs.motion.synthetic import builtin_clips
from teleopit_envs.paths import data_root
from teleopit_envs.render import SceneRenderer, ensure_headless_gl, label
from teleopit_envs.robots.g1_model import G1Indices, build_g1_model, build_kinematic_model


@dataclass(frozen=True)
class PDReplayResult:
    """Per control step: the root height of the welded and of the free robot, and the free robot's fall time."""

    welded_root_z: np.ndarray
    free_root_z: np.ndarray
    fall_time_s: float | None
    max_joint_error_welded: float


def default_demo_clip():
    """A shared LAFAN1 walk when the data is there, else the built-in arm-swing clip."""

    root = data_root()
    if root is not None and (root / "motions/g1_lafan1_csv/walk1_subject1.csv").exists():
        return load_motion(root / "motions/g1_lafan1_csv/walk1_subject1.csv")
    return next(c for c in builtin_clips() if c.name == "arm_swings")


def pd_replay(clip, seconds: float = 6.0, video: Path | None = None, fps_video: int = 25, size=(400, 304)) -> PDReplayResult:
    """Run the two PD replays side by side (and render them when ``video`` is given)."""
    ref = build_reference(clip, fps=50.0)
    model = build_g1_model()
    idx = G1Indices.from_model(model)
    welded, free = mujoco.MjData(model), mujoco.MjData(model)
    decimation = int(round(1.0 / (50.0 * model.opt.timestep)))
    steps = min(int(seconds * 50), ref.num_frames - 1)

    def set_ref_state(d, k):
        d.qpos[:3], d.qpos[3:7] = ref.root_pos[k], ref.root_quat[k]
        d.qpos[idx.qpos_adr] = ref.joint_pos[k]
        d.qvel[:] = 0.0
        d.qvel[:3] = ref.root_lin_vel[k]
        d.qvel[3:6] = _world_to_body(ref.root_quat[k], ref.root_ang_vel[k])
        d.qvel[idx.dof_adr] = ref.joint_vel[k]
        mujoco.mj_forward(model, d)

    set_ref_state(welded, 0)
    set_ref_state(free, 0)
    renderer = None
    frames = []
    if video is not None:
        renderer = SceneRenderer(model, width=size[0], height=size[1], ghost_model=build_kinematic_model())
    wz, fz, err = [], [], 0.0
    fall = None
    every = max(1, int(round(50 / fps_video)))
    for k in range(steps):
        for d in (welded, free):
            d.ctrl[idx.actuator_ids] = ref.joint_pos[k + 1]
        for s in range(decimation):
            a = (s + 1) / decimation
            # Welded root: position and velocity written from the reference every physics step.
            welded.qpos[:3] = (1 - a) * ref.root_pos[k] + a * ref.root_pos[k + 1]

            welded.qpos[3:7] = slerp(ref.root_quat[k], ref.root_quat[k + 1], a)
            welded.qvel[:3] = ref.root_lin_vel[k]
            welded.qvel[3:6] = _world_to_body(ref.root_quat[k], ref.root_ang_vel[k])
            mujoco.mj_step(model, welded)
            mujoco.mj_step(model, free)
        wz.append(float(welded.qpos[2]))
        fz.append(float(free.qpos[2]))
        err = max(err, float(np.abs(welded.qpos[idx.qpos_adr] - ref.joint_pos[k + 1]).max()))
        if fall is None and free.qpos[2] < 0.45:
            fall = (k + 1) / 50.0
        if renderer is not None and k % every == 0:
            ghost = np.zeros(model.nq)
            ghost[:3], ghost[3:7] = ref.root_pos[k + 1], ref.root_quat[k + 1]
            ghost[idx.qpos_adr] = ref.joint_pos[k + 1]

            left = label(renderer.render(welded, ghost), "root welded to reference, PD joints")
            right = label(renderer.render(free, ghost), "free base, PD replay: no policy")
            frames.append(np.concatenate([left, right], axis=1))
    if renderer is not None:
        video.parent.mkdir(parents=True, exist_ok=True)
        imageio.mimwrite(video, frames, fps=fps_video, codec="libx264", macro_block_size=8)
        renderer.close()
    return PDReplayResult(np.array(wz), np.array(fz), fall, err)


def _world_to_body(quat_wxyz: np.ndarray, vec_w: np.ndarray) -> np.ndarray:
    return apply_inverse(quat_wxyz, vec_w)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="teleopit demo", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out/demo.mp4"))
    parser.add_argument("--clip", type=Path, default=None, help="a motion file (default: LAFAN1 walk, else built-in)")
    parser.add_argument("--seconds", type=float, default=6.0)
    args = parser.parse_args(argv)

    ensure_headless_gl()
    if args.clip is not None:
        clip = load_motion(args.clip)
    else:
        clip = default_demo_clip()
    result = pd_replay(clip, seconds=args.seconds, video=args.out)
    print(f"clip {clip.name} ({clip.source}): {args.seconds:.1f} s of PD replay -> {args.out}")
    print(f"  welded root: max joint tracking error {result.max_joint_error_welded:.3f} rad")
    fall = f"fell after {result.fall_time_s:.2f} s" if result.fall_time_s is not None else "did not fall"
    print(f"  free base, no policy: {fall} (root height {result.free_root_z.min():.2f} m at lowest)")
    return 0
