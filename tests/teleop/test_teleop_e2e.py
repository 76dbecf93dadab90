"""End to end: `teleopit teleop --input replay:builtin --robot sim --record ... --duration 3` and its LeRobot export."""

import dataclasses
import json

import numpy as np
import pytest


@pytest.fixture(scope="module")
def untrained_policy(tmp_path_factory):
    """An untrained tracking policy exported like the shipped one (TorchScript)."""
    import torch

    from teleopit_agents import ppo
    from teleopit_agents.config import NetworkCfg, preset
    from teleopit_agents.export import export

    d = tmp_path_factory.mktemp("policy")
    cfg = dataclasses.replace(preset("cpu"), env_id="Teleopit/G1Track-v0", network=NetworkCfg((32, 32), (32, 32), (8, 8, 4)))
    actor, critic = ppo.make_models(cfg)
    ppo.save_checkpoint(d / "ck.pt", cfg, actor, critic, torch.optim.Adam(actor.parameters()), step=0, iteration=0, lr=1e-3)
    return str(export(d / "ck.pt", d / "g1track", formats=("torchscript",))["torchscript"])


def _read(path):
    from mcap.reader import make_reader

    out = {}
    with open(path, "rb") as fh:
        for _, ch, msg in make_reader(fh).iter_messages():
            out.setdefault(ch.topic, []).append((msg.log_time, json.loads(msg.data)))
    return out


def test_teleop_sim_records_and_exports(untrained_policy, tmp_path, capsys):
    from teleopit_teleop.cli import export_lerobot_main, teleop_main

    rec = tmp_path / "out.mcap"
    summary = tmp_path / "summary.json"
    code = teleop_main(["--input", "replay:builtin", "--robot", "sim", "--record", str(rec), "--viewer", "none",
                        "--duration", "3", "--policy", untrained_policy, "--no-keyboard", "--camera", "off", "--summary-json", str(summary)])  # fmt: skip
    assert code == 0, capsys.readouterr()
    topics = _read(rec)
    states, refs = topics["/robot/state"], topics["/reference/action"]
    assert {len(m["joint_pos"]) for _, m in states} == {43}  # 29 body + 2 x 6 hand + 2 neck
    assert {len(m["action"]) for _, m in refs} == {50}
    span = (states[-1][0] - states[0][0]) * 1e-9
    assert 2.5 <= span <= 3.1 and len(states) >= 60  # --duration from the first state, ~30 Hz
    assert len(topics["/xr/raw"]) > 30 and "Body" in topics["/xr/raw"][0][1]["tracking"]
    kinds = [m["kind"] for _, m in topics["/events"]]
    assert "started" in kinds and "mode" in kinds  # MOCAP entered (auto), possibly DAMPING after a fall
    hands = np.array([m["joint_pos"][29:41] for _, m in states])
    assert np.ptp(hands, axis=0).max() > 0.05  # the hands move
    neck = np.array([m["joint_pos"][41:43] for _, m in states])
    assert np.ptp(neck, axis=0).max() > 0.02  # the view moves
    ref_hands = np.array([m["action"][36:48] for _, m in refs])
    assert np.ptp(ref_hands, axis=0).max() > 0.05
    s = json.loads(summary.read_text())
    # the loops ran and fed each other (their rates under load are `bench teleop`'s figures, not a test's)
    assert s["loops"]["robot_link"]["ticks"] > 60 and s["policy_steps"] > 20

    out = tmp_path / "ds"
    assert export_lerobot_main([str(rec), "--out", str(out), "--chunk", "4"]) == 0
    import pyarrow.parquet as pq

    table = pq.read_table(out / "data" / "chunk-000" / "file-000.parquet")
    assert np.array(table.column("observation.state").to_pylist()).shape[1:] == (43,)
    assert np.array(table.column("action").to_pylist()).shape[1:] == (50,)
    assert np.array(table.column("action.policy").to_pylist()).shape[1:] == (4, 52)
    info = json.loads((out / "meta" / "info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["total_frames"] == table.num_rows
    eps = pq.read_table(out / "meta" / "episodes" / "chunk-000" / "file-000.parquet").to_pylist()
    assert eps[0]["length"] == table.num_rows


def test_export_policy_column_round_trips(tmp_path):
    from teleopit_teleop.policy_action import from_policy_action, policy_action_chunks

    t = np.linspace(0, 1, 20)
    yaw = 0.5 * t
    ref = np.zeros((20, 50))
    ref[:, 0], ref[:, 1], ref[:, 2] = t, 0.2 * t, 0.78
    ref[:, 3], ref[:, 6] = np.cos(yaw / 2), np.sin(yaw / 2)
    ref[:, 7:] = np.sin(t)[:, None]
    chunks = policy_action_chunks(ref, 5)
    np.testing.assert_allclose(from_policy_action(chunks[3], ref[3])[:, :], ref[3:8], atol=1e-9)


def test_export_rejects_bad_input(tmp_path, capsys):
    from teleopit_teleop.cli import export_lerobot_main

    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not an mcap")
    assert export_lerobot_main([str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "repair" in capsys.readouterr().err
