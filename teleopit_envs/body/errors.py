"""Errors of the body-retargeting package."""

from __future__ import annotations

from teleopit_envs.errors import TeleopitEnvsError


class BodyInputError(TeleopitEnvsError, ValueError):
    """A human-motion input (BVH file, PICO frame, mapping config) was refused.

    The message names the file (or source), the field or line, and the bad value.
    """
