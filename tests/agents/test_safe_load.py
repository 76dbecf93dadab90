"""No policy file or checkpoint can run code when loaded: crafted files that would write a marker write none.

Each payload is first shown to work (a plain ``pickle.loads`` / ``torch.load(weights_only=False)`` of it
writes the marker), then loaded the way the project loads that kind of file.
"""

from __future__ import annotations

import io
import json
import pickle
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch

from teleopit_agents.policy import TrackingPolicy, load_policy
from teleopit_agents.safe_load import UnsafePolicyFileError, check_sympy_expression, load_checkpoint

POLICIES = Path(__file__).resolve().parents[2] / "assets" / "policies"


class Marker:
    """Unpickling this touches ``path``: the stand-in for arbitrary code."""

    def __init__(self, path: Path):
        self.path = str(path)

    def __reduce__(self):
        return (Path.touch, (Path(self.path),))


def payload(marker: Path) -> bytes:
    return pickle.dumps(Marker(marker))


def torch_payload(marker: Path) -> bytes:
    buf = io.BytesIO()
    torch.save({"x": Marker(marker)}, buf)
    return buf.getvalue()


def rewrite_zip(src: Path, dst: Path, replace: dict[str, bytes]) -> None:
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            for suffix, new in replace.items():
                if item.filename.endswith(suffix):
                    data = new
            zout.writestr(item, data)
        for name, new in replace.items():
            if name.startswith("+"):
                zout.writestr(name[1:], new)


def test_payload_works_when_unpickled(tmp_path):
    marker = tmp_path / "proof"
    torch.load(io.BytesIO(torch_payload(marker)), weights_only=False)
    assert marker.exists()


def test_pt2_with_pickled_sample_inputs_runs_nothing(tmp_path):
    marker = tmp_path / "marker"
    bad = tmp_path / "g1track_teleop.pt2"
    rewrite_zip(POLICIES / "g1track_teleop.pt2", bad, {"data/sample_inputs/model.pt": torch_payload(marker)})
    with pytest.raises(UnsafePolicyFileError, match="g1track_teleop.pt2"):
        TrackingPolicy.load(bad)
    assert not marker.exists()


def test_pt2_with_a_weight_marked_as_pickle_runs_nothing(tmp_path):
    marker = tmp_path / "marker"
    src = POLICIES / "g1track_teleop.pt2"
    with zipfile.ZipFile(src) as z:
        cfg_name = next(n for n in z.namelist() if n.endswith("model_weights_config.json"))
        cfg = json.loads(z.read(cfg_name))
    first = next(iter(cfg["config"]))
    cfg["config"][first]["use_pickle"] = True
    weight = cfg["config"][first]["path_name"]
    bad = tmp_path / "p.pt2"
    rewrite_zip(
        src, bad, {"model_weights_config.json": json.dumps(cfg).encode(), f"data/weights/{weight}": torch_payload(marker)}
    )
    with pytest.raises(UnsafePolicyFileError, match="stored as a pickle"):
        TrackingPolicy.load(bad)
    assert not marker.exists()


def test_pt2_with_an_extra_member_or_an_eval_string_is_refused(tmp_path):
    src = POLICIES / "g1track_teleop.pt2"
    bad = tmp_path / "extra.pt2"
    rewrite_zip(src, bad, {"+g1track_teleop/data/aotinductor/model.so": b"\x7fELF"})
    with pytest.raises(UnsafePolicyFileError, match="aotinductor"):
        TrackingPolicy.load(bad)
    with zipfile.ZipFile(src) as z:
        name = next(n for n in z.namelist() if n.endswith("models/model.json"))
        text = z.read(name).decode()
    marker = tmp_path / "marker"
    evil = text.replace("Symbol('s3', positive=True, integer=True)", f"__import__('pathlib').Path('{marker}').touch()")
    assert evil != text
    bad2 = tmp_path / "eval.pt2"
    rewrite_zip(src, bad2, {"models/model.json": evil.encode()})
    with pytest.raises(UnsafePolicyFileError, match="symbolic expression"):
        TrackingPolicy.load(bad2)
    assert not marker.exists()


def test_sympy_check_accepts_shapes_and_refuses_code():
    check_sympy_expression("Symbol('s3', positive=True, integer=True)", "x")
    check_sympy_expression("2*s3 + FloorDiv(s7, 2)", "x")
    for bad in ("__import__('os')", "s3.__class__", "open('f')", "eval('1')", "Symbol('x; import os')"):
        with pytest.raises(UnsafePolicyFileError):
            check_sympy_expression(bad, "x")


def test_torchscript_with_a_pickle_payload_runs_nothing(tmp_path):
    marker = tmp_path / "marker"
    bad = tmp_path / "g1track_teleop.pt"
    rewrite_zip(POLICIES / "g1track_teleop.pt", bad, {"/data.pkl": payload(marker), "/constants.pkl": payload(marker)})
    with pytest.raises(Exception):  # noqa: B017 - TorchScript's C++ unpickler refuses unknown globals
        TrackingPolicy.load(bad)
    assert not marker.exists()


def test_onnx_with_a_pickle_payload_runs_nothing(tmp_path):
    pytest.importorskip("onnxruntime")
    marker = tmp_path / "marker"
    bad = tmp_path / "p.onnx"
    bad.write_bytes(payload(marker))
    with pytest.raises(Exception):  # noqa: B017 - not a protobuf model
        load_policy(bad)
    assert not marker.exists()


def test_checkpoint_loads_weights_only(tmp_path):
    marker = tmp_path / "marker"
    bad = tmp_path / "checkpoint.pt"
    torch.save({"cfg": {}, "actor": Marker(marker)}, bad)
    with pytest.raises(UnsafePolicyFileError, match="checkpoint.pt"):
        load_checkpoint(bad)
    from teleopit_agents.export import export

    with pytest.raises(UnsafePolicyFileError):
        export(bad, tmp_path / "out", formats=("torchscript",))
    assert not marker.exists()
    good = tmp_path / "good.pt"
    torch.save(
        {"rng": np.random.default_rng(0).bit_generator.state["state"]["state"], "w": torch.ones(2), "a": np.arange(3.0), "n": 3},
        good,
    )
    assert load_checkpoint(good)["n"] == 3


def test_every_shipped_export_and_checkpoint_still_loads():
    for name in ("g1track", "g1track_teleop"):
        for suffix in (".pt", ".pt2"):
            pol = TrackingPolicy.load(POLICIES / f"{name}{suffix}")
            assert pol(np.zeros((1, 167), np.float32), np.zeros((1, 10, 167), np.float32)).shape == (1, 29)
        ck = load_checkpoint(POLICIES / f"{name}_training" / "checkpoint.pt")
        assert {"cfg", "actor", "env_steps"} <= set(ck)


def test_fresh_export_loads_through_the_checks(tmp_path):
    from teleopit_agents.export import export
    from tests.agents.test_export import _checkpoint

    path, _ = _checkpoint(tmp_path)
    written = export(path, tmp_path / "fresh", formats=("torch_export",))
    assert TrackingPolicy.load(written["torch_export"]).contract.observation == "teleopit_g1track"
    shutil.rmtree(tmp_path, ignore_errors=True)
