"""A baseline's evaluation plays the sweep's whole world (rule set and rewards) and records it,
so that a join with a sweep of another world is refused."""

import numpy as np
import pytest

from modarb.baselines import deep
from modarb.env import PredatorPrizeEnv
from modarb.experiments import SweepConfig

pytest.importorskip("torch")  # evaluate_baseline sets torch's threads: the baselines extra

WORLD = {"rules": "original", "r_predator": -50.0, "max_steps": 40}


def _still_evaluated(tmp_path, monkeypatch, config):
    """A baseline folder evaluated on ``config`` by a policy that always moves up (no SB3
    model: the loading and the network are replaced, the evaluation is modarb's own)."""
    out = tmp_path / "up"
    out.mkdir()
    manifest = {"format": deep.FORMAT, "format_version": deep.FORMAT_VERSION}
    deep._save_manifest(out, {**manifest, "status": "trained", "config": {"algo": "ppo"}})
    monkeypatch.setattr(deep, "require_sb3", lambda: None)
    monkeypatch.setattr(deep, "load_model", lambda *a, **k: None)
    up = lambda obs, rngs: np.zeros(len(obs), dtype=np.int64)  # noqa: E731
    monkeypatch.setattr(deep, "_policy_fn", lambda model, algo, policy: up)
    deep.evaluate_baseline(out, config)
    return deep.load_baseline(out)


def test_a_baseline_evaluated_under_the_original_rules_plays_and_records_them(
    tmp_path, monkeypatch
):
    config = SweepConfig(maps=3, p_obstacle="0,0.3", p_chase="0.5", world=WORLD)
    run = _still_evaluated(tmp_path, monkeypatch, config)
    spec = run.manifest["eval"]["sweep"]
    assert spec["rules"] == "original" and spec["r_predator"] == -50.0
    assert (spec["r_prize"], spec["r_obstacle"], spec["max_steps"]) == (10.0, -10.0, 40)
    t = run.trials
    captured = t.column("captured").to_numpy(zero_copy_only=False)
    assert captured.any()
    # Each row is the env's trial of its seed in the sweep's world, played by the same policy.
    for row in t.to_pylist():
        env = PredatorPrizeEnv(p_obstacle=0.3, **WORLD)
        env.reset(seed=row["seed"], options={"p_obstacle": row["p_obstacle"], "p_chase": 0.5})
        total, done = 0.0, False
        while not done:
            _, r, terminated, truncated, info = env.step(0)
            total, done = total + r, terminated or truncated
        assert (total, info["captured"], info["steps"]) == (
            row["cum_reward"],
            row["captured"],
            row["steps"],
        )
    published = t.column("cum_reward_published").to_numpy()
    np.testing.assert_array_equal(published, t.column("cum_reward").to_numpy() + 100 * captured)


def test_a_baseline_of_another_rule_set_is_refused_beside_the_sweep(tmp_path, monkeypatch):
    from analysis.helpers import synthetic_trials, write_run  # tests/analysis (on sys.path)
    from modarb.analysis.joint import join_baselines
    from modarb.analysis.run import load_run

    config = SweepConfig(maps=2, p_obstacle="0", p_chase="0.5", world=WORLD)
    run = _still_evaluated(tmp_path, monkeypatch, config)
    world = {"size": 9, "p_prize": 0.2, "max_steps": 40}  # the standard rules: none recorded
    sweep = load_run(write_run(tmp_path / "sweep", synthetic_trials(maps=2), world=world))
    with pytest.raises(ValueError, match="evaluated with rules 'original', the sweep has"):
        join_baselines(sweep, [run.path])
