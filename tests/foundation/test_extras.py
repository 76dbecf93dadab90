"""teleopit_envs.extras.require: the one way an optional dependency is imported."""

from __future__ import annotations

import json
import sys

import pytest

from teleopit_envs.extras import MissingExtraError, install_hint, require


def test_require_returns_the_module():
    assert require("json", "dev", "reading JSON") is json


def test_a_missing_module_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "onnxruntime", None)  # import onnxruntime -> ImportError
    with pytest.raises(MissingExtraError) as err:
        require("onnxruntime", "export", "running an ONNX policy")
    assert str(err.value) == "running an ONNX policy needs onnxruntime, which is not installed: pip install -e '.[export]'"
    assert isinstance(err.value, ImportError) and isinstance(err.value.__cause__, ImportError)


def test_a_hint_replaces_the_install_line(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(MissingExtraError, match=r"--collector ray needs ray, which is not installed: pip install 'ray>=2.9'$"):
        require("ray", "ray", "--collector ray", hint="pip install 'ray>=2.9'")
    assert install_hint("dmc") == "pip install -e '.[dmc]'"
