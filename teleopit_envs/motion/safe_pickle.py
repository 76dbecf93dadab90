"""A restricted unpickler that admits only numpy array reconstruction (never plain ``pickle.load``)."""

from __future__ import annotations

import io
import pickle
from pathlib import Path
from typing import Any

from teleopit_envs.errors import TeleopitEnvsError

_ALLOWED = {
    ("numpy.core.multiarray", "_reconstruct"),
    ("numpy._core.multiarray", "_reconstruct"),
    ("numpy.core.multiarray", "scalar"),
    ("numpy._core.multiarray", "scalar"),
    ("numpy", "ndarray"),
    ("numpy", "dtype"),
    ("numpy.core.numeric", "_frombuffer"),
    ("numpy._core.numeric", "_frombuffer"),
    ("builtins", "bytearray"),
    ("_codecs", "encode"),
}


class UnsafePickleError(TeleopitEnvsError, pickle.UnpicklingError):
    """The pickle references something other than numpy arrays."""


class _NumpyOnlyUnpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str) -> Any:
        if (module, name) in _ALLOWED:
            return super().find_class(module, name)
        raise UnsafePickleError(f"refusing to load {module}.{name}: only numpy arrays are allowed in this pickle")


def load_numpy_pickle(path: str | Path) -> Any:
    """Unpickle ``path`` admitting only numpy arrays, scalars and plain Python containers."""
    path = Path(path)
    data = path.read_bytes()
    try:
        return _NumpyOnlyUnpickler(io.BytesIO(data)).load()
    except UnsafePickleError as exc:
        raise UnsafePickleError(f"{path}: {exc}") from exc
