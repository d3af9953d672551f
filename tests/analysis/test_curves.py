"""Learning curves: windows of episodes by hand, the files beside an output, the figure."""

import json

import numpy as np
import pyarrow as pa
import pytest

from modarb.analysis.curves import (
    CURVE_SCHEMA,
    MIN_WINDOW,
    baseline_curve,
    curve_paths,
    episode_curve,
    plot_curves,
    read_curves,
    training_curves,
    write_curves,
)
from modarb.modules.training import TrainingCurve


def test_episode_curve_averages_consecutive_windows():
    steps = np.array([3, 5, 2, 10, 4, 6, 1])
    reward = np.array([10.0, -100.0, 0.0, 10.0, 20.0, -10.0, 5.0])
    success = np.array([1, 0, 0, 1, 1, 0, 1], dtype=bool)
    t = episode_curve("voting", steps, reward, success, points=3)
    assert t.schema == CURVE_SCHEMA
    # 7 episodes in 3 windows: episode e in window e * 3 // 7 -> sizes 3, 2, 2.
    assert t.column("window_episodes").to_pylist() == [3, 2, 2]
    assert t.column("episodes").to_pylist() == [3, 5, 7]
    assert t.column("env_steps").to_pylist() == [10, 24, 31]
    np.testing.assert_allclose(t.column("cum_reward").to_numpy(), [-30.0, 15.0, -2.5])
    np.testing.assert_allclose(t.column("success_rate").to_numpy(), [1 / 3, 1.0, 0.5])
    assert set(t.column("series").to_pylist()) == {"voting"}


def test_episode_curve_defaults_to_windows_of_min_window_episodes():
    n = 10 * MIN_WINDOW + 7
    ones = np.ones(n)
    t = episode_curve("w", ones.astype(np.int64), ones, ones.astype(bool))
    assert t.num_rows == 10 and min(t.column("window_episodes").to_pylist()) >= MIN_WINDOW
    assert episode_curve("w", [4], [1.0], [True]).num_rows == 1  # one episode: one point
    assert episode_curve("w", [], [], []).num_rows == 0
    with pytest.raises(ValueError, match="points"):
        episode_curve("w", [1], [1.0], [True], points=0)


def test_training_curves_make_one_series_per_class_and_skip_empty_blocks():
    c = TrainingCurve(
        episodes=np.array([2, 0, 3]),
        env_steps=np.array([10, 0, 9]),
        cum_reward=np.array([5.0, 0.0, 10.0]),
        success_rate=np.array([0.5, 0.0, 1.0]),
    )
    t = training_curves({"prize": c, "near": c})
    assert t.column("series").to_pylist() == ["prize", "prize", "near", "near"]
    assert t.column("episodes").to_pylist() == [2, 5, 2, 5]
    assert t.column("env_steps").to_pylist() == [10, 19, 10, 19]


def test_curves_go_beside_a_file_or_into_a_folder_and_read_back(tmp_path):
    assert curve_paths(tmp_path / "modules.npz") == (
        tmp_path / "modules.curves.csv",
        tmp_path / "modules.curves.png",
    )
    assert curve_paths(tmp_path) == (tmp_path / "curves.csv", tmp_path / "curves.png")
    t = episode_curve("combination", np.arange(1, 301), np.linspace(-50, 10, 300), np.ones(300))
    csv_path, png_path = write_curves(t, tmp_path / "refined.npz", "Refinement")
    assert read_curves(csv_path).equals(t)
    assert png_path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    (tmp_path / "bad.csv").write_text("a,b\n1,2\n")
    with pytest.raises(ValueError, match=r"bad\.csv"):
        read_curves(tmp_path / "bad.csv")


def test_plot_draws_one_line_per_series_in_each_panel():
    a = episode_curve("prize", np.ones(50, int), np.zeros(50), np.ones(50), points=5)
    b = episode_curve("predator", np.ones(80, int), np.zeros(80), np.zeros(80), points=8)
    fig = plot_curves(pa.concat_tables([a, b]), "Module training")
    reward_ax, success_ax = fig.axes[:2]
    assert [line.get_label() for line in success_ax.lines] == ["prize", "predator"]
    assert len(reward_ax.lines) == 2 and success_ax.get_xlabel() == "env steps"
    np.testing.assert_array_equal(success_ax.lines[1].get_xdata(), np.arange(10, 81, 10))
    with pytest.raises(ValueError, match="curve columns"):
        plot_curves(pa.table({"x": [1]}), "bad")


def test_baseline_curve_reads_progress_csv(tmp_path):
    manifest = {"format": "modarb-baseline", "format_version": 1, "config": {"algo": "dqn"}}
    (tmp_path / "manifest.json").write_text(json.dumps(manifest))
    (tmp_path / "progress.csv").write_text(
        "timesteps,episodes,seconds,recent_success,recent_cum_reward,recent_length\n"
        "100,0,1.0,nan,nan,nan\n"
        "200,3,2.0,0.3333,-40.0,50.0\n"
        "400,250,3.0,0.5,-10.0,20.0\n"
    )
    t = baseline_curve(tmp_path)
    assert t.column("series").to_pylist() == ["dqn", "dqn"]  # no point before an episode
    assert t.column("env_steps").to_pylist() == [200, 400]
    assert t.column("window_episodes").to_pylist() == [3, 200]
    np.testing.assert_allclose(t.column("success_rate").to_numpy(), [0.3333, 0.5])
    (tmp_path / "progress.csv").write_text("timesteps,episodes\n1,x\n")
    with pytest.raises(ValueError, match="lacks the columns"):
        baseline_curve(tmp_path)
