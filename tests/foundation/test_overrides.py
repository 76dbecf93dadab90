"""The one override grammar (teleopit_envs.overrides): CLI text pairs for TrainCfg, typed keys for G1TrackCfg,
``__`` = ``.``, one error type, and the env overrides the shipped checkpoints store."""

from __future__ import annotations

from pathlib import Path

import pytest

from teleopit_agents.config import PPOCfg, TrainCfg, apply_overrides, preset
from teleopit_envs.errors import TeleopitEnvsError
from teleopit_envs.overrides import OverrideError, apply_text_overrides, parse_value
from teleopit_envs.tracking.config import G1TrackCfg

ASSETS = Path(__file__).resolve().parents[2] / "assets" / "policies"


def test_text_pairs_parse_against_the_current_value():
    cfg = apply_overrides(preset("cpu"), ["ppo.lr=3e-4", "num_envs=64", "motions=clips/a.npz", "split=none"])
    assert cfg.ppo.lr == 3e-4 and cfg.num_envs == 64 and cfg.motions == "clips/a.npz" and cfg.split is None
    cfg = apply_overrides(cfg, ["reward_clip_min=-0.5", "network.actor_hidden=[64, 32]", "ppo.mirror=True"])
    assert cfg.reward_clip_min == -0.5 and cfg.network.actor_hidden == (64, 32) and cfg.ppo.mirror is True
    cfg = apply_overrides(cfg, ["env_overrides=(('adaptive__enabled', True),)", "log_dir=none"])
    assert cfg.env_overrides == (("adaptive__enabled", True),) and cfg.log_dir is None
    assert apply_overrides(cfg, ["ppo__epochs=3"]).ppo.epochs == 3  # __ is . here too
    assert apply_overrides(cfg, ["seed=1", "seed=2"]).seed == 2  # in turn
    assert parse_value("x", "s") == "x" and parse_value("(1, 2)", None) == (1, 2) and parse_value("a b", None) == "a b"
    assert apply_text_overrides is not None and PPOCfg().lr == 5e-4  # the defaults untouched


def test_typed_keys_dotted_or_double_underscore():
    base = G1TrackCfg()
    a = base.replace(rewards__clip_min=0.0, **{"rewards.survival": 1.0, "adaptive__enabled": True})
    assert a.rewards.clip_min == 0.0 and a.rewards.survival == 1.0 and a.adaptive.enabled
    assert a.rewards.action_rate == base.rewards.action_rate and base.rewards.survival == 3.0
    whole = base.replace(rewards=a.rewards, rewards__survival=2.0)  # a whole field, then its nested keys
    assert whole.rewards.clip_min == 0.0 and whole.rewards.survival == 2.0


@pytest.mark.parametrize(
    "call",
    [
        lambda: apply_overrides(preset("cpu"), ["bogus=1"]),
        lambda: apply_overrides(preset("cpu"), ["ppo.bogus=1"]),
        lambda: apply_overrides(preset("cpu"), ["ppo.lr"]),
        lambda: G1TrackCfg().replace(bogus=1),
        lambda: G1TrackCfg().replace(rewards__bogus=1),
    ],
)
def test_one_error_a_type_and_value_error_naming_the_fields(call):
    with pytest.raises(OverrideError) as info:
        call()
    assert isinstance(info.value, TypeError) and isinstance(info.value, ValueError)
    assert isinstance(info.value, TeleopitEnvsError)
    assert "bogus" in str(info.value) or "field=value" in str(info.value)
    if "no field" in str(info.value):
        assert "fields: " in str(info.value)


def test_the_shipped_checkpoints_env_overrides_still_apply():
    """``cfg`` dicts stored in assets/policies/*/checkpoint.pt: load, give the env its keyword overrides, resume with a pair."""
    torch = pytest.importorskip("torch")
    from teleopit_agents.checkpoint import cfg_from_dict

    paths = sorted(ASSETS.glob("*/checkpoint.pt"))
    if not paths:
        pytest.skip("no checkpoints under assets/policies")
    for path in paths:
        cfg = cfg_from_dict(torch.load(path, map_location="cpu", weights_only=False)["cfg"])
        assert isinstance(cfg, TrainCfg)
        overrides = dict(cfg.env_overrides)  # as teleopit_agents.env_factory.make_vector_env builds them
        if cfg.reward_clip_min is not None:
            overrides.setdefault("rewards__clip_min", cfg.reward_clip_min)
        env_cfg = G1TrackCfg().replace(**overrides)
        assert env_cfg.rewards.clip_min == cfg.reward_clip_min
        assert apply_overrides(cfg, ["ppo.lr=1e-4"]).ppo.lr == 1e-4
