"""``teleopit view --task g1track [--policy P]``: a dm task in dm_control's interactive viewer, the policy acting.

The viewer (``dm_control.viewer``) needs a display: without one the command exits 2 and says why. It draws
with GLFW, so ``MUJOCO_GL`` is set to ``glfw`` for this process whatever the shell exported (the project's
``MUJOCO_GL=egl`` is for offscreen rendering). Without ``--policy`` the action is the middle of the action
range (for the G1: PD targets at the default pose). The viewer starts running (Space pauses) and stops at the
end of an episode (Backspace starts the next); ``--steps N`` closes it after N steps or at the end of the first
episode. The line printed at the end gives the steps, episodes and the return (``repr``, so that a headless
rollout can be compared exactly).
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import sys
from pathlib import Path

import numpy as np

from teleopit_agents.policy import TrackingPolicy

TASK_NAMES = ("g1track", "g1track-nohistory", "g1track-norewind", "handretarget")  # teleopit_envs.dm.TASKS


def display_error() -> str | None:
    """Why no window can open here, or None."""
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return ("needs a display for dm_control's viewer (neither DISPLAY nor WAYLAND_DISPLAY is set); headless, "
                "use `teleopit play --video out.mp4` or teleopit_envs.dm's env.physics.render()")  # fmt: skip
    return None


def _use_glfw() -> str | None:
    """Select GLFW for dm_control and OpenGL (before either is imported); why GLFW cannot start, or None."""
    os.environ["MUJOCO_GL"] = "glfw"
    if os.environ.get("PYOPENGL_PLATFORM") == "egl":  # set by teleopit_envs.render.ensure_headless_gl for EGL
        del os.environ["PYOPENGL_PLATFORM"]
    import glfw

    errors: list[str] = []
    glfw.set_error_callback(lambda code, text: errors.append(text.decode() if isinstance(text, bytes) else str(text)))
    if not glfw.init():
        shown = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
        return f"GLFW could not open the display {shown!r} ({'; '.join(errors) or 'no reason given'})"
    glfw.set_error_callback(None)
    return None


class EpisodeCounter:
    """The env as the viewer sees it, counting steps, episodes and the return.

    With ``max_steps`` > 0 the first episode ends (``done``) when the env ends it or at step ``max_steps``,
    which is returned as ``LAST`` (a truncation) so that the viewer's runtime takes no further step.
    """

    def __init__(self, env, max_steps: int = 0):
        self.env, self.max_steps = env, int(max_steps)
        self.steps = self.episodes = 0
        self.total_reward = 0.0
        self.ended_by = "window closed"

    def __getattr__(self, name):  # physics, action_spec, observation_spec, ...
        return getattr(self.env, name)

    def reset(self):
        self.episodes += 1
        return self.env.reset()

    def step(self, action):
        import dm_env

        ts = self.env.step(action)
        if ts.first():
            self.episodes += 1
            return ts
        self.steps += 1
        self.total_reward += float(ts.reward)
        if self.max_steps and ts.last():
            self.ended_by = "terminated" if ts.discount == 0.0 else "truncated"
        elif self.max_steps and self.steps >= self.max_steps:
            self.ended_by = f"{self.steps} steps"
            ts = ts._replace(step_type=dm_env.StepType.LAST)  # a truncation (discount 1): the viewer steps no further
        return ts

    @property
    def done(self) -> bool:
        return self.ended_by != "window closed"


def _policy_fn(path: Path | None):
    """``time_step -> action`` from an exported tracking policy, or None (the viewer's midpoint action)."""
    if path is None:
        return None

    policy = TrackingPolicy.load(path)
    return lambda time_step: policy.act_from_env_obs(time_step.observation).astype(np.float32)


def launch(env: EpisodeCounter, policy, title: str) -> None:
    """dm_control's viewer on ``env`` until its window closes or ``env.done``."""
    from dm_control.viewer import application

    class _Closed(Exception):
        pass

    class _Application(application.Application):
        # dm_control's viewer starts paused and has no public stop or start: it is started running here (Space
        # still pauses), and _tick, the per-frame hook of its event loop, ends the loop once env.done.
        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self._pause_subject.toggle()

        def _tick(self):
            super()._tick()
            if env.done:
                raise _Closed

    try:
        _Application(title=title, width=1024, height=768).launch(environment_loader=lambda: env, policy=policy)
    except _Closed:
        pass


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="teleopit view", description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="g1track", choices=TASK_NAMES)
    parser.add_argument("--policy", type=Path, default=None, help="an exported tracking policy (.pt / .pt2), e.g. "
                        "assets/policies/g1track.pt; default: the middle of the action range")  # fmt: skip
    parser.add_argument("--motions", default="builtin", help="tracking tasks: clips, a motion file/folder or a dataset spec")
    parser.add_argument("--train", action="store_true", help="tracking tasks: training mode (noise, randomisation, pushes)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--steps", type=int, default=0, help="close after N steps or the first episode's end (0: never)")
    args = parser.parse_args(argv)
    tracking = args.task.startswith("g1track")
    reason = display_error()
    if reason is None and args.policy is not None and not tracking:
        reason = f"--policy is a G1 tracking policy; task {args.task!r} takes no policy"
    if reason is None and args.policy is not None and not args.policy.exists():
        reason = f"{args.policy}: no such policy file"
    if reason is None and importlib.util.find_spec("dm_control") is None:
        reason = 'dm-control is not installed (pip install -e ".[dmc]")'
    if reason is None:
        reason = _use_glfw()
    if reason is not None:
        print(f"teleopit view: {reason}", file=sys.stderr)
        return 2
    from teleopit_envs.dm import load

    kwargs = {"motions": args.motions, "eval": not args.train} if tracking else {}
    env = EpisodeCounter(load(args.task, seed=args.seed, **kwargs), args.steps)
    launch(env, _policy_fn(args.policy), f"teleopit view: {args.task}")
    who = f"policy {args.policy}" if args.policy else "no policy (mid-range action)"
    print(f"teleopit view: {args.task}, {env.steps} steps, {env.episodes} episode(s), return {env.total_reward!r}, "
          f"{who}; ended: {env.ended_by}")  # fmt: skip
    env.close()
    return 0
