"""``modarb sweep`` end to end on a tiny budget, and its refusals of bad input."""

from pathlib import Path

import numpy as np
import pyarrow.compute as pc
import pytest
from typer.testing import CliRunner

from modarb.cli import app
from modarb.experiments import SweepConfig, load_manifest, load_trials
from modarb.modules import load_modules

runner = CliRunner()
TINY = [
    "--maps",
    "3",
    "--p-obstacle",
    "0:0.2:0.1",
    "--p-chase",
    "0.5,1",
    "--max-steps",
    "50",
    "--chunk-trials",
    "6",
    "--seed",
    "3",
]


def sweep(*args):
    return runner.invoke(app, ["sweep", *map(str, args)])


def test_sweep_writes_a_complete_run(modules_file, tmp_path):
    out = tmp_path / "runs" / "tiny"
    result = sweep("--modules", modules_file, "--out", out, *TINY)
    assert result.exit_code == 0, result.output
    assert f"{out}: 54 trials (3 arbitrators x 6 settings x 3 maps)" in result.stdout
    assert "sweep: 9/9 chunks, 54/54 trials" in result.stderr
    t = load_trials(out)
    assert t.num_rows == 54
    m = load_manifest(out)
    assert m["status"] == "complete"
    assert m["modules"]["path"] == str(modules_file.resolve())
    cfg = SweepConfig.from_toml(out / "config.toml")
    assert (cfg.maps, cfg.p_obstacle, cfg.p_chase, cfg.seed) == (3, (0.0, 0.1, 0.2), (0.5, 1.0), 3)
    # The same command again finds the run complete and leaves it as it is.
    again = sweep("--modules", modules_file, "--out", out, *TINY)
    assert again.exit_code == 0, again.output
    assert load_trials(out).equals(t)


def test_config_file_with_overrides(modules_file, tmp_path):
    conf = tmp_path / "sweep.toml"
    conf.write_text(
        'arbitrators = ["voting"]\nmaps = 9\np_obstacle = "0.1"\np_chase = [1.0]\nmax_steps = 40\n'
    )
    out = tmp_path / "run"
    result = sweep("--modules", modules_file, "--out", out, "--config", conf, "--maps", "2")
    assert result.exit_code == 0, result.output
    m = load_manifest(out)
    assert m["config"]["arbitrators"] == ["voting"] and m["config"]["maps"] == 2
    assert m["config"]["p_obstacle"] == [0.1] and m["config"]["world"]["max_steps"] == 40


def test_a_different_sweep_in_the_folder_names_the_fields(modules_file, tmp_path):
    out = tmp_path / "run"
    assert sweep("--modules", modules_file, "--out", out, *TINY).exit_code == 0
    result = sweep("--modules", modules_file, "--out", out, *TINY, "--max-steps", "51")
    assert result.exit_code == 2
    assert "max_steps (run: 50, now: 51)" in result.stderr


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--p-obstacle", "0:0.5:0"], "--p-obstacle: STEP must be > 0"),
        (["--p-obstacle", "0:0.5:-0.05"], "--p-obstacle: STEP must be > 0"),
        (["--p-chase", "0.5:1.5:0.5"], "--p-chase: value 1.5 is outside [0, 1]"),
        (["--p-chase", "1.0:0.5:0.05"], "--p-chase: START 1.0 > STOP 0.5: the range is empty"),
        (["--p-obstacle", ""], "--p-obstacle: the grid is empty"),
        (["--p-obstacle", "-0.1,0.3"], "--p-obstacle: value -0.1 is outside [0, 1]"),
        (["--arbitrators", "combination,greedy"], "arbitrator must be one of combination"),
        (["--arbitrators", "least-worst"], "'least-worst' (an arbitrator of your own: name its"),
        (["--maps", "0"], "maps must be an integer >= 1"),
        (["--maps", "1000000000000"], "maps must be an integer >= 1 and <= 10,000,000"),
        (["--maps", "1000000"], "maps: 3 arbitrators x 6 settings x 1000000 maps"),
        (["--size", "10000"], "size must be an integer >= 3 and <= 100"),
        (["--max-steps", str(2**62)], "max_steps must be an integer >= 1 and <= 1,000,000"),
        (["--p-prize", "1e-300", "--size", "3"], "p_prize 1e-300 is too small for size 3"),
        (["--backend", "mpi"], "backend must be one of local, ray"),
        (["--address", "auto"], "address is only used with backend 'ray'"),
        (["--plugin", "no_such_plugin_mod"], "plugins: cannot import 'no_such_plugin_mod'"),
        (["--plugin", "nowhere/arbs.py"], "plugins: no file 'nowhere/arbs.py'"),
    ],
)
def test_bad_options_fail_in_one_line_and_write_nothing(modules_file, tmp_path, args, message):
    out = tmp_path / "run"
    result = sweep("--modules", modules_file, "--out", out, *TINY, *args)
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    assert message in lines[0]
    assert not out.exists()


