"""Where the project finds data, robot models and its cache.

Resolution order (first hit wins):

* data root: ``$TELEOPIT_DATA``, else ``<project root>/../shared/data`` when it exists,
  else ``None`` (callers fall back to the project's built-in synthetic set).
* menagerie root: ``$MENAGERIE_ROOT`` (read by the ``mujoco_menagerie`` package itself),
  else ``<data root>/menagerie`` when it exists.
* cache: ``$TELEOPIT_CACHE``, else ``$XDG_CACHE_HOME/teleopit``, else ``~/.cache/teleopit``.
  Never beside the data (CI's copy of the data is read-only).
"""

from __future__ import annotations

import os
from pathlib import Path

from teleopit_envs.errors import TeleopitEnvsError

PROJECT_ROOT = Path(__file__).resolve().parent.parent
ASSETS_DIR = PROJECT_ROOT / "assets"


class DataNotFoundError(TeleopitEnvsError, FileNotFoundError):
    """A model or data file the caller asked for is not available; the message says how to get it."""


def data_root() -> Path | None:
    """The shared data folder, or ``None`` when there is none."""
    env = os.environ.get("TELEOPIT_DATA")
    if env:
        path = Path(env).expanduser()
        if not path.is_dir():
            raise DataNotFoundError(f"TELEOPIT_DATA={env!r} is not a directory")
        return path
    default = PROJECT_ROOT.parent / "shared" / "data"
    return default if default.is_dir() else None


def menagerie_root() -> Path | None:
    """The local mujoco-menagerie folder, or ``None`` (then the package downloads on first use)."""
    env = os.environ.get("MENAGERIE_ROOT")
    if env:
        return Path(env).expanduser()
    root = data_root()
    if root is not None and (root / "menagerie").is_dir():
        return root / "menagerie"
    return None


def ensure_menagerie_env() -> None:
    """Point ``mujoco_menagerie`` at the local copy when one exists and none is configured."""
    if "MENAGERIE_ROOT" not in os.environ:
        root = menagerie_root()
        if root is not None:
            os.environ["MENAGERIE_ROOT"] = str(root)


def cache_dir(*parts: str) -> Path:
    """A writable cache folder (created on demand)."""
    env = os.environ.get("TELEOPIT_CACHE")
    if env:
        base = Path(env).expanduser()
    else:
        xdg = os.environ.get("XDG_CACHE_HOME")
        base = (Path(xdg).expanduser() if xdg else Path.home() / ".cache") / "teleopit"
    path = base.joinpath(*parts)
    path.mkdir(parents=True, exist_ok=True)
    return path


def require_data(relative: str) -> Path:
    """A path inside the data root, with a clear error when it is missing."""
    root = data_root()
    if root is None:
        raise DataNotFoundError(
            f"'{relative}' needs the shared data folder: set TELEOPIT_DATA to it "
            "(the folder holding menagerie/, hands/, motions/)."
        )
    path = root / relative
    if not path.exists():
        raise DataNotFoundError(f"{path} does not exist (TELEOPIT_DATA={root})")
    return path
