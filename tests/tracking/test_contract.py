"""The policy contract: round trip, our exports' derived contract, and mismatches refused by name."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from teleopit_envs.robots import g1_constants as g1
from teleopit_envs.tracking import twist2 as tw
from teleopit_envs.tracking.config import G1TrackCfg
from teleopit_envs.tracking.contract import (
    ContractMismatchError,
    PolicyContract,
    cfg_from_contract,
    check_cfg,
    check_setup,
    contract_from_export_meta,
    paper_contract,
)

ASSETS = Path(__file__).resolve().parents[2] / "assets" / "policies"
SHA = "0" * 64


def test_round_trip_through_json():
    for c in (paper_contract(xml_sha256=SHA), tw.contract_g1_mjlab(), tw.contract_twist2_xml()):
        back = PolicyContract.from_dict(json.loads(json.dumps(c.to_dict())))
        assert back == c


def test_paper_contract_is_what_the_env_does():
    c = paper_contract(xml_sha256=SHA)
    cfg = G1TrackCfg()
    assert (c.control_dt, c.physics_dt, c.history_length, c.obs_dim) == (cfg.control_dt, cfg.physics_dt, cfg.history_length, 167)
    assert c.actuation.kind == "position_actuator" and c.actuation.action_clip == cfg.action_clip
    assert np.allclose(c.actuation.kp, g1.kp_array()) and np.allclose(c.actuation.default_joint_pos, g1.default_joint_pos())
    assert c.history_order == "oldest_first_with_current"


@pytest.mark.parametrize("name", ["g1track", "g1track_teleop"])
def test_existing_exports_without_contract_get_the_paper_contract(name):
    meta = json.loads((ASSETS / f"{name}.json").read_text())
    c = contract_from_export_meta(meta, str(ASSETS / f"{name}.pt"))
    assert c.observation == "teleopit_g1track" and c.robot.xml_sha256 == meta["g1_xml_sha256"] and c.name == name


def test_contract_key_wins_over_derivation():
    c = tw.contract_g1_mjlab()
    assert contract_from_export_meta({"g1_xml_sha256": SHA, "contract": c.to_dict()}) == c


def test_malformed_contract_names_the_field():
    d = paper_contract(xml_sha256=SHA).to_dict()
    del d["control_dt"]
    with pytest.raises(ContractMismatchError, match="'control_dt'"):
        PolicyContract.from_dict(d, "x.json")
    d = paper_contract(xml_sha256=SHA).to_dict()
    d["actuation"]["kp"] = [1.0] * 28
    with pytest.raises(ContractMismatchError, match="actuation.kp"):
        PolicyContract.from_dict(d)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"history_length": 5}, "history_length"),
        ({"control_dt": 0.01}, "control_dt"),
        ({"physics_dt": 0.005}, "physics_dt"),
        ({"robot_xml_sha256": "f" * 64}, "robot.xml_sha256"),
        ({"observation": "teleopit_g1track"}, "observation"),
    ],
)
def test_mismatch_is_refused_by_name(kwargs, field):
    c = tw.contract_g1_mjlab()
    with pytest.raises(ContractMismatchError, match=f"'{field}'") as exc:
        check_setup(c, "test", **kwargs)
    assert exc.value.field == field


def test_actuation_mismatch_is_refused_by_name():
    c = tw.contract_g1_mjlab()
    other = dataclasses.replace(c.actuation, kd=tw.KD_SIM2SIM)
    with pytest.raises(ContractMismatchError, match="'actuation.kd'"):
        check_setup(c, actuation=other)


def test_env_cfg_built_from_contract_and_checked(monkeypatch):
    import teleopit_envs.tracking.contract as ct

    monkeypatch.setattr(ct, "robot_xml_sha256", lambda name: tw.G1_MJLAB_XML_SHA256)
    c = tw.contract_g1_mjlab()
    cfg = cfg_from_contract(c, eval=True)
    assert (cfg.physics_dt, cfg.control_dt, cfg.decimation, cfg.actuation) == (0.001, 0.02, 20, c.actuation)
    with pytest.raises(ContractMismatchError, match="'physics_dt'"):
        check_cfg(c, cfg.replace(physics_dt=0.005))
    with pytest.raises(ContractMismatchError, match="'history_length'"):
        check_cfg(c, cfg.replace(history_length=4))
    with pytest.raises(ContractMismatchError, match="'robot.name'"):
        check_cfg(c, cfg.replace(model="twist2-xml"))
    monkeypatch.setattr(ct, "robot_xml_sha256", lambda name: "e" * 64)
    with pytest.raises(ContractMismatchError, match="'robot.xml_sha256'"):
        cfg_from_contract(c, eval=True)


def test_paper_contract_builds_the_default_env_cfg(monkeypatch):
    import teleopit_envs.tracking.contract as ct

    monkeypatch.setattr(ct, "robot_xml_sha256", lambda name: SHA)
    cfg = cfg_from_contract(paper_contract(xml_sha256=SHA), eval=True)
    assert cfg == G1TrackCfg(eval=True)  # actuation None: the paper's position actuators
