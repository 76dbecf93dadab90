"""Errors of the motion library."""

from teleopit_envs.errors import TeleopitEnvsError


class MotionFileError(TeleopitEnvsError, ValueError):
    """A motion file was refused; the message names the file, frame or field, and the problem."""
