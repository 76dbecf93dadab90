"""bench ppo: the recipe, the simulator alone and override variants timed in one run (a smoke run, no timings judged)."""

import json

from benchmarks import bench_ppo


def test_variants_are_timed_beside_the_preset(capsys):
    rc = bench_ppo.main(
        [
            "--threads",
            "1",
            "--num-envs",
            "8",
            "--iterations",
            "2",
            "--sim-steps",
            "4",
            "--no-sb3",
            "--variant",
            "oneepoch=ppo.epochs=1",
            "--json",
        ]
    )
    assert rc == 0
    res = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    t1 = res["runs"]["t1"]
    run = t1["variants"]["oneepoch"]
    assert run["overrides"] == ["ppo.epochs=1"] and run["iterations_timed"] == 1
    assert run["env_steps_per_s"] > 0 and run["vs_preset"] == run["env_steps_per_s"] / t1["torchrl"]["env_steps_per_s"]
    assert res["goal"]["env_steps_per_s_2_cores"] == 2500


def test_a_malformed_variant_is_refused(capsys):
    import pytest

    with pytest.raises(SystemExit):
        bench_ppo.main(["--variant", "nolabel"])
    assert "expected LABEL=field=value" in capsys.readouterr().err