def test_missing_modules_file(tmp_path):
    result = sweep("--modules", tmp_path / "nope.npz", "--out", tmp_path / "run", *TINY)
    assert result.exit_code == 2
    assert result.stderr.strip() == (
        f"error: modules file {str(tmp_path / 'nope.npz')!r} does not exist"
    )
    assert not (tmp_path / "run").exists()


def test_invalid_modules_file(tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"PK\x03\x04 not really a zip")
    result = sweep("--modules", bad, "--out", tmp_path / "run", *TINY)
    assert result.exit_code == 2
    assert result.stderr.startswith("error: modules file") and "truncated" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "run").exists()


def test_modules_option_is_required(tmp_path):
    result = sweep("--out", tmp_path / "run")
    assert result.exit_code == 2
    assert "--modules" in result.output


def test_unwritable_output_folder(modules_file, tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    result = sweep("--modules", modules_file, "--out", blocker / "run", *TINY)
    assert result.exit_code == 2
    assert result.stderr.strip() == (
        f"error: out: cannot create {str(blocker / 'run')!r}: {str(blocker)!r} is not a folder"
    )
    assert blocker.read_text() == ""


def test_bad_config_file(modules_file, tmp_path):
    conf = tmp_path / "c.toml"
    conf.write_text("maps = 'many'\n")
    result = sweep("--modules", modules_file, "--out", tmp_path / "run", "--config", conf)
    assert result.exit_code == 2
    assert "c.toml" in result.stderr and "maps must be an integer" in result.stderr


def test_the_same_command_rebuilds_a_damaged_table_and_plot_names_the_damage(
    modules_file, tmp_path
):
    out = tmp_path / "run"
    assert sweep("--modules", modules_file, "--out", out, *TINY).exit_code == 0
    good = load_trials(out)
    (out / "trials.parquet").write_bytes(b"PAR1 damaged")
    shown = runner.invoke(app, ["plot", str(out)])
    assert shown.exit_code == 2
    assert "damaged or missing; run the same sweep command again" in shown.stderr
    again = sweep("--modules", modules_file, "--out", out, *TINY)
    assert again.exit_code == 0, again.output
    assert again.exception is None
    assert load_trials(out).equals(good)


PLUGIN = Path(__file__).resolve().parents[1] / "arbitration" / "least_worst.py"


@pytest.fixture
def forget_plugin():
    """Unregister the test plugin's arbitrators after the test (other tests list them)."""
    yield
    import sys

    for mod in list(sys.modules.values()):
        f = getattr(mod, "__file__", None)
        if f and Path(f).resolve() == PLUGIN:
            mod.forget()
            break


@pytest.mark.slow
@pytest.mark.parametrize("workers", [1, 2])
def test_sweep_runs_a_plugin_arbitrator_into_the_report(
    modules_file, tmp_path, workers, forget_plugin
):
    """A user arbitrator registered by a plugin file runs in the sweep (in this process and
    in spawned workers, which load the plugin themselves), and the report names it."""
    from modarb.analysis.report import write_report
    from modarb.engine import run_trials

    out = tmp_path / "run"
    args = ["--plugin", PLUGIN, "--arbitrators", "least-worst,voting", "--workers", workers]
    result = sweep("--modules", modules_file, "--out", out, *TINY, *args)
    assert result.exit_code == 0, result.output
    assert f"{out}: 36 trials (2 arbitrators x 6 settings x 3 maps)" in result.stdout
    cfg = SweepConfig.from_toml(out / "config.toml")
    assert cfg.plugins == (str(PLUGIN),) and cfg.arbitrators == ("least-worst", "voting")
    t = load_trials(out)
    mine = t.filter(pc.equal(t["arbitrator"], "least-worst"))
    assert mine.num_rows == 18
    # The sweep's trials are the engine's for the same seeds.
    modules = load_modules(modules_file)
    seeds = mine["seed"].to_numpy()
    again = run_trials(
        modules,
        "least-worst",
        seeds,
        mine["p_obstacle"].to_numpy(),
        mine["p_chase"].to_numpy(),
        world=cfg.world,
    )
    np.testing.assert_array_equal(again.steps, mine["steps"].to_numpy())
    np.testing.assert_array_equal(again.cum_reward, mine["cum_reward"].to_numpy())
    text = write_report(out).read_text()
    assert "Least Worst" in text and "Module Voting" in text


MARKER_PLUGIN = """
from pathlib import Path

Path(__file__).with_suffix(".ran").write_text("imported")
"""


@pytest.fixture
def marker_plugin(tmp_path):
    """A plugin file that leaves ``<stem>.ran`` beside itself when it is imported."""
    import sys

    path = tmp_path / f"marker_{tmp_path.name}.py"
    path.write_text(MARKER_PLUGIN)
    yield path
    sys.modules.pop(path.stem, None)


def test_a_config_naming_a_plugin_imports_nothing_without_the_users_word(
    modules_file, tmp_path, marker_plugin
):
    conf = tmp_path / "config.toml"
    conf.write_text(f'arbitrators = ["voting"]\nplugins = ["{marker_plugin}"]\n')
    ran = marker_plugin.with_suffix(".ran")
    out = tmp_path / "run"
    args = ["--modules", modules_file, "--config", conf, *TINY]
    refused = sweep(*args, "--out", out)
    assert refused.exit_code == 2
    assert not ran.exists() and not out.exists()
    line = refused.stderr.strip()
    assert line.startswith(f"error: config file {str(conf)!r}: plugins lists '{marker_plugin}'")
    assert f"--plugin {marker_plugin}" in line and "--import-config-plugins" in line
    # Named by the user, on the command line or with the flag: imported, and said so first.
    flagged = sweep(*args, "--out", out, "--import-config-plugins")
    assert flagged.exit_code == 0, flagged.output
    assert ran.exists()
    assert f"plugins: importing {str(marker_plugin.resolve())!r} (its code runs)" in flagged.stderr


def test_a_plugin_named_with_plugin_is_imported_and_named(modules_file, tmp_path, marker_plugin):
    conf = tmp_path / "config.toml"
    conf.write_text(f'arbitrators = ["voting"]\nplugins = ["{marker_plugin}"]\n')
    args = ["--modules", modules_file, "--config", conf, "--plugin", marker_plugin, *TINY]
    result = sweep(*args, "--out", tmp_path / "run")
    assert result.exit_code == 0, result.output
    assert marker_plugin.with_suffix(".ran").exists()
    assert "plugins: importing" in result.stderr


def test_reading_a_config_file_in_python_imports_no_plugin(tmp_path, marker_plugin):
    conf = tmp_path / "config.toml"
    conf.write_text(f'arbitrators = ["voting"]\nplugins = ["{marker_plugin}"]\n')
    with pytest.raises(ValueError, match="code that reading a config does not import"):
        SweepConfig.from_toml(conf)
    assert not marker_plugin.with_suffix(".ran").exists()
    lines = []
    cfg = SweepConfig.from_toml(conf, import_plugins=True, log=lines.append)
    assert cfg.plugins == (str(marker_plugin),) and len(lines) == 1
    assert marker_plugin.with_suffix(".ran").exists()


@pytest.mark.slow  # two sweeps through the CLI, ~3 CPU-s; the config-folder test below is fast
def test_a_runs_config_runs_its_plugin_from_any_folder(
    modules_file, tmp_path, forget_plugin, monkeypatch
):
    """A sweep made with ``--plugin least_worst.py`` in the plugin's folder records the
    file's absolute path in config.toml, so that the config runs again from elsewhere."""
    monkeypatch.chdir(PLUGIN.parent)
    first = tmp_path / "runs" / "bold"
    args = ["--modules", modules_file, *TINY, "--arbitrators", "least-worst"]
    made = sweep(*args, "--plugin", PLUGIN.name, "--out", first)
    assert made.exit_code == 0, made.output
    assert f'plugins = ["{PLUGIN}"]' in (first / "config.toml").read_text()
    monkeypatch.chdir(tmp_path)
    again = sweep("--config", Path("runs/bold/config.toml"), "--modules", modules_file,
                  "--out", Path("runs/again2"), "--import-config-plugins")  # fmt: skip
    assert again.exit_code == 0, again.output
    assert load_trials(tmp_path / "runs" / "again2").equals(load_trials(first))
    # --plugin replaces the file's list: an entry that is found nowhere is not looked for.
    conf = tmp_path / "lost.toml"
    conf.write_text('arbitrators = ["least-worst"]\nplugins = ["gone.py"]\n')
    res = sweep(*args, "--config", conf, "--plugin", PLUGIN, "--out", tmp_path / "r3")
    assert res.exit_code == 0, res.output


def test_a_config_files_relative_plugin_is_read_from_its_folder(
    tmp_path, marker_plugin, monkeypatch
):
    sub = tmp_path / "sub"
    sub.mkdir()
    (tmp_path / "elsewhere").mkdir()
    conf = sub / "config.toml"
    conf.write_text(f'arbitrators = ["voting"]\nplugins = ["../{marker_plugin.name}"]\n')
    monkeypatch.chdir(tmp_path / "elsewhere")
    cfg = SweepConfig.from_toml(conf, import_plugins=True)
    assert cfg.plugins == (str(marker_plugin.resolve()),)
    assert marker_plugin.with_suffix(".ran").exists()
    # A file written before configs recorded absolute paths: the current folder's, as meant.
    conf.write_text(f'arbitrators = ["voting"]\nplugins = ["{marker_plugin.name}"]\n')
    monkeypatch.chdir(tmp_path)
    assert SweepConfig.from_toml(conf).plugins == (str(marker_plugin.resolve()),)
    # Found in neither place: one line naming both, and how to name it.
    monkeypatch.chdir(tmp_path / "elsewhere")
    with pytest.raises(ValueError) as err:
        SweepConfig.from_toml(conf, import_plugins=True)
    text = str(err.value)
    assert "\n" not in text and f"no file {marker_plugin.name!r} beside the config file" in text
    assert "or in the current folder" in text and "--plugin PATH" in text
