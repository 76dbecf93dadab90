"""Loading policy files and checkpoints without running code from them.

``torch.export.load`` unpickles parts of a ``.pt2`` archive (its sample inputs with a fallback to
``weights_only=False``, any weight or constant marked ``use_pickle``, custom-object constants) and hands
symbolic-shape strings to ``sympy.sympify`` (an ``eval``); an AOTInductor archive carries a shared library.
:func:`load_exported_program` therefore

1. checks the archive first (:func:`check_pt2_archive`): only the members a plain ``torch.export.save`` of a
   tensor-only program writes, no weight or constant stored as a pickle or an object, every symbolic
   expression made only of shape symbols, integers, operators and a short list of sympy function names;
2. loads it with ``TORCH_FORCE_WEIGHTS_ONLY_LOAD=1``, so every ``torch.load`` inside (the sample inputs
   included) runs PyTorch's restricted weights-only unpickler, with no fallback.

Checkpoints (:func:`load_checkpoint`) load weights-only, with numpy arrays and dtypes (the RNG state) the
only globals allowed besides tensors. TorchScript ``.pt`` files are read by TorchScript's own C++ unpickler,
which builds only TorchScript types; ONNX files are protobuf (no pickle). A refused file raises
:class:`UnsafePolicyFileError` naming the file and the reason.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import zipfile
from pathlib import Path, PurePosixPath

import numpy as np
import torch

from teleopit_agents.errors import TeleopitAgentsError


class UnsafePolicyFileError(TeleopitAgentsError, ValueError):
    """A policy or checkpoint file that could run code when loaded (or is not what it claims)."""


#: Archive members (after the archive's one top folder) that ``torch.export.save`` writes for a tensor-only program.
_PT2_MEMBERS = (
    re.compile(r"archive_format"),
    re.compile(r"archive_version"),
    re.compile(r"byteorder"),
    re.compile(r"\.data/version"),
    re.compile(r"\.data/serialization_id"),
    re.compile(r"models/[A-Za-z0-9_]+\.json"),
    re.compile(r"data/sample_inputs/[A-Za-z0-9_]+\.pt"),
    re.compile(r"data/weights/(weight_\d+|[A-Za-z0-9_]+_weights_config\.json)"),
    re.compile(r"data/constants/(tensor_\d+|constant_\d+|[A-Za-z0-9_]+_constants_config\.json)"),
)
#: Names a symbolic-shape expression may use (sympy constructors and torch's integer shape functions).
_SYMPY_NAMES = frozenset(
    {
        "Symbol",
        "Integer",
        "Add",
        "Mul",
        "Max",
        "Min",
        "FloorDiv",
        "Mod",
        "PythonMod",
        "CleanDiv",
        "CeilToInt",
        "FloorToInt",
        "ModularIndexing",
        "Where",
        "positive",
        "integer",
        "nonnegative",
        "True",
        "False",
        "oo",
    }
)
_EXPR_CHARS = re.compile(r"^[A-Za-z0-9_ +\-*/(),=.]*$")
_SYMBOL_LITERAL = re.compile(r"'s\d+'|\"s\d+\"")
_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def check_sympy_expression(expr: str, where: str) -> None:
    """Refuse a symbolic-shape string that is anything but shape symbols, integers and allowed functions."""
    bare = _SYMBOL_LITERAL.sub("0", expr)
    if not _EXPR_CHARS.match(bare) or "__" in bare:
        raise UnsafePolicyFileError(f"{where}: symbolic expression {expr[:80]!r} has characters a shape never has")
    for name in _IDENT.findall(bare):
        if name not in _SYMPY_NAMES and not re.fullmatch(r"s\d+", name):
            raise UnsafePolicyFileError(f"{where}: symbolic expression {expr[:80]!r} names {name!r}, not a shape function")


def _walk_expr_strings(node, out: list[str]) -> None:
    if isinstance(node, dict):
        for k, v in node.items():
            if k == "expr_str" and isinstance(v, str):
                out.append(v)
            else:
                _walk_expr_strings(v, out)
    elif isinstance(node, list):
        for v in node:
            _walk_expr_strings(v, out)


def check_pt2_archive(path: str | Path) -> None:
    """Refuse a ``.pt2`` that ``torch.export.load`` could run code from (module docstring).

    Raises:
        UnsafePolicyFileError: naming the file and the member or field.
    """
    path = Path(path)
    try:
        zf = zipfile.ZipFile(path)
    except (zipfile.BadZipFile, OSError) as exc:
        raise UnsafePolicyFileError(f"{path}: not a torch.export archive ({exc})") from None
    with zf:
        names = [n for n in zf.namelist() if not n.endswith("/")]
        tops = {PurePosixPath(n).parts[0] for n in names}
        if len(tops) != 1:
            raise UnsafePolicyFileError(f"{path}: expected one top folder in the archive, found {sorted(tops)[:5]}")
        top = tops.pop()
        for n in names:
            rel = n[len(top) + 1 :]
            if not any(p.fullmatch(rel) for p in _PT2_MEMBERS):
                raise UnsafePolicyFileError(
                    f"{path}: archive member {rel!r} is not part of a tensor-only exported program "
                    "(refused: it could be a pickle or a compiled library)"
                )
        for n in names:
            rel = n[len(top) + 1 :]
            if rel.endswith("_config.json"):
                try:
                    config = json.loads(zf.read(n)).get("config", {})
                except (json.JSONDecodeError, UnicodeDecodeError, AttributeError) as exc:
                    raise UnsafePolicyFileError(f"{path}: {rel} is not valid JSON ({exc})") from None
                for fqn, meta in config.items():
                    if not isinstance(meta, dict) or meta.get("use_pickle") or meta.get("tensor_meta") is None:
                        raise UnsafePolicyFileError(
                            f"{path}: {rel} entry {fqn!r} is stored as a pickle or an object, not as raw tensor bytes (refused)"
                        )
            elif rel.startswith("models/"):
                try:
                    program = json.loads(zf.read(n))
                except (json.JSONDecodeError, UnicodeDecodeError) as exc:
                    raise UnsafePolicyFileError(f"{path}: {rel} is not valid JSON ({exc})") from None
                exprs: list[str] = []
                _walk_expr_strings(program, exprs)
                for e in exprs:
                    check_sympy_expression(e, f"{path}: {rel}")


@contextlib.contextmanager
def _weights_only_everywhere():
    """``torch.load`` calls inside run weights-only whatever their callers ask (no ``weights_only=False`` fallback)."""
    old = os.environ.get("TORCH_FORCE_WEIGHTS_ONLY_LOAD")
    os.environ["TORCH_FORCE_WEIGHTS_ONLY_LOAD"] = "1"
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("TORCH_FORCE_WEIGHTS_ONLY_LOAD", None)
        else:
            os.environ["TORCH_FORCE_WEIGHTS_ONLY_LOAD"] = old


def load_exported_program(path: str | Path):
    """``torch.export.load`` of a checked archive, weights-only throughout."""
    check_pt2_archive(path)
    try:
        with _weights_only_everywhere():
            return torch.export.load(str(path))
    except UnsafePolicyFileError:
        raise
    except Exception as exc:  # noqa: BLE001 - any failure of the restricted load: one error naming the file
        raise UnsafePolicyFileError(
            f"{path}: cannot load as a weights-only exported program: {str(exc).splitlines()[0][:200]}"
        ) from None


def _numpy_globals() -> list:
    dtypes = [getattr(np.dtypes, n) for n in dir(np.dtypes) if n.endswith("DType") and n != "ObjectDType"]
    return [np._core.multiarray._reconstruct, np._core.multiarray.scalar, np.ndarray, np.dtype, *dtypes]


def load_checkpoint(path: str | Path) -> dict:
    """A training checkpoint, weights-only (tensors, containers, numbers, strings, numpy arrays).

    Raises:
        UnsafePolicyFileError: the file holds anything else (a pickled object), naming the file.
    """
    path = Path(path)
    try:
        with torch.serialization.safe_globals(_numpy_globals()):
            ck = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise
    except Exception as exc:  # noqa: BLE001 - a refused global or a corrupt file: one error naming the file
        first = next(
            (line.strip() for line in str(exc).splitlines() if "WeightsUnpickler error" in line), str(exc).splitlines()[0]
        )
        raise UnsafePolicyFileError(f"{path}: refused as a checkpoint (weights-only load): {first[:240]}") from None
    if not isinstance(ck, dict):
        raise UnsafePolicyFileError(f"{path}: a checkpoint is a dict, got {type(ck).__name__}")
    return ck
