"""Re-export: :class:`XRFrame` lives in :mod:`teleopit_envs.xr.frame` (the body and hand readers build from it too)."""

from teleopit_envs.xr.frame import ControllerFrame, HandFrame, XRFrame

__all__ = ["ControllerFrame", "HandFrame", "XRFrame"]
