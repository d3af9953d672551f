"""``modarb baseline`` end to end on a tiny budget, its rows beside a sweep's, the report."""

import shutil

import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from modarb.baselines.deep import load_baseline, load_baseline_manifest
from modarb.cli import app
from modarb.experiments import TRIAL_SCHEMA, load_trials

runner = CliRunner()
pytestmark = pytest.mark.slow


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args])


@pytest.fixture(scope="module")
def tiny_baseline(tiny_sweep, tmp_path_factory):
    out = tmp_path_factory.mktemp("baseline") / "ppo"
    result = invoke(
        "baseline", "--algo", "ppo", "--timesteps", 600, "--out", out, "--like", tiny_sweep,
        "--progress-every", 200, "--checkpoint-every", 300, "--tensorboard",
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    return out, result


def test_baseline_trains_with_progress_and_checkpoints(tiny_baseline):
    out, result = tiny_baseline
    assert "training ppo for 600 env steps" in result.stderr
    assert "200/600 steps" in result.stderr or "256/600 steps" in result.stderr
    assert "checkpoint step_" in result.stderr
    assert list((out / "checkpoints").glob("step_*.zip"))
    for zipped in [out / "model.zip", *(out / "checkpoints").glob("*.zip")]:
        assert zipped.with_name(zipped.name + ".modarb.json").is_file()
    m = load_baseline_manifest(out)
    assert m["status"] == "complete"
    assert m["training"]["env_steps"] >= 600 and m["training"]["seconds"] > 0
    assert (out / "progress.csv").read_text().startswith("timesteps,episodes,seconds")


def test_training_logs_to_tensorboard_and_draws_its_learning_curve(tiny_baseline):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    from modarb.analysis.curves import baseline_curve

    out, result = tiny_baseline
    assert load_baseline_manifest(out)["tensorboard"] == "tensorboard"
    events = list((out / "tensorboard").glob("ppo_*/events.out.tfevents.*"))
    assert len(events) == 1
    acc = EventAccumulator(str(events[0]))
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    assert {"modarb/recent_success", "modarb/recent_cum_reward", "time/fps"} <= tags
    # SB3's standard episode scalars (the envs run under its VecMonitor).
    assert {"rollout/ep_rew_mean", "rollout/ep_len_mean"} <= tags
    steps = [e.step for e in acc.Scalars("modarb/recent_success")]
    assert steps and steps[-1] == load_baseline_manifest(out)["training"]["env_steps"]
    assert (out / "curves.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "curves.png" in result.stderr
    curve = baseline_curve(out)
    assert curve.column("env_steps").to_pylist()[-1] == steps[-1]


def test_tensorboard_needs_a_new_training(tiny_baseline, tiny_sweep):
    out, _ = tiny_baseline
    result = invoke("baseline", "--out", out, "--like", tiny_sweep, "--tensorboard")
    assert result.exit_code == 2 and "--tensorboard" in result.stderr


def test_evaluation_rows_are_the_sweeps_trials(tiny_baseline, tiny_sweep):
    out, _ = tiny_baseline
    rows = pq.read_table(out / "trials.parquet")
    assert rows.schema == TRIAL_SCHEMA
    sweep = load_trials(tiny_sweep)
    arb = np.asarray(sweep.column("arbitrator").to_pylist())
    first = sweep.filter(arb == "combination")
    # The same settings, maps and seeds in the same order, hence the same maps.
    for col in ("p_obstacle", "p_chase", "map_index", "seed", "n_prizes", "n_obstacles"):
        np.testing.assert_array_equal(rows.column(col).to_numpy(), first.column(col).to_numpy())
    assert set(rows.column("arbitrator").to_pylist()) == {"ppo"}
    steps = rows.column("steps").to_numpy()
    assert ((steps >= 1) & (steps <= 60)).all()
    trunc = rows.column("truncated").to_numpy(zero_copy_only=False)
    assert (trunc == (steps == 60) & ~rows.column("success").to_numpy(zero_copy_only=False)).all()


def test_report_sets_the_baseline_beside_the_arbitrators(tiny_baseline, tiny_sweep, tmp_path):
    out, _ = tiny_baseline
    result = invoke("report", tiny_sweep, "--baseline", out, "--out", tmp_path)
    assert result.exit_code == 0, result.output
    md = (tmp_path / "report.md").read_text()
    assert "| PPO (deep RL baseline) | 12 |" in md  # headline row
    assert "## Deep RL baselines and what each agent costs" in md
    assert "(training-world steps)" in md
    assert (tmp_path / "figures" / "fig8_success.png").is_file()
    summary = pq.read_table(tmp_path / "summary.parquet")
    assert "ppo" in summary.column("arbitrator").to_pylist()


def test_a_baseline_on_other_maps_is_refused(tiny_baseline, tiny_sweep, tmp_path):
    out, _ = tiny_baseline
    other = tmp_path / "other"
    shutil.copytree(out, other)
    result = invoke("baseline", "--out", other, "--like", tiny_sweep, "--maps", 2)
    assert result.exit_code == 0, result.output
    assert load_baseline(other).trials.num_rows == 8
    result = invoke("report", tiny_sweep, "--baseline", other, "--out", tmp_path / "r")
    assert result.exit_code == 2
    assert "evaluated on other maps than the sweep" in result.stderr


def test_cli_refuses_a_model_without_sidecar_unless_trusted(tiny_baseline, tiny_sweep, tmp_path):
    out, _ = tiny_baseline
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    (copy / "model.zip.modarb.json").unlink()
    result = invoke("baseline", "--out", copy, "--like", tiny_sweep)
    assert result.exit_code == 2
    assert "refusing to load" in result.stderr and "--trust" in result.stderr
    assert len(result.stderr.strip().splitlines()[-1]) > 0
    result = invoke("baseline", "--out", copy, "--like", tiny_sweep, "--trust")
    assert result.exit_code == 0, result.output


def test_cli_errors_name_the_option(tmp_path):
    result = invoke("baseline", "--out", tmp_path / "x", "--algo", "a2c")
    assert result.exit_code == 2 and "--algo" in result.stderr
    result = invoke("baseline", "--out", tmp_path / "x", "--timesteps", 0)
    assert result.exit_code == 2 and "--timesteps" in result.stderr
    # Evaluation options are checked before any training starts, and nothing is written.
    result = invoke("baseline", "--out", tmp_path / "y", "--eval-policy", "foo")
    assert result.exit_code == 2 and "--eval-policy" in result.stderr
    result = invoke("baseline", "--out", tmp_path / "y", "--algo", "dqn", "--eval-policy", "sample")
    assert result.exit_code == 2 and "--eval-policy" in result.stderr
    result = invoke("baseline", "--out", tmp_path / "y", "--maps", 0)
    assert result.exit_code == 2 and "--maps" in result.stderr
    result = invoke("baseline", "--out", tmp_path / "y", "--like", tmp_path / "nothing")
    assert result.exit_code == 2 and "--like" in result.stderr
    assert not (tmp_path / "y").exists()


def test_reproduce_with_baseline(tiny_baseline, tmp_path):
    out, _ = tiny_baseline
    grids = ["--p-obstacle", "0,0.5", "--p-chase", "0.5,1", "--maps", 2]
    grids += ["--ablation-maps", 0, "--skip-trained", "--sweep-seeds", 0]
    result = invoke("reproduce", "--out", tmp_path / "rep", *grids)
    assert result.exit_code == 0, result.output
    run = tmp_path / "rep" / "standard" / "run"
    copy = tmp_path / "ppo"
    shutil.copytree(out, copy)
    result = invoke("baseline", "--out", copy, "--like", run)
    assert result.exit_code == 0, result.output
    result = invoke("reproduce", "--out", tmp_path / "rep", *grids, "--with-baseline", copy)
    assert result.exit_code == 0, result.output
    assert "baselines: ppo played this sweep's maps" in result.stderr
    assert "PPO (deep RL baseline)" in result.stdout  # the headline printed
    md = (run / "report.md").read_text()
    assert "## Deep RL baselines and what each agent costs" in md


def test_demos_record_a_baseline_and_replay_exactly(tiny_baseline, tmp_path):
    from modarb.baselines.deep import baseline_policy
    from modarb.demos import load_demos, verify
    from modarb.env import PredatorPrizeEnv

    out, _ = tiny_baseline
    path = tmp_path / "ppo.parquet"
    res = invoke("demos", "--baseline", out, "--episodes", 3, "--max-steps", 60, "--out", path)
    assert res.exit_code == 0, res.output
    demos = load_demos(path)
    assert demos.n_episodes == 3 and verify(demos) == len(demos)
    assert {(s.source, s.policy) for s in demos.settings} == {("baseline", "ppo")}
    # The recorded actions are the model's greedy actions in the same env.
    _, act = baseline_policy(out)
    env = PredatorPrizeEnv(p_obstacle=0.2, p_chase=0.5, max_steps=60)
    ep = demos.episode(1)
    obs, _ = env.reset(seed=1)
    for a in ep.action:
        assert act(obs, None) == a
        obs, *_ = env.step(int(a))
    res = invoke("demos", "--baseline", out, "--size", 7, "--out", tmp_path / "x.parquet")
    assert res.exit_code == 2 and "training size 9" in res.output
