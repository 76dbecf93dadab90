"""Optional dependencies (the ``pyproject.toml`` extras): imported here, by name, where a feature needs one.

The one place an optional package is imported inside a function: :func:`require` imports it and, when it is
missing, raises :class:`MissingExtraError` naming the extra that installs it, so every message says the same
thing the same way. Base dependencies are imported at the top of their modules.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from teleopit_envs.errors import TeleopitEnvsError


class MissingExtraError(TeleopitEnvsError, ImportError):
    """An optional dependency is not installed; the message names the extra (``pip install -e '.[extra]'``)."""


def install_hint(extra: str) -> str:
    """The command that installs ``extra`` into this checkout."""
    return f"pip install -e '.[{extra}]'"


def require(module: str, extra: str, purpose: str, hint: str | None = None) -> ModuleType:
    """Import the optional ``module`` or raise :class:`MissingExtraError`.

    Args:
        module: the dotted module to import (``"onnxruntime"``, ``"dm_control.viewer"``).
        extra: the ``pyproject.toml`` extra that brings it (``"export"``, ``"dmc"``).
        purpose: what needs it, the start of the message (``"running an ONNX policy"``).
        hint: the install line, where :func:`install_hint` of ``extra`` is not the whole story.

    Raises:
        MissingExtraError: ``"{purpose} needs {module}, which is not installed: {hint}"``.
    """
    try:
        return importlib.import_module(module)
    except ImportError as err:
        raise MissingExtraError(f"{purpose} needs {module}, which is not installed: {hint or install_hint(extra)}") from err
